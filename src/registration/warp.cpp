#include "registration/warp.h"

#include <algorithm>
#include <cmath>

namespace cmx {

using Eigen::Matrix3d;
using Eigen::Vector3d;

EulerRotation EulerWithDerivatives(double a, double b, double g) {
  const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b), cg = std::cos(g),
               sg = std::sin(g);
  Matrix3d Rx, Ry, Rz, dRx, dRy, dRz;
  Rx << 1, 0, 0, 0, ca, -sa, 0, sa, ca;
  Ry << cb, 0, sb, 0, 1, 0, -sb, 0, cb;
  Rz << cg, -sg, 0, sg, cg, 0, 0, 0, 1;
  dRx << 0, 0, 0, 0, -sa, -ca, 0, ca, -sa;
  dRy << -sb, 0, cb, 0, 0, 0, -cb, 0, -sb;
  dRz << -sg, -cg, 0, cg, -sg, 0, 0, 0, 0;
  EulerRotation e;
  const Matrix3d RzRy = Rz * Ry;
  e.R = RzRy * Rx;
  e.dA = RzRy * dRx;
  e.dB = Rz * dRy * Rx;
  e.dG = dRz * Ry * Rx;
  return e;
}

Eigen::Matrix3d EulerToRotation(double alpha, double beta, double gamma) {
  return (Eigen::AngleAxisd(gamma, Vector3d::UnitZ()) * Eigen::AngleAxisd(beta, Vector3d::UnitY()) *
          Eigen::AngleAxisd(alpha, Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Isometry3d WarpParamsToIsometry(const Vector6d& params, const Eigen::Vector3d& x) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const Matrix3d R = EulerToRotation(params[0], params[1], params[2]);
  T.linear() = R;
  T.translation() = x + params.tail<3>() - R * x;
  return T;
}

Vector6d IsometryToWarpParams(const Eigen::Isometry3d& T, const Eigen::Vector3d& x) {
  const Matrix3d R = T.linear();
  // R = Rz(g) Ry(b) Rx(a): R(2,0) = -sin b, R(2,1) = cos b sin a, R(2,2) = cos b cos a,
  // R(1,0) = sin g cos b, R(0,0) = cos g cos b.
  Vector6d p;
  p[1] = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
  p[0] = std::atan2(R(2, 1), R(2, 2));
  p[2] = std::atan2(R(1, 0), R(0, 0));
  p.tail<3>() = T.translation() - x + R * x;
  return p;
}

}  // namespace cmx
