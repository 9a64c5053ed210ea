// Articulation model: constructed pose series with known joints.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "eval/articulation_metrics.h"
#include "robot/articulation.h"

namespace cmx {
namespace {

constexpr double kDeg = M_PI / 180.0;

double Smooth(double s) { return s * s * (3 - 2 * s); }  // bell-shaped speed, like the actor

Eigen::Isometry3d AboutLine(const Eigen::Vector3d& w, const Eigen::Vector3d& c, double angle) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(angle, w).toRotationMatrix();
  T.translation() = c - T.linear() * c;
  return T;
}

// Rotation noise (random axis, gaussian angle) and translation noise.
Eigen::Isometry3d Perturb(const Eigen::Isometry3d& T, double rot_sigma, double trans_sigma, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
  Eigen::Isometry3d N = Eigen::Isometry3d::Identity();
  N.linear() = Eigen::AngleAxisd(rot_sigma * g(rng), axis).toRotationMatrix();
  N.translation() = trans_sigma * Eigen::Vector3d(g(rng), g(rng), g(rng));
  return N * T;
}

struct Hinge {
  Eigen::Vector3d axis = Eigen::Vector3d(0.08, -0.99, 0.05).normalized();  // roughly vertical (camera y down)
  Eigen::Vector3d pivot = Eigen::Vector3d(0.4, 0.1, 1.6);
  Eigen::Vector3d handle;  // 0.7 m from the axis
  double opening = 50 * kDeg;
  int frames = 40;
  Hinge() { handle = pivot + 0.7 * axis.unitOrthogonal() + 0.2 * axis; }
  double Angle(int t) const { return opening * Smooth(static_cast<double>(t) / (frames - 1)); }
  std::vector<Eigen::Isometry3d> Motions() const {
    std::vector<Eigen::Isometry3d> m;
    for (int t = 0; t < frames; ++t) m.push_back(AboutLine(axis, pivot, Angle(t)));
    return m;
  }
};

TEST(RobotArticulation, ExactHingeRecoversAxisPointAndAngles) {
  const Hinge h;
  const ArticulationModel m = FitArticulation(h.Motions(), h.handle, RobotOptions{});
  ASSERT_EQ(m.type, "revolute") << m.reason;
  EXPECT_LT(AxisAngleErrorDeg(m.axis, h.axis), 1e-6);
  EXPECT_LT(AxisLineDistance(m.point, m.axis, h.pivot, h.axis, h.handle), 1e-8);
  // The axis point is the foot of the reference point.
  EXPECT_NEAR(m.axis.dot(h.handle - m.point), 0.0, 1e-9);
  ASSERT_EQ(m.values.size(), static_cast<size_t>(h.frames));
  // The sign is chosen so that the opening is positive.
  for (int t = 0; t < h.frames; ++t) EXPECT_NEAR(m.values[t], h.Angle(t), 1e-9) << "frame " << t;
  EXPECT_NEAR(m.range_lo, 0.0, 1e-9);
  EXPECT_NEAR(m.range_hi, h.opening, 1e-9);
  EXPECT_LT(m.rms_position, 1e-9);
  EXPECT_GT(m.confidence, 0.95);
  for (int v : m.inlier) EXPECT_EQ(v, 1);
  // The model reproduces the motion.
  const Eigen::Isometry3d P = JointMotion(m, m.values.back());
  EXPECT_LT((P * h.handle - h.Motions().back() * h.handle).norm(), 1e-9);
}

TEST(RobotArticulation, NoisyHingeWithBadEndFramesStaysWithinTargets) {
  const Hinge h;
  std::vector<Eigen::Isometry3d> motions = h.Motions();
  std::mt19937_64 rng(7);
  for (int t = 1; t < h.frames; ++t) motions[t] = Perturb(motions[t], 0.3 * kDeg, 0.002, rng);
  // The noisy contact start and end: grossly wrong first and last frames.
  motions.front() = Perturb(motions.front(), 6 * kDeg, 0.04, rng);
  motions.back() = Perturb(motions.back(), 6 * kDeg, 0.04, rng);
  const ArticulationModel m = FitArticulation(motions, h.handle, RobotOptions{});
  ASSERT_EQ(m.type, "revolute") << m.reason;
  std::printf("noisy hinge: axis %.3f deg, line %.2f mm, range error %.3f deg, confidence %.2f\n",
              AxisAngleErrorDeg(m.axis, h.axis), 1000 * AxisLineDistance(m.point, m.axis, h.pivot, h.axis, h.handle),
              RangeError(m.range_lo, m.range_hi, 0.0, h.opening) / kDeg, m.confidence);
  EXPECT_LT(AxisAngleErrorDeg(m.axis, h.axis), 1.0);
  EXPECT_LT(AxisLineDistance(m.point, m.axis, h.pivot, h.axis, h.handle), 0.01);
  EXPECT_LT(RangeError(m.range_lo, m.range_hi, 0.0, h.opening), 2 * kDeg);
  EXPECT_EQ(m.inlier.back(), 0) << "the corrupted last frame must be flagged";
  for (int t = 1; t + 1 < h.frames; ++t) EXPECT_NEAR(m.values[t], h.Angle(t), 1.0 * kDeg) << "frame " << t;
}

TEST(RobotArticulation, RobustnessMatters) {
  // Same corrupted series without trimming or outlier rejection is clearly worse: the test
  // above measures the robust machinery, not an easy input.
  const Hinge h;
  std::vector<Eigen::Isometry3d> motions = h.Motions();
  std::mt19937_64 rng(7);
  for (int t = 1; t < h.frames; ++t) motions[t] = Perturb(motions[t], 0.3 * kDeg, 0.002, rng);
  motions.front() = Perturb(motions.front(), 6 * kDeg, 0.04, rng);
  motions.back() = Perturb(motions.back(), 6 * kDeg, 0.04, rng);
  RobotOptions robust, naive;
  naive.trim_frames = 0;
  naive.outlier_sigma = 100;
  naive.position_tolerance = 1.0;  // the rejection floor (tolerance / 4) must not reject either
  naive.rotation_tolerance_deg = 100;
  const ArticulationModel a = FitArticulation(motions, h.handle, robust);
  const ArticulationModel b = FitArticulation(motions, h.handle, naive);
  std::printf("noisy hinge, robust vs naive: line %.2f vs %.2f mm, axis %.3f vs %.3f deg\n",
              1000 * AxisLineDistance(a.point, a.axis, h.pivot, h.axis, h.handle),
              1000 * AxisLineDistance(b.point, b.axis, h.pivot, h.axis, h.handle), AxisAngleErrorDeg(a.axis, h.axis),
              AxisAngleErrorDeg(b.axis, h.axis));
  EXPECT_LT(AxisLineDistance(a.point, a.axis, h.pivot, h.axis, h.handle),
            AxisLineDistance(b.point, b.axis, h.pivot, h.axis, h.handle));
}

// The door of the standard scene rests while the hand grasps and then swings: the resting frames
// alone fit a straight line with little rotation, which must not make the joint prismatic.
TEST(RobotArticulation, HingeThatRestsFirstIsRevolute) {
  Hinge h;
  h.opening = 30 * kDeg;
  std::vector<Eigen::Isometry3d> motions;
  std::mt19937_64 rng(7);
  const int rest = 18;
  for (int t = 0; t < h.frames; ++t) {
    const double s = t < rest ? 0.0 : Smooth(static_cast<double>(t - rest) / (h.frames - 1 - rest));
    motions.push_back(Perturb(AboutLine(h.axis, h.pivot, h.opening * s), 0.2 * kDeg, 0.001, rng));
  }
  const ArticulationModel m = FitArticulation(motions, h.handle, RobotOptions{});
  ASSERT_EQ(m.type, "revolute") << m.reason;
  EXPECT_LT(AxisAngleErrorDeg(m.axis, h.axis), 2.0);
}

TEST(RobotArticulation, StraightSlideIsPrismatic) {
  const Eigen::Vector3d dir = Eigen::Vector3d(0.1, 0.05, -1.0).normalized();  // pulled towards the camera
  const Eigen::Vector3d handle(0.05, 0.2, 1.3);
  const double travel = 0.3;
  const int n = 45;
  std::mt19937_64 rng(3);
  std::vector<Eigen::Isometry3d> motions;
  for (int t = 0; t < n; ++t) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = travel * Smooth(t / (n - 1.0)) * dir;
    motions.push_back(t == 0 ? T : Perturb(T, 0.2 * kDeg, 0.001, rng));
  }
  const ArticulationModel m = FitArticulation(motions, handle, RobotOptions{});
  ASSERT_EQ(m.type, "prismatic") << m.reason;
  std::printf("noisy slide: direction %.3f deg, range error %.2f mm, confidence %.2f\n", AxisAngleErrorDeg(m.axis, dir),
              1000 * RangeError(m.range_lo, m.range_hi, 0.0, travel), m.confidence);
  EXPECT_LT(AxisAngleErrorDeg(m.axis, dir), 1.0);
  EXPECT_GT(m.axis.dot(dir), 0) << "direction points along the pull";
  EXPECT_LT(RangeError(m.range_lo, m.range_hi, 0.0, travel), 0.01);
  EXPECT_NEAR(m.values.back(), travel, 0.01);
  EXPECT_GT(m.confidence, 0.5);
}

TEST(RobotArticulation, TumblingMotionIsFree) {
  // Pitcher-like: lifted, turned over about a changing axis, moved sideways, put down.
  const Eigen::Vector3d handle(0.0, 0.0, 1.2), centre(0.05, 0.02, 1.25);
  const int n = 50;
  std::vector<Eigen::Isometry3d> motions;
  for (int t = 0; t < n; ++t) {
    const double s = t / (n - 1.0);
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(140 * kDeg * Smooth(s), Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(60 * kDeg * std::sin(M_PI * s), Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    const Eigen::Vector3d lift = Eigen::Vector3d(0.25 * s, -0.15 * std::sin(M_PI * s), 0.0);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = R;
    T.translation() = centre + lift - R * centre;
    motions.push_back(T);
  }
  const ArticulationModel m = FitArticulation(motions, handle, RobotOptions{});
  EXPECT_EQ(m.type, "free") << m.reason;
  std::printf("tumble: %s (confidence %.2f)\n", m.reason.c_str(), m.confidence);
  EXPECT_GT(m.revolute.rms_position, RobotOptions{}.position_tolerance);
  EXPECT_GT(m.confidence, 0.5);
}

// Noise about a point of the object (as a pose estimate's error is distributed).
Eigen::Isometry3d PerturbAbout(const Eigen::Isometry3d& T, const Eigen::Vector3d& c, double rot_sigma, double trans_sigma,
                               std::mt19937_64& rng) {
  const Eigen::Vector3d ct = T * c;
  Eigen::Isometry3d N = Perturb(Eigen::Isometry3d::Identity(), rot_sigma, trans_sigma, rng);
  N.translation() += ct - N.linear() * ct;
  return N * T;
}

TEST(RobotArticulation, TolerancesWidenWithPoseNoise) {
  // 1 cm per-axis pose noise at the handle (rms 17 mm, beyond the fixed 15 mm tolerance): the
  // jitter estimate widens the tolerance, the hinge stays a hinge ...
  const Hinge h;
  std::vector<Eigen::Isometry3d> motions = h.Motions();
  std::mt19937_64 rng(21);
  for (int t = 1; t < h.frames; ++t) motions[t] = PerturbAbout(motions[t], h.handle, 0.5 * kDeg, 0.010, rng);
  const ArticulationModel m = FitArticulation(motions, h.handle, RobotOptions{});
  ASSERT_EQ(m.type, "revolute") << m.reason;
  EXPECT_NEAR(m.noise_position, std::sqrt(3.0) * 0.010, 0.006);
  EXPECT_GT(m.position_tolerance, RobotOptions{}.position_tolerance);
  EXPECT_LT(AxisAngleErrorDeg(m.axis, h.axis), 2.0);
  EXPECT_LT(AxisLineDistance(m.point, m.axis, h.pivot, h.axis, h.handle), 0.02);
  // ... and with fixed tolerances it would not be.
  RobotOptions fixed;
  fixed.noise_factor = 0;
  EXPECT_EQ(FitArticulation(motions, h.handle, fixed).type, "free");
}

TEST(RobotArticulation, NoisyTumbleStaysFree) {
  const Eigen::Vector3d handle(0.0, 0.0, 1.2), centre(0.05, 0.02, 1.25);
  const int n = 50;
  std::mt19937_64 rng(4);
  std::vector<Eigen::Isometry3d> motions;
  for (int t = 0; t < n; ++t) {
    const double s = t / (n - 1.0);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(140 * kDeg * Smooth(s), Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(60 * kDeg * std::sin(M_PI * s), Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
    T.translation() = centre + Eigen::Vector3d(0.25 * s, -0.15 * std::sin(M_PI * s), 0.0) - T.linear() * centre;
    motions.push_back(t == 0 ? T : PerturbAbout(T, handle, 0.5 * kDeg, 0.005, rng));
  }
  const ArticulationModel m = FitArticulation(motions, handle, RobotOptions{});
  EXPECT_EQ(m.type, "free") << m.reason;
}

TEST(RobotArticulation, NoMotionIsFreeWithZeroConfidence) {
  const std::vector<Eigen::Isometry3d> motions(10, Eigen::Isometry3d::Identity());
  const ArticulationModel m = FitArticulation(motions, Eigen::Vector3d(0, 0, 1), RobotOptions{});
  EXPECT_EQ(m.type, "free");
  EXPECT_EQ(m.confidence, 0.0);
  EXPECT_NE(m.reason.find("no significant motion"), std::string::npos) << m.reason;
}

TEST(RobotArticulation, TooFewFramesIsAClearError) {
  const Hinge h;
  std::vector<Eigen::Isometry3d> motions = h.Motions();
  motions.resize(3);
  try {
    FitArticulation(motions, h.handle, RobotOptions{});
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("robot.min_frames"), std::string::npos) << e.what();
  }
}

TEST(RobotArticulation, NonFinitePoseIsAnError) {
  const Hinge h;
  std::vector<Eigen::Isometry3d> motions = h.Motions();
  motions[5].translation().x() = std::nan("");
  EXPECT_THROW(FitArticulation(motions, h.handle, RobotOptions{}), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
