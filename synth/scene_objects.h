#pragma once
// Inside the scene builder (synth/scene.cpp): the pieces the object builders share with it, and
// the builders of the three scene types (drawer, door, pitcher; synth/scene_objects.cpp).
#include <Eigen/Geometry>
#include <algorithm>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "synth/json_fields.h"
#include "synth/random.h"
#include "synth/scene.h"

namespace cmx::synth::detail {

using Eigen::Isometry3d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::Vector3f;
constexpr double kPi = 3.14159265358979323846;
constexpr float kPalmHalfLength = 0.045f, kPalmHalfWidth = 0.04f, kPalmHalfThick = 0.0125f;

// Kinematics: the minimum-jerk profile s(tau) on [0, 1], and rigid motions built from parts.
inline double MinJerk(double tau) {
  tau = std::clamp(tau, 0.0, 1.0);
  return tau * tau * tau * (10 - 15 * tau + 6 * tau * tau);
}

inline Isometry3d Translation(const Vector3d& t) {
  Isometry3d T = Isometry3d::Identity();
  T.translation() = t;
  return T;
}
inline Isometry3d RotationAbout(const Vector3d& pivot, const Vector3d& axis, double angle) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  T.translation() = pivot - T.linear() * pivot;
  return T;
}
inline Isometry3d FromAxes(const Vector3d& x, const Vector3d& y, const Vector3d& z, const Vector3d& origin) {
  Isometry3d T = Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = origin;
  return T;
}

// The actor as the scene file gives it (lengths [m], times [s]).
struct ActorSpec {
  Vector3d shoulder, start, end;
  double speed, start_delay, grasp_pause, release_pause, approach_distance, grasp_gap;
  double upper_len, fore_len, upper_r, fore_r;
  Vector3d elbow_pole;
};

struct Builder {
  SceneModel model;
  std::map<std::string, Material> materials;
  std::vector<Isometry3d> rest;  // world-from-part at rest, per part
  std::string file;

  int AddPart(const std::string& name, const std::string& role, const std::string& object, TriMesh mesh,
              const std::string& material, const Isometry3d& T_world_part) {
    for (const auto& p : model.parts)
      if (p.name == name) throw std::invalid_argument(file + ": two parts are named '" + name + "'");
    Part p;
    p.id = static_cast<int>(model.parts.size()) + 1;
    p.name = name;
    p.role = role;
    p.object = object;
    p.mesh = std::move(mesh);
    auto it = materials.find(material);
    if (it == materials.end()) throw std::invalid_argument(file + ": unknown material '" + material + "' (part " + name + ")");
    p.material = it->second;
    p.material.seed = HashKey(model.seed, HashString(name.c_str()));
    model.parts.push_back(std::move(p));
    rest.push_back(T_world_part);
    return static_cast<int>(model.parts.size()) - 1;
  }
};

// What an object builder hands to the animation.
struct ObjectSetup {
  std::string object;
  std::vector<int> moved;    // part indices
  std::vector<int> handles;  // part indices
  Isometry3d T_world_hand_grasp = Isometry3d::Identity();  // palm frame at the grasp, object at rest
  double duration = 1;       // of the whole object motion [s]
  std::function<Isometry3d(double)> delta;  // world motion of the moved parts at time tau [s] in [0, duration]
  JointTruth joint;
};

// The object of each scene type: its parts added to `b`, its motion and grasp. `f`: the scene
// file's "object" fields.
ObjectSetup BuildDrawer(Builder& b, Fields f, const ActorSpec& actor);
ObjectSetup BuildDoor(Builder& b, Fields f, const ActorSpec& actor);
ObjectSetup BuildPitcher(Builder& b, Fields f, const ActorSpec& actor);

}  // namespace cmx::synth::detail
