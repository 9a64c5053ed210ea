# GoogleTest, one test file per module, registered with ctest.
include(GoogleTest)
find_package(Threads REQUIRED)
# Test recordings live outside the repository (shared/data/real): the folder the environment's
# CMX_SHARED_DATA names, else shared/data beside the checkout or one level up. Tests that need
# them skip when none is found.
set(_cmx_data_default "${CMAKE_SOURCE_DIR}/../shared/data")
foreach(_candidate "$ENV{CMX_SHARED_DATA}" "${CMAKE_SOURCE_DIR}/../shared/data" "${CMAKE_SOURCE_DIR}/../../shared/data")
  if(EXISTS "${_candidate}/real")
    set(_cmx_data_default "${_candidate}")
    break()
  endif()
endforeach()
set(CMX_SHARED_DATA "${_cmx_data_default}" CACHE PATH "Folder holding real/ test recordings")

# Under sanitizers, third-party leaks are suppressed by name (tests/sanitizers/lsan.supp); the
# slow unwinder is needed so that the suppressed frames appear in the stacks.
set(CMX_TEST_ENV "")
if(CMX_SANITIZE)
  set(CMX_TEST_ENV "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/sanitizers/lsan.supp:fast_unwind_on_malloc=0")
endif()

function(cmx_add_test name)
  add_executable(${name} ${name}.cpp ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE cmx_pipeline cmx_synth cmx_eval GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE CMX_SHARED_DATA="${CMX_SHARED_DATA}"
    CMX_SOURCE_DIR="${CMAKE_SOURCE_DIR}" CMX_BINARY="$<TARGET_FILE:cmx_app>")
  cmx_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900 ENVIRONMENT "${CMX_TEST_ENV}")
endfunction()

# The core suite links cmx_core alone, so that the sanitizer job (scripts/sanitize_core.sh)
# builds only the core library for it.
function(cmx_add_core_test name)
  cmx_add_test(${name} ${ARGN})
  set_property(TARGET ${name} PROPERTY LINK_LIBRARIES cmx_core GTest::gtest GTest::gtest_main)
endfunction()

# Layering, checked by the linker: each stage library is linked whole (every object, used or not)
# with only the libraries it declares, so a call into a stage it does not list fails to build.
foreach(lib ${CMX_STAGE_LIBRARIES} cmx_synth_scene cmx_synth cmx_eval cmx_render)
  add_executable(link_check_${lib} link_check_main.cpp)
  target_link_libraries(link_check_${lib} PRIVATE "$<LINK_LIBRARY:WHOLE_ARCHIVE,${lib}>")
endforeach()

cmx_add_core_test(core_camera_test)
cmx_add_core_test(core_run_folder_test)
cmx_add_core_test(core_sequence_test)
cmx_add_core_test(core_frame_store_test)
cmx_add_core_test(core_backproject_test)
cmx_add_core_test(core_real_data_test)
cmx_add_core_test(core_options_test)
cmx_add_core_test(core_io_test)
cmx_add_test(core_bad_input_test)
cmx_add_test(app_cli_test)
# The output module with its fault points compiled in, driven by core_output_dir_test.
add_executable(output_fault_helper support/output_fault_helper.cpp ${CMAKE_SOURCE_DIR}/src/core/output_dir.cpp)
target_include_directories(output_fault_helper PRIVATE ${CMAKE_SOURCE_DIR}/src)
target_compile_definitions(output_fault_helper PRIVATE CMX_FAULT_INJECTION)
target_link_libraries(output_fault_helper PRIVATE Threads::Threads)
cmx_add_core_test(core_output_dir_test)
add_dependencies(core_output_dir_test output_fault_helper)
target_compile_definitions(core_output_dir_test PRIVATE CMX_FAULT_HELPER="$<TARGET_FILE:output_fault_helper>")
target_link_libraries(core_sequence_test PRIVATE PNG::PNG)
cmx_add_test(eval_metrics_test)
cmx_add_test(eval_evaluate_test)
cmx_add_test(eval_external_test)
cmx_add_test(eval_report_test)
cmx_add_test(registration_rigid_estimation_test)
cmx_add_test(registration_pixel_grid_nearest_test)
cmx_add_test(registration_deformation_graph_test)
cmx_add_test(segmentation_actor_test)
cmx_add_test(segmentation_spectral_test)
cmx_add_test(contact_detection_test)
cmx_add_test(interaction_grown_model_test)
cmx_add_test(motion_object_test)
cmx_add_test(motion_tracking_test)
cmx_add_test(pipeline_run_test)
cmx_add_test(synth_scene_test)
cmx_add_test(synth_noise_test)
cmx_add_test(synth_groundtruth_test)
cmx_add_test(synth_determinism_test)
cmx_add_test(robot_articulation_test)
cmx_add_test(robot_grasp_test)
cmx_add_test(robot_exports_test)
# OSMesa (llvmpipe) hangs in its first draw under AddressSanitizer here: render tests only in
# normal builds.
if(NOT CMX_SANITIZE)
  cmx_add_test(render_renderer_test)
  target_link_libraries(render_renderer_test PRIVATE cmx_render)
  cmx_add_test(render_figures_test)
  target_link_libraries(render_figures_test PRIVATE cmx_render cmx_test_support)
  # core_bad_input_test also checks cmx render's reading of RUN/ when the renderer is built.
  target_link_libraries(core_bad_input_test PRIVATE cmx_render cmx_test_support)
  target_compile_definitions(core_bad_input_test PRIVATE CMX_TEST_RENDER=1)
endif()
cmx_add_test(registration_nonrigid_test)
cmx_add_test(registration_solver_test)
cmx_add_test(registration_rigid_icp_test)
cmx_add_test(registration_ceres_test)
target_link_libraries(registration_ceres_test PRIVATE Ceres::ceres)
cmx_add_test(registration_tracker_test)
cmx_add_test(registration_flow_test)
cmx_add_test(registration_model_growth_test)
cmx_add_test(registration_active_region_test)
# The independent camera-motion estimate: OpenCV's RGB-D odometry (contrib rgbd module).
find_package(OpenCV REQUIRED COMPONENTS core imgproc rgbd)
cmx_add_test(registration_real_data_test)
target_link_libraries(registration_real_data_test PRIVATE opencv_core opencv_imgproc opencv_rgbd)
cmx_add_test(pipeline_options_test)
cmx_add_test(eval_sweep_test)

# scripts/bench_ab.sh (the A/B timing of two benchmark builds) on fake benchmark binaries.
add_test(NAME bench_ab_script COMMAND ${CMAKE_SOURCE_DIR}/tests/bench_ab_test.sh)

# The regression suite: the three standard scenes at reduced resolution, both noise models,
# synth -> run -> eval, checked against tests/regression_thresholds.json (a failure prints a
# table of what regressed and by how much).
add_test(NAME regression_suite
         COMMAND ${CMAKE_SOURCE_DIR}/scripts/regression.sh ${CMAKE_BINARY_DIR} ${CMAKE_BINARY_DIR}/regression)
set_tests_properties(regression_suite PROPERTIES TIMEOUT 1800)

# The folder picture (docs/architecture.md): no include reaches up or sideways.
add_test(NAME Layering.IncludesFollowTheStagePicture COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/check_layering.sh ${CMAKE_SOURCE_DIR})
