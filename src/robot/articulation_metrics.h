#pragma once
// Scores of the robot stage against ground truth (pure functions, used by cmx eval).
// All inputs in one common frame (eval maps the truth into the camera frame).
#include <Eigen/Core>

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

}  // namespace cmx
