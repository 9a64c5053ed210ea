# Writers of small analytic SEQ/ + RUN/ folders for the tests and the benchmarks.
add_library(cmx_test_support STATIC synthetic_run.cpp)
target_include_directories(cmx_test_support PUBLIC ${CMAKE_SOURCE_DIR}/tests)
target_link_libraries(cmx_test_support PUBLIC cmx_core)
cmx_warnings(cmx_test_support)
