#pragma once
// Test support: a small analytic manipulation scene written as SEQ/ + RUN/ with the core writers,
// so tests and benchmarks of `cmx render` need no pipeline: a textured wall, a drawer front that
// slides towards the camera while a spherical "hand" touches it, and a run that is exactly
// right (trajectories, labels, contact points and object poses from the analytic motion).
#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/camera.h"

namespace cmx {

struct SyntheticRunSpec {
  int width = 160;          ///< image width [px] (fx = fy = 525 width / 640, centred principal point)
  int height = 120;         ///< image height [px]
  int frames = 30;          ///< sequence length [frames]
  int pixel_stride = 2;     ///< model points: every n-th pixel of frame 0
  int onset = 10;           ///< first frame in contact
  int offset = 20;          ///< last frame in contact
  bool write_cluster = true;  ///< write RUN/object_1_cluster.npy
};

struct SyntheticRun {
  Camera camera;
  int frames = 0, onset = 0, offset = 0, model_points = 0;
  double hand_radius = 0;                      ///< [m]
  std::vector<Eigen::Vector3f> hand_center;    ///< per frame, camera frame [m]
  std::vector<Eigen::Vector3f> contact_point;  ///< per frame (onset..offset valid; others NaN) [m]
  Eigen::Vector3f object_center0;              ///< centre of the drawer front at frame 0 [m]
};

/// Writes SEQ/ (TUM layout) and RUN/ (result.json, model.ply, trajectories.npy, labels.npy,
/// contact_1.txt, object_1_poses.txt, optionally object_1_cluster.npy).
SyntheticRun WriteSyntheticRun(const std::string& run_dir, const std::string& seq_dir, const SyntheticRunSpec& spec = {});

}  // namespace cmx
