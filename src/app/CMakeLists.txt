# The cmx command: thin, one file per subcommand.
add_executable(cmx_app
  main.cpp
  command.cpp
  cmd_info.cpp
  cmd_demo.cpp
  cmd_run.cpp
  cmd_track.cpp
  cmd_options.cpp
  cmd_eval.cpp
  cmd_report.cpp
  cmd_synth.cpp
  cmd_render.cpp
  cmd_sweep.cpp
  cmd_bench.cpp
)
set_target_properties(cmx_app PROPERTIES OUTPUT_NAME cmx RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_include_directories(cmx_app PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_SOURCE_DIR})
target_link_libraries(cmx_app PRIVATE cmx_pipeline cmx_synth cmx_eval cmx_render CLI11::CLI11)
cmx_warnings(cmx_app)
# `cmx demo` finds the built-in default scene in the source tree.
target_compile_definitions(cmx_app PRIVATE CMX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
