// Metrics on hand-made cases with known answers (issue 6).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "eval/metrics.h"

namespace cmx {
namespace {

Eigen::Isometry3d Pose(double angle_deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(angle_deg * M_PI / 180.0, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}
Eigen::Isometry3d Rot(double angle_deg, const Eigen::Vector3d& axis) { return Pose(angle_deg, axis, Eigen::Vector3d::Zero()); }

TEST(EvalMetrics, PoseOffByTwoDegreesAndFiveMm) {
  // A truth pose somewhere in space and an estimate off by 2 deg about an oblique axis and by
  // 5 mm along another direction: the errors must be exactly 2 deg and 5 mm.
  const Eigen::Isometry3d T_true = Pose(37.0, {0.2, -1.0, 0.4}, {0.3, -0.1, 1.2});
  const Eigen::Isometry3d D = Pose(2.0, {1.0, 1.0, -0.5}, Eigen::Vector3d::Zero());
  Eigen::Isometry3d T_est = T_true * D;
  T_est.translation() = T_true.translation() + 0.005 * Eigen::Vector3d(3, 4, 0).normalized();
  EXPECT_NEAR(RotationErrorDeg(T_est.linear(), T_true.linear()), 2.0, 1e-9);
  EXPECT_NEAR(RotationErrorDeg(T_true.linear(), T_est.linear()), 2.0, 1e-9);
  EXPECT_NEAR(TranslationErrorMm(T_est, T_true), 5.0, 1e-9);
  // Identical poses: zero; opposite rotations: 180.
  EXPECT_NEAR(RotationErrorDeg(T_true.linear(), T_true.linear()), 0.0, 1e-6);
  EXPECT_NEAR(RotationErrorDeg(Rot(180, {0, 0, 1}).linear(), Eigen::Matrix3d::Identity()), 180.0, 1e-9);
  // Tiny angles stay accurate (acos would lose them).
  EXPECT_NEAR(RotationErrorDeg(Rot(1e-6, {0, 1, 0}).linear(), Eigen::Matrix3d::Identity()), 1e-6, 1e-12);
}

TEST(EvalMetrics, AddOfKnownDisplacement) {
  std::vector<Eigen::Vector3d> pts = {{0, 0, 1}, {0.1, 0, 1}, {0, 0.2, 1.1}, {-0.05, 0.03, 0.9}};
  const Eigen::Isometry3d T_true = Pose(10, {0, 0, 1}, {0.01, 0, 0});
  Eigen::Isometry3d T_est = T_true;
  T_est.translation() += Eigen::Vector3d(0, 0.003, 0.004);  // every point off by 5 mm
  EXPECT_NEAR(AddMm(T_est, T_true, pts), 5.0, 1e-9);
  // A rotation error about the z axis through the origin: point i is off by 2 r_i sin(a / 2).
  const double a = 4.0 * M_PI / 180.0;
  const Eigen::Isometry3d T_rot = T_true * Rot(4.0, {0, 0, 1});
  double expect = 0;
  for (const auto& p : pts) expect += 2.0 * p.head<2>().norm() * std::sin(a / 2);
  EXPECT_NEAR(AddMm(T_rot, T_true, pts), 1000.0 * expect / pts.size(), 1e-9);
  EXPECT_EQ(AddMm(T_est, T_true, {}), 0.0);
}

// A cylinder's points (a pitcher's body): a turn about its own axis moves every point (ADD) but
// maps the surface onto itself (ADD-S ~ 0); a shift along the axis is the same for both.
TEST(EvalMetrics, AddSIgnoresATurnAboutASymmetryAxis) {
  std::vector<Eigen::Vector3d> pts;
  const Eigen::Vector3d centre(0.2, -0.1, 1.3);
  for (int k = 0; k < 360; ++k)
    for (int h = 0; h < 10; ++h) {
      const double a = k * M_PI / 180.0;
      pts.push_back(centre + Eigen::Vector3d(0.05 * std::cos(a), 0.01 * h, 0.05 * std::sin(a)));
    }
  // About the cylinder's own (y) axis through its centre, by 30 deg.
  Eigen::Isometry3d spin = Eigen::Isometry3d::Identity();
  spin.linear() = Rot(30, {0, 1, 0}).linear();
  spin.translation() = centre - spin.linear() * centre;
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  EXPECT_GT(AddMm(spin, I, pts), 20.0);
  EXPECT_LT(AddSMm(spin, I, pts), 0.01);
  Eigen::Isometry3d up = I;
  up.translation() = Eigen::Vector3d(0, 0.004, 0);  // 4 mm along the axis
  EXPECT_NEAR(AddMm(up, I, pts), 4.0, 1e-9);
  EXPECT_LT(AddSMm(up, I, pts), 4.0 + 1e-9);  // the nearest may be a neighbour ring, never farther
  EXPECT_EQ(AddSMm(up, I, {}), 0.0);
  // The object's own frame: that spin moves its centre by nothing, although its translation
  // about the camera origin is 1.4 m x the angle.
  EXPECT_NEAR(PointTranslationErrorMm(spin, I, centre), 0.0, 1e-9);
  EXPECT_GT(TranslationErrorMm(spin, I), 500.0);
}

TEST(EvalMetrics, AccuracyAucAveragesTheAccuracyCurve) {
  // Errors 0, 50, 100 and 200 mm against a 100 mm curve: (1 + 0.5 + 0 + 0) / 4.
  EXPECT_NEAR(AccuracyAuc({0, 50, 100, 200}), 0.375, 1e-12);
  EXPECT_NEAR(AccuracyAuc({25}, 50.0), 0.5, 1e-12);
  EXPECT_NEAR(AccuracyAuc({10, NAN}), 0.45, 1e-12);  // a frame without an error counts 0
  EXPECT_EQ(AccuracyAuc({}), 0.0);
}

TEST(EvalMetrics, DiameterAndRecall) {
  std::vector<Eigen::Vector3d> pts = {{0, 0, 0}, {0.3, 0, 0}, {0, 0.4, 0}, {0.1, 0.1, 0}};
  EXPECT_NEAR(DiameterMm(pts), 500.0, 1e-9);
  // Diameter 500 mm: the limit is 50 mm; 2 of 4 frames are under it (50 itself is not).
  EXPECT_NEAR(AddRecall({10, 49.9, 50, 80}, 500.0), 0.5, 1e-12);
  EXPECT_NEAR(AddRecall({10, 49.9, 50, 80}, 500.0, 0.2), 1.0, 1e-12);
  EXPECT_EQ(AddRecall({}, 500.0), 0.0);
}

TEST(EvalMetrics, SegmentWithKnownIoU) {
  // {0..9} vs {5..14}: intersection 5, union 15.
  std::vector<int> a, b;
  for (int i = 0; i < 10; ++i) a.push_back(i);
  for (int i = 5; i < 15; ++i) b.push_back(i);
  EXPECT_NEAR(IndexSetIoU(a, b), 1.0 / 3.0, 1e-12);
  b.push_back(7);  // duplicates do not count twice
  EXPECT_NEAR(IndexSetIoU(b, a), 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(IndexSetIoU(a, a), 1.0, 1e-12);
  EXPECT_NEAR(IndexSetIoU(a, {}), 0.0, 1e-12);
  EXPECT_NEAR(IndexSetIoU({}, {}), 1.0, 1e-12);
  std::vector<uint8_t> m1 = {1, 1, 1, 0, 0}, m2 = {0, 1, 1, 1, 0};
  EXPECT_NEAR(MaskIoU(m1, m2), 0.5, 1e-12);
  EXPECT_THROW(MaskIoU(m1, {1, 0}), std::invalid_argument);
}

TEST(EvalMetrics, OnsetOneFrameLate) {
  const FrameInterval truth{20, 60};
  const FrameInterval detected{21, 60};
  const OnsetOffsetError e = IntervalError(truth, detected);
  EXPECT_EQ(e.onset_frames, 1);
  EXPECT_EQ(e.offset_frames, 0);
  const OnsetOffsetError early = IntervalError(truth, {18, 63});
  EXPECT_EQ(early.onset_frames, -2);
  EXPECT_EQ(early.offset_frames, 3);
}

TEST(EvalMetrics, IntervalMatchingCountsMissesAndFalseDetections) {
  const std::vector<FrameInterval> truth = {{10, 30}, {50, 70}, {90, 100}};
  // d0 overlaps truth 0 a little, d1 overlaps truth 0 a lot, d2 overlaps truth 1, d3 nothing.
  const std::vector<FrameInterval> det = {{28, 40}, {12, 29}, {65, 80}, {200, 210}};
  const IntervalMatching m = MatchIntervals(truth, det);
  ASSERT_EQ(m.detected_of_true.size(), 3u);
  EXPECT_EQ(m.detected_of_true[0], 1);
  EXPECT_EQ(m.detected_of_true[1], 2);
  EXPECT_EQ(m.detected_of_true[2], -1);
  EXPECT_EQ(m.true_of_detected[0], -1);
  EXPECT_EQ(m.true_of_detected[3], -1);
  EXPECT_EQ(m.false_interactions, 2);
  // Touching intervals overlap by one frame (both ends inclusive).
  EXPECT_EQ(OverlapFrames({0, 5}, {5, 9}), 1);
  EXPECT_EQ(OverlapFrames({0, 5}, {6, 9}), 0);
  const IntervalMatching none = MatchIntervals(truth, {});
  EXPECT_EQ(none.false_interactions, 0);
  EXPECT_EQ(none.detected_of_true[0], -1);
}

TEST(EvalMetrics, SummaryStatistics) {
  const SummaryStats s = Summarize({4, 1, 3, 2, 10, NAN});
  EXPECT_EQ(s.count, 5);
  EXPECT_NEAR(s.mean, 4.0, 1e-12);
  EXPECT_NEAR(s.median, 3.0, 1e-12);
  EXPECT_NEAR(s.max, 10.0, 1e-12);
  EXPECT_NEAR(s.p90, 4 + 0.6 * 6, 1e-12);  // rank 0.9 * 4 = 3.6 between 4 and 10
  EXPECT_NEAR(Quantile({1, 2, 3, 4}, 0.5), 2.5, 1e-12);
  EXPECT_EQ(Summarize({}).count, 0);
}

TEST(EvalMetrics, StreamingStatsWithinOneBinOfExact) {
  std::mt19937 rng(7);
  std::gamma_distribution<double> dist(2.0, 3.0);
  std::vector<double> v;
  StreamingStats a(0.01, 20.0), b(0.01, 20.0);  // small range: some values overflow
  for (int i = 0; i < 20001; ++i) {
    const double x = dist(rng);
    v.push_back(x);
    (i % 2 ? a : b).Add(x);
  }
  a.Merge(b);
  const SummaryStats exact = Summarize(v), approx = a.Summary();
  EXPECT_EQ(approx.count, exact.count);
  EXPECT_NEAR(approx.mean, exact.mean, 1e-9);
  EXPECT_NEAR(approx.max, exact.max, 1e-12);
  EXPECT_NEAR(approx.median, exact.median, 0.01);
  EXPECT_NEAR(approx.p90, exact.p90, 0.01);
  StreamingStats one;
  one.Add(3.2);
  EXPECT_NEAR(one.Summary().median, 3.2, 0.01);
  EXPECT_EQ(StreamingStats().Summary().count, 0);
}

TEST(EvalMetrics, RebaseMotionToALaterFirstFrame) {
  // Motions relative to frame r; re-based to frame f they must map p_f to p_t.
  const Eigen::Isometry3d T_r_f = Pose(15, {0, 1, 0}, {0.02, 0, 0});
  const Eigen::Isometry3d T_r_t = Pose(40, {0, 1, 0}, {0.05, 0.01, 0});
  const Eigen::Vector3d p_r(0.1, 0.2, 1.0);
  const Eigen::Vector3d p_f = T_r_f * p_r, p_t = T_r_t * p_r;
  EXPECT_LT((RebaseMotion(T_r_t, T_r_f) * p_f - p_t).norm(), 1e-12);
  EXPECT_NEAR(RotationErrorDeg(RebaseMotion(T_r_t, T_r_f).linear(), Rot(25, {0, 1, 0}).linear()), 0.0, 1e-6);
}

}  // namespace
}  // namespace cmx
