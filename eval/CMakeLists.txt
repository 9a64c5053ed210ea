# Metrics and scoring against the generator's ground truth; tables and plots.
add_library(cmx_eval STATIC
  metrics.cpp
)
target_include_directories(cmx_eval PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cmx_eval PUBLIC cmxlib PRIVATE OpenImageIO::OpenImageIO)
cmx_warnings(cmx_eval)
