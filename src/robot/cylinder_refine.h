#pragma once
// Internal: Ceres refinement of a cylinder (kept out of the PCL translation unit).
#include <Eigen/Core>
#include <vector>

namespace cmx {
namespace robot_detail {

/// Minimises sum_i cauchy(|(x_i - p) x d| - r), Cauchy scale loss_scale / 2 (posts and clutter
/// touching the bar barely pull), over the axis (unit d, point p moving
/// transversally to the initial axis) and the radius. Returns false (inputs unchanged) when
/// Ceres does not converge or the result is not finite.
bool RefineCylinder(const std::vector<Eigen::Vector3d>& points, double loss_scale, Eigen::Vector3d& point,
                    Eigen::Vector3d& axis, double& radius);

}  // namespace robot_detail
}  // namespace cmx
