#pragma once
// Scores of the robot stage against ground truth (pure functions, used by cmx eval).
// All inputs in one common frame (eval maps the truth into the camera frame).
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>

#include "robot/robot.h"

namespace cmx {

/// Angle between two axes, sign-agnostic (an axis and its negation are the same joint) [deg].
double AxisAngleErrorDeg(const Eigen::Vector3d& estimated_axis, const Eigen::Vector3d& true_axis);

/// Distance between the estimated and the true axis line, measured where it matters: the point
/// of the true line nearest `at` (e.g. the handle / contact point) to the estimated line [m].
/// For parallel lines this is their separation anywhere.
double AxisLineDistance(const Eigen::Vector3d& estimated_point, const Eigen::Vector3d& estimated_axis,
                        const Eigen::Vector3d& true_point, const Eigen::Vector3d& true_axis, const Eigen::Vector3d& at);

/// |span(estimated) - span(true)| with span = hi - lo; the joint's unit (rad or m). Range
/// relative to onset vs absolute joint values: only the spans are compared.
double RangeError(double estimated_lo, double estimated_hi, double true_lo, double true_hi);

/// Distance between estimated and true handle (grasp primitive) centre [m].
double HandlePositionError(const Eigen::Vector3d& estimated_center, const Eigen::Vector3d& true_center);

/// |estimated - true| radius [m].
double RadiusError(double estimated_radius, double true_radius);

/// The truth of one interaction as eval derives it, everything in the camera frame.
struct RobotTruth {
  std::string joint_type;  ///< "revolute" | "prismatic" | "free"
  Eigen::Vector3d joint_axis = Eigen::Vector3d::UnitZ(), joint_pivot = Eigen::Vector3d::Zero();
  double range_lo = 0, range_hi = 0;  ///< rad / m
  Eigen::Vector3d contact_point = Eigen::Vector3d::Zero();  ///< at onset: where the axis line distance is measured
  bool has_handle = false;  ///< the fields below are known
  Eigen::Vector3d handle_center = Eigen::Vector3d::Zero(), handle_axis = Eigen::Vector3d::UnitX();  ///< at onset
  double handle_radius = 0;  ///< [m]; 0 = unknown (no radius error)
};

/// Scores in the units of metrics.json; `joint` / `handle` say which groups apply (the joint
/// scores need the right joint type; the handle scores a detected handle and a known truth).
struct RobotScores {
  bool joint_type_correct = false;
  bool joint = false;
  double axis_error_deg = 0, axis_line_distance_mm = 0;
  double range_error = 0;  ///< degrees (revolute) or mm (prismatic)
  std::string range_unit;  ///< "deg" | "mm"
  bool handle = false, radius_known = false;
  double handle_position_error_mm = 0, handle_axis_error_deg = 0, handle_radius_error_mm = 0;
};
RobotScores ScoreRobot(const RobotSummary& estimate, const RobotTruth& truth);
/// {"joint_type", "joint_type_correct", "axis_error_deg", "axis_line_distance_mm", "range_error_deg"
/// or "range_error_mm", "handle_detected", "handle_position_error_mm", "handle_axis_error_deg",
/// "handle_radius_error_mm"}; scores that do not apply are null.
nlohmann::ordered_json RobotScoresToJson(const RobotSummary& estimate, const RobotScores& scores);

}  // namespace cmx
