#include "robot/articulation_metrics.h"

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

}  // namespace cmx
