#pragma once
// Articulation model from an object's pose series: revolute, prismatic or free.
//
// Input: motions T_t relative to the onset frame (p_t = T_t * p_onset), camera frame, and a
// reference point (the contact point at onset) where position residuals are measured.
// Revolute: T_t x = R(w, a_t) (x - c) + c. The axis w is the principal eigenvector of
// sum_t v_t v_t^T (v_t = log R_t, weights the frames by angle^2, sign-free); a_t is the twist
// of R_t about w; the point c solves sum_t |(I - R(w, a_t)) c - t_t|^2 (null space along w
// fixed at the foot of the reference point). Prismatic: T_t x = x + d_t u, u the principal
// direction of the reference point's displacements. Robust: trim_frames at each end are left
// out of the fit, then frames whose residual exceeds outlier_sigma robust sigmas are dropped
// and the fit repeated. Values (angle / distance) are reported for every frame. The joint
// tolerances widen to noise_factor times the pose jitter (second differences), so noisy poses
// of a hinge stay a hinge while a tumbling motion's systematic residual stays "free".
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "robot/robot_options.h"

namespace cmx {

struct JointFitSummary {
  bool valid = false;
  double rms_position = 0;      ///< rms residual at the reference point over inlier frames [m]
  double rms_rotation_deg = 0;  ///< rms rotation residual over inlier frames [deg]
  double score = 0;             ///< max(rms_position / tol, rms_rotation / tol); <= 1 fits
  int inlier_frames = 0;
};

struct ArticulationModel {
  std::string type = "free";  ///< "revolute" | "prismatic" | "free"
  Eigen::Vector3d axis = Eigen::Vector3d::Zero();   ///< unit: rotation axis / slide direction (zero for free)
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< revolute: axis point nearest the reference [m]
  std::vector<double> values;   ///< per frame: angle [rad] (revolute) / distance [m] (prismatic), 0 at onset
  std::vector<double> values_smoothed;  ///< moving median (range_smoothing frames) over inlier frames; outliers keep their raw value
  std::vector<int> inlier;      ///< per frame: 1 if its residual is within the robust threshold
  double range_lo = 0, range_hi = 0;  ///< min / max of values_smoothed over inlier frames
  std::vector<double> position_residual;   ///< per frame, at the reference point [m]
  std::vector<double> rotation_residual_deg;  ///< per frame [deg]
  double rms_position = 0, rms_rotation_deg = 0;  ///< of the chosen model over inlier frames
  double confidence = 0;        ///< [0, 1]: exp(-score^2 / 2) * inlier share; free: 1 - best joint's
  double noise_position = 0;      ///< pose jitter at the reference point, as an rms residual [m]
  double noise_rotation_deg = 0;  ///< rotation jitter, as an rms residual [deg]
  double position_tolerance = 0, rotation_tolerance_deg = 0;  ///< used: the options' widened to noise_factor x jitter
  double max_rotation_deg = 0;  ///< largest observed rotation from onset
  double max_displacement = 0;  ///< largest observed displacement of the reference point [m]
  JointFitSummary revolute, prismatic;  ///< both candidate fits, for the record
  std::string reason;           ///< why this type was chosen
};

/// Throws std::invalid_argument when fewer than options.min_frames motions are given or a
/// motion is not finite.
ArticulationModel FitArticulation(const std::vector<Eigen::Isometry3d>& motions, const Eigen::Vector3d& reference_point,
                                  const RobotOptions& options);

/// The motion the model predicts for a joint value (revolute: angle [rad], prismatic: [m]);
/// identity for free.
Eigen::Isometry3d JointMotion(const ArticulationModel& model, double value);

}  // namespace cmx
