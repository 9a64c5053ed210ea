#pragma once
// Dense point trajectories: position of every model point in every tracked frame, in the
// camera frame [m]. Frame-major storage, as trajectories.npy [frames, points, 3].
#include <Eigen/Core>
#include <vector>

namespace cmx {

struct PointTrajectories {
  int frames = 0;
  int points = 0;
  std::vector<Eigen::Vector3f> positions;  ///< [frame * points + point]

  PointTrajectories() = default;
  PointTrajectories(int f, int p) : frames(f), points(p), positions(static_cast<size_t>(f) * p, Eigen::Vector3f::Zero()) {}
  Eigen::Vector3f& at(int frame, int point) { return positions[static_cast<size_t>(frame) * points + point]; }
  const Eigen::Vector3f& at(int frame, int point) const { return positions[static_cast<size_t>(frame) * points + point]; }
};

}  // namespace cmx
