#pragma once
// Rigid motion between corresponding point sets: the closed form of Umeyama (1991), and a seeded
// RANSAC around it (paper §3.5: per-frame motion of the object cluster).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

namespace cmx {

struct RigidRansacOptions {
  int max_iterations = 500;        ///< hypotheses drawn at most
  double inlier_threshold = 0.01;  ///< a correspondence is an inlier when |T src - dst| is below [m]
  double confidence = 0.999;       ///< stop early once a better model is this unlikely (0..1); 1 = never stop early
  int refine_iterations = 3;       ///< refits of the best model on its inliers (0 = none)
  double min_sample_spread = 1e-3; ///< reject minimal samples whose triangle is thinner than this [m]
  unsigned long seed = 1;          ///< random seed of the sampler

  template <class F>
  void ForEachField(F&& f) {
    f("max_iterations", max_iterations, "RANSAC hypotheses drawn at most");
    f("inlier_threshold", inlier_threshold, "inlier distance [m]");
    f("confidence", confidence, "early-stop confidence (0..1], 1 = never stop early");
    f("refine_iterations", refine_iterations, "refits of the best model on its inliers");
    f("min_sample_spread", min_sample_spread, "minimal triangle height of a sample [m]");
    f("seed", seed, "random seed");
  }
  void Check() const;
};

struct RansacRigidResult {
  Eigen::Isometry3d T_dst_src = Eigen::Isometry3d::Identity();  ///< dst ~ T_dst_src * src
  std::vector<int> inliers;  ///< indices into src/dst, ascending
  double inlier_rms = 0;     ///< RMS residual over the inliers [m]
  int iterations = 0;        ///< hypotheses drawn
  bool success = false;      ///< false if fewer than 3 usable correspondences or no valid sample
};

/// Least-squares rotation + translation (no scale) with dst_i ~ T * src_i (Umeyama 1991, via
/// Eigen::umeyama). Needs >= 3 correspondences of equal count; throws std::invalid_argument
/// otherwise. Degenerate (collinear) input gives a rotation that is correct on the line only.
Eigen::Isometry3d EstimateRigidUmeyama(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Vector3f>& dst);
/// Same over a subset of the correspondences (indices into src/dst, >= 3).
Eigen::Isometry3d EstimateRigidUmeyama(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Vector3f>& dst,
                                       const std::vector<int>& subset);

/// The median of |T p - p| over the points (the upper middle for an even count); 0 for none.
float MedianDisplacement(const Eigen::Isometry3d& T, const std::vector<Eigen::Vector3f>& points);

/// RANSAC over minimal samples of 3 correspondences, scored by the MSAC cost (sum of squared
/// residuals truncated at the threshold), the best refined on its inliers. Same input + seed = same result (serial, so
/// callers can parallelize over problems).
RansacRigidResult EstimateRigidRansac(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Vector3f>& dst,
                                      const RigidRansacOptions& options = {});

}  // namespace cmx
