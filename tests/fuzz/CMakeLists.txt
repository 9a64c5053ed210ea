# libFuzzer targets of every reader of outside input (-DCMX_FUZZ=ON with clang; see
# scripts/fuzz_smoke.sh). The whole build is instrumented (fuzzer-no-link, ASan, UBSan); only
# cmx_core and the scene reader (cmx_synth_scene) are built for them.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "CMX_FUZZ needs clang (e.g. CXX=clang++ CC=clang)")
endif()
set(CMX_FUZZ_TARGETS fuzz_image fuzz_camera_json fuzz_tum_lists fuzz_npy fuzz_ply fuzz_options fuzz_scene
    fuzz_scene_flow)
foreach(t ${CMX_FUZZ_TARGETS})
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE cmx_core)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
endforeach()
# BuildScene and its geometry, without the ray caster.
target_link_libraries(fuzz_scene PRIVATE cmx_synth_scene)
add_custom_target(fuzz_all DEPENDS ${CMX_FUZZ_TARGETS})
