// Umeyama and seeded RANSAC recover a known rigid motion, also with gross outliers.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "registration/rigid_estimation.h"

namespace cmx {
namespace {

Eigen::Isometry3d KnownMotion() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -1.0, 0.4).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.12, -0.05, 0.31);
  return T;
}

double RotationErrorDeg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / M_PI;
}

struct Problem {
  std::vector<Eigen::Vector3f> src, dst;
  std::vector<bool> outlier;
};

Problem MakeProblem(int n, double outlier_ratio, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> box(-0.2f, 0.2f);
  std::normal_distribution<float> gauss(0.f, static_cast<float>(noise));
  std::bernoulli_distribution is_out(outlier_ratio);
  const Eigen::Isometry3f T = KnownMotion().cast<float>();
  Problem p;
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3f a(box(rng), box(rng), box(rng) + 1.0f);
    Eigen::Vector3f b = T * a + Eigen::Vector3f(gauss(rng), gauss(rng), gauss(rng));
    const bool out = is_out(rng);
    if (out) b = Eigen::Vector3f(box(rng), box(rng), box(rng) + 1.0f) * 2.0f;  // gross mismatch
    p.src.push_back(a);
    p.dst.push_back(b);
    p.outlier.push_back(out);
  }
  return p;
}

TEST(RigidEstimation, UmeyamaExactOnCleanData) {
  const Problem p = MakeProblem(50, 0.0, 0.0, 1);
  const Eigen::Isometry3d T = EstimateRigidUmeyama(p.src, p.dst);
  EXPECT_LT(RotationErrorDeg(T, KnownMotion()), 1e-3);
  EXPECT_LT((T.translation() - KnownMotion().translation()).norm(), 1e-5);
  EXPECT_NEAR(T.linear().determinant(), 1.0, 1e-9);  // a rotation, never a reflection
}

TEST(RigidEstimation, UmeyamaRejectsBadInput) {
  std::vector<Eigen::Vector3f> a(3, Eigen::Vector3f::Zero()), b(4, Eigen::Vector3f::Zero());
  EXPECT_THROW(EstimateRigidUmeyama(a, b), std::invalid_argument);
  a.resize(2);
  b.resize(2);
  EXPECT_THROW(EstimateRigidUmeyama(a, b), std::invalid_argument);
}

TEST(RigidEstimation, RansacRecoversMotionWithFortyPercentOutliers) {
  const Problem p = MakeProblem(400, 0.4, 0.001, 2);
  RigidRansacOptions o;
  o.inlier_threshold = 0.005;
  o.seed = 7;
  const RansacRigidResult r = EstimateRigidRansac(p.src, p.dst, o);
  ASSERT_TRUE(r.success);
  EXPECT_LT(RotationErrorDeg(r.T_dst_src, KnownMotion()), 0.2);
  EXPECT_LT((r.T_dst_src.translation() - KnownMotion().translation()).norm(), 1e-3);
  // The inliers are the clean correspondences: no outlier kept, (almost) every clean one found.
  int clean = 0, clean_found = 0, outliers_found = 0;
  for (size_t i = 0; i < p.src.size(); ++i) clean += !p.outlier[i];
  for (int i : r.inliers) (p.outlier[i] ? outliers_found : clean_found)++;
  EXPECT_EQ(outliers_found, 0);
  EXPECT_GE(clean_found, static_cast<int>(0.97 * clean));
  // Plain least squares over everything is far off: RANSAC did the work.
  EXPECT_GT(RotationErrorDeg(EstimateRigidUmeyama(p.src, p.dst), KnownMotion()), 2.0);
}

TEST(RigidEstimation, RansacSameSeedSameResult) {
  const Problem p = MakeProblem(300, 0.5, 0.002, 3);
  RigidRansacOptions o;
  o.seed = 42;
  o.refine_iterations = 0;  // compare the raw sampled hypotheses
  const RansacRigidResult a = EstimateRigidRansac(p.src, p.dst, o);
  const RansacRigidResult b = EstimateRigidRansac(p.src, p.dst, o);
  EXPECT_TRUE(a.T_dst_src.matrix() == b.T_dst_src.matrix());
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_EQ(a.iterations, b.iterations);
  o.seed = 43;
  const RansacRigidResult c = EstimateRigidRansac(p.src, p.dst, o);
  EXPECT_FALSE(a.T_dst_src.matrix() == c.T_dst_src.matrix());  // the seed is actually used
  EXPECT_LT(RotationErrorDeg(c.T_dst_src, KnownMotion()), 1.0);
}

TEST(RigidEstimation, RansacFailsCleanlyOnTooFewPoints) {
  std::vector<Eigen::Vector3f> a(2, Eigen::Vector3f::Ones()), b(2, Eigen::Vector3f::Ones());
  const RansacRigidResult r = EstimateRigidRansac(a, b);
  EXPECT_FALSE(r.success);
  EXPECT_TRUE(r.T_dst_src.matrix().isIdentity());
}

TEST(RigidEstimation, MedianDisplacementOfAMotion) {
  // A turn of 90 deg about z moves a point at radius r by r sqrt(2).
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const std::vector<Eigen::Vector3f> points = {{0.1f, 0, 0}, {0.2f, 0, 0}, {0.3f, 0, 0}, {0, 0, 1}};
  EXPECT_NEAR(MedianDisplacement(T, points), 0.2 * std::sqrt(2.0), 1e-6);  // the upper middle of 0, 0.14, 0.28, 0.42
  EXPECT_EQ(MedianDisplacement(Eigen::Isometry3d::Identity(), points), 0.f);
  EXPECT_EQ(MedianDisplacement(T, {}), 0.f);
}

}  // namespace
}  // namespace cmx
