#pragma once
// The scene model the generator renders: rigid parts (meshes in their own frames, materials),
// every part's pose per frame, the camera, and the ground truth of the interactions. Built from a
// scene file (scenes/README.md) by BuildScene(); nothing here includes Embree.
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/options.h"
#include "synth/mesh.h"

namespace cmx::synth {

/// Procedural surface colour in the part's own frame (solid textures: no UV mapping needed).
struct Material {
  std::string texture = "plain";        ///< plain | checker | stripes | noise
  Eigen::Vector3f color{0.7f, 0.7f, 0.7f};   ///< linear RGB in [0, 1]
  Eigen::Vector3f color2{0.5f, 0.5f, 0.5f};  ///< second colour of the pattern
  float scale = 0.05f;                  ///< pattern period / noise cell [m]
  int axis = 0;                         ///< stripes: part axis across the stripes (0 x, 1 y, 2 z)
  uint64_t seed = 0;                    ///< noise texture seed (scene seed mixed with the name)

  /// Albedo at a point of the part frame.
  Eigen::Vector3f Albedo(const Eigen::Vector3f& p_part) const;
};

struct Part {
  int id = 0;                 ///< label in labels/*.png (index + 1)
  std::string name;
  std::string role;           ///< actor | object | static
  std::string object;         ///< object name, "actor", or "" for static scenery
  TriMesh mesh;               ///< in the part frame
  Material material;
};

struct JointTruth {
  std::string type;                       ///< prismatic | revolute | free
  Eigen::Vector3d axis{0, 0, 1};          ///< world, unit
  Eigen::Vector3d pivot{0, 0, 0};         ///< world point on the axis
  double lo = 0, hi = 0;                  ///< radians (revolute, free) or metres (prismatic)
};

struct InteractionTruth {
  std::string object;
  std::vector<int> moved_part_ids;
  std::vector<int> handle_part_ids;       ///< subset of moved parts the hand grasps
  int hand_part_id = 0;
  int onset_frame = -1, offset_frame = -1;  ///< first / last frame with distance < threshold
  std::vector<double> hand_distance;        ///< per frame: hand-handle mesh distance [m]
  std::vector<Eigen::Vector3d> contact_points;  ///< per frame (all frames), world [m]
  JointTruth joint;
};

struct SceneModel {
  std::string name;           ///< scene name (file field "name")
  std::string type;           ///< pitcher_flip | drawer_open | door_open
  std::string source;         ///< file the scene came from (for messages)
  Json effective;             ///< the scene JSON after overrides (written next to the output)
  uint64_t seed = 0;
  int frames = 0;
  double fps = 30;
  std::string noise = "none";
  double contact_threshold = 0.01;
  Camera camera;
  Eigen::Isometry3d T_world_cam = Eigen::Isometry3d::Identity();
  Eigen::Vector3f light_dir{0, 0, 1};     ///< world, unit, towards the light
  float ambient = 0.3f;
  std::vector<Part> parts;                ///< parts[i].id == i + 1
  std::vector<std::vector<Eigen::Isometry3d>> T_world_part;  ///< [frame][part index]
  std::vector<double> timestamps;         ///< seconds, frame i at i / fps
  std::vector<InteractionTruth> interactions;
  double max_step_m = 0;                  ///< largest per-frame displacement of any vertex [m]
  double start_clearance_m = 0;           ///< actor's frame-0 distance to everything else [m]

  int FindPart(const std::string& name) const;  ///< index or -1
};

/// Validates a scene JSON (unknown fields, wrong types and impossible values throw
/// std::invalid_argument naming `source` and the field) and builds meshes, poses and truth.
/// `fields_only` stops once every field is read and checked, before the timeline and the
/// geometric checks (the fuzz target of the reader, tests/fuzz/fuzz_scene.cpp).
SceneModel BuildScene(const Json& scene, const std::string& source, bool fields_only = false);

}  // namespace cmx::synth
