# The synthetic RGBD generator: scenes, meshes, articulation, actor, Embree ray caster, noise.
# cmx_synth_scene: scene files to meshes and motions, no ray caster (also built for fuzz_scene).
add_library(cmx_synth_scene STATIC
  mesh.cpp
  scene.cpp
  scene_objects.cpp
)
target_include_directories(cmx_synth_scene PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cmx_synth_scene PUBLIC cmx_core)
cmx_warnings(cmx_synth_scene)

add_library(cmx_synth STATIC
  raycaster.cpp
  noise.cpp
  synth.cpp
)
target_link_libraries(cmx_synth PUBLIC cmx_synth_scene PRIVATE embree)
cmx_warnings(cmx_synth)
