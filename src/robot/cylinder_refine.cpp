#include "robot/cylinder_refine.h"

#include <ceres/ceres.h>
#include <ceres/sphere_manifold.h>

#include <Eigen/Geometry>
#include <cmath>

namespace cmx {
namespace robot_detail {
namespace {

// Radial residual of one point: distance to the axis line minus the radius. The axis point is
// p0 + a e1 + b e2 with e1, e2 spanning the plane normal to the initial axis, which removes the
// free slide of the point along the axis (the problem stays full rank).
struct RadialResidual {
  RadialResidual(const Eigen::Vector3d& x, const Eigen::Vector3d& p0, const Eigen::Vector3d& e1, const Eigen::Vector3d& e2)
      : x(x), p0(p0), e1(e1), e2(e2) {}
  template <class T>
  bool operator()(const T* const d, const T* const ab, const T* const r, T* residual) const {
    const Eigen::Matrix<T, 3, 1> dir(d[0], d[1], d[2]);
    const Eigen::Matrix<T, 3, 1> p = p0.cast<T>() + ab[0] * e1.cast<T>() + ab[1] * e2.cast<T>();
    const Eigen::Matrix<T, 3, 1> v = x.cast<T>() - p;
    // |v x d| / |d|: the manifold keeps |d| = 1, the division keeps the Jacobian exact anyway.
    residual[0] = v.cross(dir).norm() / dir.norm() - r[0];
    return true;
  }
  Eigen::Vector3d x, p0, e1, e2;
};

}  // namespace

bool RefineCylinder(const std::vector<Eigen::Vector3d>& points, double loss_scale, Eigen::Vector3d& point,
                    Eigen::Vector3d& axis, double& radius) {
  if (points.size() < 5) return false;
  const Eigen::Vector3d d0 = axis.normalized();
  const Eigen::Vector3d e1 = d0.unitOrthogonal();
  const Eigen::Vector3d e2 = d0.cross(e1);
  double d[3] = {d0.x(), d0.y(), d0.z()};
  double ab[2] = {0, 0};
  double r = radius;
  ceres::Problem problem;
  for (const Eigen::Vector3d& x : points) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RadialResidual, 1, 3, 2, 1>(new RadialResidual(x, point, e1, e2)),
                             new ceres::CauchyLoss(0.5 * loss_scale), d, ab, &r);
  }
  problem.SetManifold(d, new ceres::SphereManifold<3>());
  problem.SetParameterLowerBound(&r, 0, 1e-4);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 50;
  so.num_threads = 1;  // tiny problem; deterministic
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable()) return false;
  const Eigen::Vector3d dn = Eigen::Vector3d(d[0], d[1], d[2]).normalized();
  const Eigen::Vector3d pn = point + ab[0] * e1 + ab[1] * e2;
  if (!dn.allFinite() || !pn.allFinite() || !std::isfinite(r)) return false;
  axis = dn;
  point = pn;
  radius = r;
  return true;
}

}  // namespace robot_detail
}  // namespace cmx
