# libcmx: the method of the paper, one folder per stage.
set(CMX_CORE_SOURCES
  core/camera.cpp
  core/image_io.cpp
  core/sequence.cpp
  core/point_cloud.cpp
  core/backproject.cpp
  core/options.cpp
  core/log.cpp
  core/npy.cpp
  core/ply.cpp
  core/trajectory_io.cpp
  core/fs.cpp
  core/output_dir.cpp
  core/threads.cpp
  core/json_read.cpp
  core/run_folder.cpp
  core/proximity.cpp
)
set(CMX_REGISTRATION_SOURCES
  registration/rigid_estimation.cpp
  registration/kdtree.cpp
  registration/warp.cpp
  registration/stiffness_graph.cpp
  registration/cloud_check.cpp
  registration/correspondence.cpp
  registration/normal_equations.cpp
  registration/two_level_preconditioner.cpp
  registration/nonrigid_options.cpp
  registration/nonrigid_icp.cpp
  registration/rigid_icp.cpp
  registration/image_flow.cpp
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
  PRIVATE OpenImageIO::OpenImageIO)
cmx_warnings(cmx_core)

add_library(cmxlib STATIC
  ${CMX_REGISTRATION_SOURCES}
  ${CMX_SEGMENTATION_SOURCES}
  ${CMX_CONTACT_SOURCES}
  ${CMX_MOTION_SOURCES}
  ${CMX_ROBOT_SOURCES}
  ${CMX_INTERACTION_SOURCES}
  ${CMX_PIPELINE_SOURCES}
)
set_target_properties(cmxlib PROPERTIES OUTPUT_NAME cmx)
target_include_directories(cmxlib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(cmxlib SYSTEM PRIVATE ${NANOFLANN_INCLUDE_DIR} ${SPECTRA_INCLUDE_DIR} ${PCL_INCLUDE_DIRS})
target_link_libraries(cmxlib
  PUBLIC cmx_core Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json
  PRIVATE OpenImageIO::OpenImageIO ${OpenCV_LIBS} ${PCL_LIBRARIES} Ceres::ceres)
cmx_warnings(cmxlib)
