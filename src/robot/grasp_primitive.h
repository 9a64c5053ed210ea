#pragma once
// Handle detection and the cylinder grasp primitive (paper §5.1.1).
//
// Plane rule (door, drawer): RANSAC plane on the object segment; points standing in front of
// the plane (towards the camera) are handle candidates; their largest Euclidean cluster near
// the contact point is the handle; a cylinder (PCL RANSAC with normals, refined with Ceres)
// is the grasp primitive. Near-contact rule (pitcher, whose handle is not on a plane): the
// cylinder is fitted to the segment points near the contact point. All in the camera frame.
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "robot/robot_options.h"

namespace cmx {

struct CylinderFit {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   ///< on the axis, at the middle of the inliers' extent [m]
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();   ///< unit direction (sign: largest component positive)
  double radius = 0;        ///< [m]
  double length = 0;        ///< percentile extent of the inliers along the axis [m]
  double rms = 0;           ///< rms radial residual of the inliers [m]
  std::vector<int> inliers; ///< indices into the fitted points
  bool refined = false;     ///< Ceres refinement ran and converged
  std::string seed;         ///< which hypothesis won: "ransac" or "pca"
  double noise_sigma = 0;   ///< robust sigma of the radial residuals [m]
  double threshold = 0;     ///< inlier distance used in the end [m]
};

/// Cylinder on points with unit normals. Two hypotheses: RANSAC with PCL's
/// SampleConsensusModelCylinder (own loop seeded by options.seed; needs usable normals) and the
/// points' principal axis with a circle fit across it (a bar handle is elongated; needs no
/// normals, which are poor on a 2 cm bar seen by a noisy sensor). Each is refined with Ceres
/// (Cauchy loss); the one with more inliers wins; then the threshold widens to noise_factor
/// robust sigmas of the residuals (at least cylinder_distance_threshold, at least
/// `noise_sigma` * noise_factor when the caller knows the noise) and the fit is refined again.
/// Throws std::runtime_error when fewer than min_handle_points are given or no cylinder within
/// the radius limits gathers cylinder_min_inlier_fraction of the points.
CylinderFit FitCylinder(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                        const RobotOptions& options, double noise_sigma = 0);

struct GraspPrimitive {
  std::string rule;                     ///< "plane_outliers" or "near_contact"
  CylinderFit cylinder;                 ///< in the camera frame; inliers index the segment
  /// Grasp frame (camera from grasp): origin = cylinder centre, z = approach direction (towards
  /// the handle), x = handle axis, y = z x x (the direction the fingers close along).
  Eigen::Isometry3d T_cam_grasp = Eigen::Isometry3d::Identity();
  Eigen::Vector3d approach = Eigen::Vector3d::UnitZ();  ///< unit approach direction
  // Diagnostics.
  Eigen::Vector4d plane = Eigen::Vector4d::Zero();  ///< n.x + d = 0, n towards the camera (plane rule)
  double plane_inlier_fraction = 0;     ///< share of the segment on the plane
  double plane_noise_sigma = 0;         ///< robust sigma of the segment's plane distances [m]
  int segment_points = 0;
  int handle_candidates = 0;            ///< points fed to the cylinder fit
  std::vector<int> handle_indices;      ///< the candidate points (indices into the segment)
};

/// Detects the handle on the object segment (camera frame, at onset) next to the contact point.
/// Throws std::runtime_error with the reason when no handle can be found (a planar segment
/// with no off-plane points, no candidate cluster near the contact, no cylinder) — never a
/// made-up handle.
GraspPrimitive DetectHandle(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                            const Eigen::Vector3d& contact_point, const RobotOptions& options);

/// The object segment can miss part of a bar handle (its points dropped out of the motion
/// inliers): grows the fitted cylinder along its axis over `points` (e.g. the whole frame-0
/// cloud), taking points within the fit's radius + threshold of the axis that continue the bar
/// without a gap above options.cluster_tolerance, and re-centres it and updates its length.
/// Returns how many points it added.
int ExtendAlongAxis(const std::vector<Eigen::Vector3f>& points, const RobotOptions& options, GraspPrimitive* grasp);

}  // namespace cmx
