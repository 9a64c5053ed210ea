# Google Benchmark micro-benchmarks (speed targets live here, never in unit tests).
function(cmx_add_bench name)
  add_executable(${name} ${name}.cpp ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE cmxlib cmx_synth cmx_eval benchmark::benchmark)
  cmx_warnings(${name})
endfunction()

cmx_add_bench(bench_backproject)
cmx_add_bench(bench_synth)
target_compile_definitions(bench_synth PRIVATE CMX_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
cmx_add_bench(bench_robot)
cmx_add_bench(bench_render)
target_link_libraries(bench_render PRIVATE cmx_render)
