#pragma once
// The warp field's parameterization (the paper's §3.2): one 6DOF rigid transform per model
// point, T_i = (alpha, beta, gamma, d) about the point itself,
//   T_i(p) = R(alpha, beta, gamma) (p - x_i) + x_i + d,   R = Rz(gamma) Ry(beta) Rx(alpha),
// so that d is the point's own displacement and the angles are its rotation.
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace cmx {

using Vector6d = Eigen::Matrix<double, 6, 1>;

/// Rotation of the Euler angles (alpha, beta, gamma): R = Rz(gamma) Ry(beta) Rx(alpha).
Eigen::Matrix3d EulerToRotation(double alpha, double beta, double gamma);

/// R = Rz(gamma) Ry(beta) Rx(alpha) and its partial derivatives by alpha, beta and gamma.
struct EulerRotation {
  Eigen::Matrix3d R, dA, dB, dG;
};
EulerRotation EulerWithDerivatives(double alpha, double beta, double gamma);

/// Per-point parameters (alpha, beta, gamma, d) about the point x as a transform of the camera
/// frame: p' = R (p - x) + x + d.
Eigen::Isometry3d WarpParamsToIsometry(const Vector6d& params, const Eigen::Vector3d& x);
/// Inverse of WarpParamsToIsometry (angles from the rotation; unique for |beta| < 90 deg).
Vector6d IsometryToWarpParams(const Eigen::Isometry3d& T, const Eigen::Vector3d& x);

}  // namespace cmx
