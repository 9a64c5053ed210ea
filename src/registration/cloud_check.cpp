#include "registration/cloud_check.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

namespace cmx {

void CheckRegistrationCloud(const PointCloud& cloud, const char* what) {
  const size_t n = cloud.points.size();
  if (n == 0) throw std::invalid_argument(std::string(what) + " is empty (no valid depth?)");
  if (n < 3) {
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(n) +
                                " point(s); registration needs at least 3 non-collinear points");
  }
  if (cloud.normals.size() != n) {
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(cloud.normals.size()) +
                                " normals for " + std::to_string(n) + " points");
  }
  if (!cloud.colors.empty() && cloud.colors.size() != n) {
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(cloud.colors.size()) +
                                " colors for " + std::to_string(n) + " points");
  }
  // In one parallel pass over fixed chunks (a frame has up to 307k points, checked every frame):
  // the first bad point of each chunk and its sums of d and d d^T, d = p - p_0 (about a point
  // of the cloud, so that the covariance S/n - m m^T loses nothing to cancellation in double),
  // then the chunks' results in chunk order.
  constexpr int kCheckChunk = 4096;
  const int chunks = static_cast<int>((n + kCheckChunk - 1) / kCheckChunk);
  std::vector<long long> bad(chunks, -1);
  std::vector<char> bad_normal(chunks, 0);
  std::vector<Eigen::Vector3d> sums(chunks, Eigen::Vector3d::Zero());
  std::vector<Eigen::Matrix3d> outer(chunks, Eigen::Matrix3d::Zero());
  const Eigen::Vector3d p0 = cloud.points[0].cast<double>();
#pragma omp parallel for schedule(static)
  for (int ch = 0; ch < chunks; ++ch) {
    const size_t end = std::min(n, static_cast<size_t>(ch + 1) * kCheckChunk);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    Eigen::Matrix3d out = Eigen::Matrix3d::Zero();
    for (size_t i = static_cast<size_t>(ch) * kCheckChunk; i < end; ++i) {
      const bool finite = cloud.points[i].allFinite() && cloud.normals[i].allFinite();
      if (!finite || !(cloud.normals[i].squaredNorm() > 0.25f)) {
        bad[ch] = static_cast<long long>(i);
        bad_normal[ch] = finite;
        break;
      }
      const Eigen::Vector3d d = cloud.points[i].cast<double>() - p0;
      sum += d;
      out.noalias() += d * d.transpose();
    }
    sums[ch] = sum;
    outer[ch] = out;
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int ch = 0; ch < chunks; ++ch) {
    if (bad[ch] >= 0) {
      throw std::invalid_argument(std::string(what) + (bad_normal[ch] ? ": normal " : ": point ") +
                                  std::to_string(bad[ch]) + (bad_normal[ch] ? " is not a unit vector" : " is not finite"));
    }
    mean += sums[ch];
    cov += outer[ch];
  }
  mean /= static_cast<double>(n);
  cov = cov / static_cast<double>(n) - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d ev = es.eigenvalues();  // ascending
  // Spread across the line below ~1 um (or 1e-6 of the extent): the points are collinear and
  // a warp field (or even a rigid pose) is not determined.
  if (!(ev[1] > 1e-12 && ev[1] > 1e-12 * ev[2])) {
    throw std::invalid_argument(std::string(what) + ": all points are collinear (or coincide); cannot register");
  }
}

void CheckNonRigidInput(const PointCloud& state, int points, const PointCloud& frame) {
  if (static_cast<int>(state.size()) != points) {
    throw std::invalid_argument("non-rigid ICP: model state has " + std::to_string(state.size()) +
                                " points, the model has " + std::to_string(points));
  }
  CheckRegistrationCloud(state, "non-rigid ICP model state");
  CheckRegistrationCloud(frame, "non-rigid ICP frame");
}

void CheckNonRigidPairs(const std::vector<int>& pairs, int points, const PointCloud& frame) {
  if (static_cast<int>(pairs.size()) != points) {
    throw std::invalid_argument("non-rigid ICP: " + std::to_string(pairs.size()) + " correspondences for " +
                                std::to_string(points) + " points");
  }
  for (int j : pairs)
    if (j < -1 || j >= static_cast<int>(frame.size()))
      throw std::invalid_argument("non-rigid ICP: correspondence index " + std::to_string(j) + " out of range");
}

}  // namespace cmx
