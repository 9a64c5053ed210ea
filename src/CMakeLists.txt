# The method of the paper: one folder and one library per stage.
set(CMX_CORE_SOURCES
  core/camera.cpp
  core/image_io.cpp
  core/sequence.cpp
  core/point_cloud.cpp
  core/backproject.cpp
  core/options.cpp
  core/log.cpp
  core/npy.cpp
  core/scene_flow.cpp
  core/ply.cpp
  core/trajectory_io.cpp
  core/fs.cpp
  core/output_dir.cpp
  core/threads.cpp
  core/json_read.cpp
  core/run_folder.cpp
  core/proximity.cpp
  core/point_kdtree.cpp
  core/frame_store.cpp
)
set(CMX_REGISTRATION_SOURCES
  registration/rigid_estimation.cpp
  registration/warp.cpp
  registration/stiffness_graph.cpp
  registration/cloud_check.cpp
  registration/correspondence.cpp
  registration/normal_equations.cpp
  registration/two_level_preconditioner.cpp
  registration/nonrigid_options.cpp
  registration/nonrigid_icp.cpp
  registration/pixel_grid_nearest.cpp
  registration/rigid_icp.cpp
  registration/orb_matches.cpp
  registration/image_flow.cpp
  registration/scene_motion.cpp
  registration/voxel_subset.cpp
  registration/graph_blend.cpp
  registration/graph_preconditioner.cpp
  registration/deformation_graph.cpp
  registration/coarse_level.cpp
  registration/model_growth.cpp
  registration/active_region.cpp
  registration/tracker.cpp
)
set(CMX_SEGMENTATION_SOURCES
  segmentation/actor_segmentation.cpp
  segmentation/spectral_clustering.cpp
)
set(CMX_CONTACT_SOURCES
  contact/contact_detection.cpp
)
set(CMX_MOTION_SOURCES
  motion/object_motion.cpp
  motion/object_tracking.cpp
)
set(CMX_ROBOT_SOURCES
  robot/articulation.cpp
  robot/cylinder_refine.cpp
  robot/handle_detection.cpp
  robot/robot.cpp
)
set(CMX_INTERACTION_SOURCES
  interaction/interaction_analysis.cpp
)
set(CMX_PIPELINE_SOURCES
  pipeline.cpp
)

# core/: cameras, images, sequences, clouds, options and file formats; no stage depends on less.
# Its own library, so that the readers can be built alone (the fuzz targets, tests/fuzz/).
add_library(cmx_core STATIC ${CMX_CORE_SOURCES})
target_include_directories(cmx_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(cmx_core SYSTEM PRIVATE ${NANOFLANN_INCLUDE_DIR})
target_compile_definitions(cmx_core PRIVATE CMX_VERSION="${PROJECT_VERSION}")
target_include_directories(cmx_core PRIVATE ${CMX_GENERATED_DIR})
add_dependencies(cmx_core cmx_commit_stamp)
target_link_libraries(cmx_core
  PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json
  PRIVATE PNG::PNG OpenEXR::OpenEXR ${OpenCV_LIBS})
cmx_warnings(cmx_core)

# One library per stage. The PUBLIC links follow the folder picture of docs/architecture.md, and
# tests/CMakeLists.txt links each library whole with only these (link_check_*), so a call into a
# stage a library does not list fails to build.
function(cmx_stage_library name)
  add_library(${name} STATIC ${ARGN})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  cmx_warnings(${name})
endfunction()

cmx_stage_library(cmx_registration ${CMX_REGISTRATION_SOURCES})
target_link_libraries(cmx_registration PUBLIC cmx_core PRIVATE ${OpenCV_LIBS})

cmx_stage_library(cmx_segmentation ${CMX_SEGMENTATION_SOURCES})
target_include_directories(cmx_segmentation SYSTEM PRIVATE ${SPECTRA_INCLUDE_DIR})
target_link_libraries(cmx_segmentation PUBLIC cmx_core PRIVATE ${OpenCV_LIBS})

cmx_stage_library(cmx_contact ${CMX_CONTACT_SOURCES})
target_link_libraries(cmx_contact PUBLIC cmx_core)

cmx_stage_library(cmx_motion ${CMX_MOTION_SOURCES})
target_link_libraries(cmx_motion PUBLIC cmx_registration cmx_segmentation)

cmx_stage_library(cmx_robot ${CMX_ROBOT_SOURCES})
target_include_directories(cmx_robot SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_link_libraries(cmx_robot PUBLIC cmx_core PRIVATE ${PCL_LIBRARIES} Ceres::ceres)

cmx_stage_library(cmx_interaction ${CMX_INTERACTION_SOURCES})
target_link_libraries(cmx_interaction PUBLIC cmx_contact cmx_motion cmx_segmentation)

# The pipeline of `cmx run`: every stage above, wired.
cmx_stage_library(cmx_pipeline ${CMX_PIPELINE_SOURCES})
target_link_libraries(cmx_pipeline PUBLIC cmx_interaction cmx_registration cmx_robot)

set(CMX_STAGE_LIBRARIES cmx_core cmx_registration cmx_segmentation cmx_contact cmx_motion cmx_robot
    cmx_interaction cmx_pipeline PARENT_SCOPE)
