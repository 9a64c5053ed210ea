#include "registration/rigid_estimation.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "core/check.h"

namespace cmx {

void RigidRansacOptions::Check() const {
  CheckPositive("max_iterations", max_iterations);
  CheckPositive("inlier_threshold", inlier_threshold);
  CheckRange("confidence", confidence, 1e-9, 1.0);
  CheckNonNegative("refine_iterations", refine_iterations);
  CheckNonNegative("min_sample_spread", min_sample_spread);
}

namespace {

Eigen::Isometry3d UmeyamaOf(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Vector3f>& dst,
                            const int* subset, int n) {
  Eigen::Matrix3Xd a(3, n), b(3, n);
  for (int k = 0; k < n; ++k) {
    const int i = subset ? subset[k] : k;
    a.col(k) = src[i].cast<double>();
    b.col(k) = dst[i].cast<double>();
  }
  // Eigen::umeyama: the similarity minimising sum |b - (s R a + t)|^2; with_scaling = false fixes
  // s = 1, the SVD of the cross-covariance with the reflection fix of Umeyama (1991) eq. 39.
  const Eigen::Matrix4d m = Eigen::umeyama(a, b, false);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = m.topLeftCorner<3, 3>();
  T.translation() = m.topRightCorner<3, 1>();
  if (!T.matrix().allFinite()) T = Eigen::Isometry3d::Identity();
  return T;
}

// Height of the triangle (a, b, c) over its longest side: small when the points are (nearly)
// collinear, where the rotation about the line is undetermined.
double TriangleSpread(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double twice_area = (b - a).cross(c - a).norm();
  const double longest = std::max({(b - a).norm(), (c - a).norm(), (c - b).norm()});
  return longest > 0 ? twice_area / longest : 0.0;
}

}  // namespace

Eigen::Isometry3d EstimateRigidUmeyama(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Vector3f>& dst) {
  if (src.size() != dst.size())
    throw std::invalid_argument("EstimateRigidUmeyama: " + std::to_string(src.size()) + " source vs " +
                                std::to_string(dst.size()) + " target points");
  if (src.size() < 3) throw std::invalid_argument("EstimateRigidUmeyama: needs >= 3 correspondences");
  return UmeyamaOf(src, dst, nullptr, static_cast<int>(src.size()));
}

Eigen::Isometry3d EstimateRigidUmeyama(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Vector3f>& dst,
                                       const std::vector<int>& subset) {
  if (src.size() != dst.size())
    throw std::invalid_argument("EstimateRigidUmeyama: " + std::to_string(src.size()) + " source vs " +
                                std::to_string(dst.size()) + " target points");
  if (subset.size() < 3) throw std::invalid_argument("EstimateRigidUmeyama: needs >= 3 correspondences");
  for (int i : subset)
    if (i < 0 || static_cast<size_t>(i) >= src.size())
      throw std::invalid_argument("EstimateRigidUmeyama: subset index " + std::to_string(i) + " out of range");
  return UmeyamaOf(src, dst, subset.data(), static_cast<int>(subset.size()));
}

RansacRigidResult EstimateRigidRansac(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Vector3f>& dst,
                                      const RigidRansacOptions& options) {
  options.Check();
  if (src.size() != dst.size())
    throw std::invalid_argument("EstimateRigidRansac: " + std::to_string(src.size()) + " source vs " +
                                std::to_string(dst.size()) + " target points");
  RansacRigidResult result;
  const int n = static_cast<int>(src.size());
  if (n < 3) return result;

  const double th2 = options.inlier_threshold * options.inlier_threshold;
  auto residual2 = [&](const Eigen::Isometry3d& T, int i) {
    return (T * src[i].cast<double>() - dst[i].cast<double>()).squaredNorm();
  };
  // MSAC cost: inliers count by their residual, outliers by the threshold.
  auto cost_of = [&](const Eigen::Isometry3d& T) {
    double c = 0;
    for (int i = 0; i < n; ++i) c += std::min(residual2(T, i), th2);
    return c;
  };
  auto inliers_of = [&](const Eigen::Isometry3d& T) {
    std::vector<int> in;
    for (int i = 0; i < n; ++i)
      if (residual2(T, i) < th2) in.push_back(i);
    return in;
  };

  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  double best_cost = std::numeric_limits<double>::infinity();
  Eigen::Isometry3d best = Eigen::Isometry3d::Identity();
  bool have = false;
  long needed = options.max_iterations;
  int it = 0;
  for (; it < options.max_iterations && it < needed; ++it) {
    int s[3];
    s[0] = pick(rng);
    do s[1] = pick(rng); while (s[1] == s[0] && n > 1);
    do s[2] = pick(rng); while ((s[2] == s[0] || s[2] == s[1]) && n > 2);
    // Both triangles must be well spread; a rigid motion also keeps the side lengths, so reject
    // samples whose sides disagree by more than the threshold (cheap pre-test).
    const Eigen::Vector3d a0 = src[s[0]].cast<double>(), a1 = src[s[1]].cast<double>(), a2 = src[s[2]].cast<double>();
    const Eigen::Vector3d b0 = dst[s[0]].cast<double>(), b1 = dst[s[1]].cast<double>(), b2 = dst[s[2]].cast<double>();
    if (TriangleSpread(a0, a1, a2) < options.min_sample_spread || TriangleSpread(b0, b1, b2) < options.min_sample_spread)
      continue;
    const double tol = 2 * options.inlier_threshold;
    if (std::abs((a1 - a0).norm() - (b1 - b0).norm()) > tol || std::abs((a2 - a0).norm() - (b2 - b0).norm()) > tol ||
        std::abs((a2 - a1).norm() - (b2 - b1).norm()) > tol)
      continue;
    const Eigen::Isometry3d T = UmeyamaOf(src, dst, s, 3);
    const double c = cost_of(T);
    if (c < best_cost) {
      best_cost = c;
      best = T;
      have = true;
      // Adaptive stop: with inlier ratio w, a clean sample is drawn within N = log(1-p)/log(1-w^3)
      // tries with probability p.
      const double w = static_cast<double>(inliers_of(T).size()) / n;
      if (options.confidence < 1.0 && w > 0) {
        const double miss = 1.0 - w * w * w;
        const long k = miss <= 0 ? 1 : static_cast<long>(std::ceil(std::log(1.0 - options.confidence) / std::log(miss)));
        needed = std::min<long>(options.max_iterations, std::max<long>(k, it + 1));
      }
    }
  }
  result.iterations = it;
  if (!have) return result;

  std::vector<int> in = inliers_of(best);
  for (int r = 0; r < options.refine_iterations && in.size() >= 3; ++r) {
    const Eigen::Isometry3d T = UmeyamaOf(src, dst, in.data(), static_cast<int>(in.size()));
    const double c = cost_of(T);
    if (!(c <= best_cost)) break;
    best_cost = c;
    best = T;
    std::vector<int> next = inliers_of(best);
    const bool same = next == in;
    in = std::move(next);
    if (same) break;
  }
  result.T_dst_src = best;
  result.inliers = std::move(in);
  double sum = 0;
  for (int i : result.inliers) sum += residual2(best, i);
  result.inlier_rms = result.inliers.empty() ? 0.0 : std::sqrt(sum / result.inliers.size());
  result.success = result.inliers.size() >= 3;
  return result;
}

float MedianDisplacement(const Eigen::Isometry3d& T, const std::vector<Eigen::Vector3f>& points) {
  if (points.empty()) return 0.f;
  std::vector<float> moved(points.size());
  for (size_t k = 0; k < points.size(); ++k) moved[k] = ((T * points[k].cast<double>()).cast<float>() - points[k]).norm();
  std::nth_element(moved.begin(), moved.begin() + moved.size() / 2, moved.end());
  return moved[moved.size() / 2];
}

}  // namespace cmx
