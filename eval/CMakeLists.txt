# Metrics and scoring against the generator's ground truth; tables and plots.
add_library(cmx_eval STATIC
  metrics.cpp
  articulation_metrics.cpp
  ground_truth.cpp
  evaluate.cpp
  external.cpp
  report.cpp
  report_rows.cpp
  sweep_decision.cpp
  targets.cpp
  plot.cpp
  sweep.cpp
)
target_include_directories(cmx_eval PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cmx_eval PUBLIC cmx_robot PRIVATE ${OpenCV_LIBS})
target_compile_definitions(cmx_eval PRIVATE CMX_BUILD_TYPE="${CMAKE_BUILD_TYPE}")
cmx_warnings(cmx_eval)
