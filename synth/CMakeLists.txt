# The synthetic RGBD generator: scenes, meshes, articulation, actor, Embree ray caster, noise.
add_library(cmx_synth STATIC
  mesh.cpp
  scene.cpp
  scene_objects.cpp
  raycaster.cpp
  noise.cpp
  synth.cpp
)
target_include_directories(cmx_synth PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cmx_synth PUBLIC cmxlib PRIVATE embree OpenImageIO::OpenImageIO)
cmx_warnings(cmx_synth)
