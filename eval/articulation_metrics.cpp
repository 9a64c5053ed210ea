#include "eval/articulation_metrics.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace cmx {

double AxisAngleErrorDeg(const Eigen::Vector3d& estimated_axis, const Eigen::Vector3d& true_axis) {
  const double ne = estimated_axis.norm(), nt = true_axis.norm();
  if (!(ne > 0) || !(nt > 0)) throw std::invalid_argument("AxisAngleErrorDeg: zero-length axis");
  // atan2(|a x b|, |a . b|) is accurate for small angles, and |.| of the dot makes it sign-free.
  const Eigen::Vector3d a = estimated_axis / ne, b = true_axis / nt;
  return std::atan2(a.cross(b).norm(), std::abs(a.dot(b))) * 180.0 / M_PI;
}

double AxisLineDistance(const Eigen::Vector3d& estimated_point, const Eigen::Vector3d& estimated_axis,
                        const Eigen::Vector3d& true_point, const Eigen::Vector3d& true_axis, const Eigen::Vector3d& at) {
  const double ne = estimated_axis.norm(), nt = true_axis.norm();
  if (!(ne > 0) || !(nt > 0)) throw std::invalid_argument("AxisLineDistance: zero-length axis");
  const Eigen::Vector3d e = estimated_axis / ne, t = true_axis / nt;
  const Eigen::Vector3d q = true_point + t * t.dot(at - true_point);  // foot of `at` on the true line
  const Eigen::Vector3d r = q - estimated_point;
  return (r - e * e.dot(r)).norm();
}

double RangeError(double estimated_lo, double estimated_hi, double true_lo, double true_hi) {
  return std::abs(std::abs(estimated_hi - estimated_lo) - std::abs(true_hi - true_lo));
}

double HandlePositionError(const Eigen::Vector3d& estimated_center, const Eigen::Vector3d& true_center) {
  return (estimated_center - true_center).norm();
}

double RadiusError(double estimated_radius, double true_radius) { return std::abs(estimated_radius - true_radius); }

RobotScores ScoreRobot(const RobotSummary& e, const RobotTruth& t) {
  RobotScores s;
  s.joint_type_correct = e.joint_type == t.joint_type;
  if (s.joint_type_correct && t.joint_type != "free") {
    s.joint = true;
    s.axis_error_deg = AxisAngleErrorDeg(e.joint_axis, t.joint_axis);
    const double range = RangeError(e.range_lo, e.range_hi, t.range_lo, t.range_hi);
    if (t.joint_type == "revolute") {
      s.axis_line_distance_mm = 1000 * AxisLineDistance(e.joint_point, e.joint_axis, t.joint_pivot, t.joint_axis, t.contact_point);
      s.range_error = range * 180.0 / M_PI;
      s.range_unit = "deg";
    } else {
      s.range_error = 1000 * range;
      s.range_unit = "mm";
    }
  }
  if (e.has_grasp && t.has_handle) {
    s.handle = true;
    s.handle_position_error_mm = 1000 * HandlePositionError(e.handle_center, t.handle_center);
    s.handle_axis_error_deg = AxisAngleErrorDeg(e.handle_axis, t.handle_axis);
    s.radius_known = t.handle_radius > 0;
    if (s.radius_known) s.handle_radius_error_mm = 1000 * RadiusError(e.handle_radius, t.handle_radius);
  }
  return s;
}

nlohmann::ordered_json RobotScoresToJson(const RobotSummary& e, const RobotScores& s) {
  using J = nlohmann::ordered_json;
  J j;
  j["joint_type"] = e.joint_type;
  j["joint_type_correct"] = s.joint_type_correct;
  j["joint_confidence"] = e.confidence;
  j["axis_error_deg"] = s.joint ? J(s.axis_error_deg) : J();
  j["axis_line_distance_mm"] = s.joint && s.range_unit == "deg" ? J(s.axis_line_distance_mm) : J();
  j["range_error_deg"] = s.joint && s.range_unit == "deg" ? J(s.range_error) : J();
  j["range_error_mm"] = s.joint && s.range_unit == "mm" ? J(s.range_error) : J();
  j["handle_detected"] = e.has_grasp;
  j["handle_rule"] = e.rule;
  j["handle_position_error_mm"] = s.handle ? J(s.handle_position_error_mm) : J();
  j["handle_axis_error_deg"] = s.handle ? J(s.handle_axis_error_deg) : J();
  j["handle_radius_error_mm"] = s.handle && s.radius_known ? J(s.handle_radius_error_mm) : J();
  return j;
}

}  // namespace cmx
