#pragma once
// Plain rigid ICP with the non-rigid ICP's data term (point-to-plane plus w_point times
// point-to-point): the baseline the warp field must beat on articulated motion.
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "core/point_cloud.h"

namespace cmx {

struct RigidIcpOptions {
  int max_iterations = 30;             ///< correspondence updates
  double point_to_point_weight = 0.1;  ///< w_point, as in the non-rigid data term (0 = pure point-to-plane)
  double max_distance = 0.03;          ///< reject pairs farther apart [m]
  double max_normal_angle_deg = 60;    ///< reject pairs whose normals differ by more [deg]
  double convergence_translation = 1e-5;  ///< stop when the update moves less than this [m] ...
  double convergence_rotation_deg = 1e-3; ///< ... and rotates less than this [deg]
  /// Also stop when the update lowers the pairs' energy (linearized, the same pairs) by less
  /// than this fraction of it: with sensor noise the pairs change every iteration and the pose
  /// jitters above the step thresholds without the fit improving. 0 = off.
  double convergence_energy_ratio = 0;
  /// Degeneracy: the update is kept only along the directions the pairs constrain, those whose
  /// eigenvalue of the (scale-normalized) normal equations is at least this fraction of the
  /// largest; along the others (a plane sliding in itself) the pose keeps its start. 0 = off.
  double min_constraint_ratio = 0;
  /// With colours on both clouds: reject pairs whose chromaticity rgb / (r + g + b) differs by
  /// more (Euclidean), e.g. an object's points paired with the hand in front of them. 0 = off.
  double max_chromaticity_difference = 0;

  template <class F>
  void ForEachField(F&& f) {
    f("max_iterations", max_iterations, "ICP iterations (correspondence updates)");
    f("point_to_point_weight", point_to_point_weight, "point-to-point weight (0 = pure point-to-plane)");
    f("max_distance", max_distance, "correspondence rejection distance [m]");
    f("max_normal_angle_deg", max_normal_angle_deg, "correspondence rejection normal angle [deg]");
    f("convergence_translation", convergence_translation, "stop below this update translation [m]");
    f("convergence_rotation_deg", convergence_rotation_deg, "stop below this update rotation [deg]");
    f("convergence_energy_ratio", convergence_energy_ratio, "also stop when the update lowers the pairs' energy by less than this fraction of it (0 = off)");
    f("max_chromaticity_difference", max_chromaticity_difference, "reject pairs whose chromaticity differs by more, with colours on both clouds (0 = off)");
    f("min_constraint_ratio", min_constraint_ratio, "update only along directions whose eigenvalue is at least this fraction of the largest (0 = off)");
  }
  void Check() const;
};

struct RigidIcpResult {
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();  ///< maps source points onto the target
  int iterations = 0;
  bool converged = false;
  int correspondences = 0;  ///< in the last iteration
  double rmse = 0;          ///< point-to-plane RMS of the last iteration's pairs [m]
};

class PointKdTree;
class PixelGridNearest;

/// Point-to-plane ICP of `source` to `target` (target normals), from `initial`. Throws
/// std::invalid_argument on degenerate clouds (see CheckRegistrationCloud). `target_tree`:
/// a kd-tree over target.points, to share one between several starts (null: built here).
RigidIcpResult RegisterRigidIcp(const PointCloud& source, const PointCloud& target, const RigidIcpOptions& options = {},
                                const Eigen::Isometry3d& initial = Eigen::Isometry3d::Identity(),
                                const PointKdTree* target_tree = nullptr);
/// The same on the target frame's pixel grid (`target_grid` indexes `target`): the same pairs
/// as a kd-tree where the grid applies, with far fewer distance tests on a 640x480 frame.
RigidIcpResult RegisterRigidIcp(const PointCloud& source, const PointCloud& target, const RigidIcpOptions& options,
                                const Eigen::Isometry3d& initial, const PixelGridNearest& target_grid);

}  // namespace cmx
