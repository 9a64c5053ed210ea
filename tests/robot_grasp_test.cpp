// Handle detection and the cylinder grasp primitive on synthetic segments.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "eval/articulation_metrics.h"
#include "robot/grasp_primitive.h"
#include "robot_render_scene.h"
#include "robot_test_scenes.h"

namespace cmx {
namespace {

using robot_test::Cylinder;
using robot_test::Segment;

TEST(RobotGrasp, CylinderFitRecoversAxisAndRadiusFromNoisyHalfCylinder) {
  std::mt19937_64 rng(11);
  const Cylinder truth{Eigen::Vector3d(0.1, -0.05, 1.2), Eigen::Vector3d(0.9, 0.3, 0.2).normalized(), 0.015, 0.18};
  Segment s;
  robot_test::SampleCylinder(truth, 0.003, s, 0.0008, rng);
  // 10% clutter around it.
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  const size_t n = s.points.size();
  for (size_t i = 0; i < n / 10; ++i) {
    s.Add(truth.center + Eigen::Vector3d(u(rng), u(rng), u(rng)), Eigen::Vector3d(u(rng), u(rng), u(rng)));
  }
  const CylinderFit fit = FitCylinder(s.points, s.normals, RobotOptions{});
  std::printf("noisy half cylinder: axis %.3f deg, radius %.3f mm, centre %.2f mm\n", AxisAngleErrorDeg(fit.axis, truth.axis),
              1000 * RadiusError(fit.radius, truth.radius), 1000 * HandlePositionError(fit.point, truth.center));
  EXPECT_LT(AxisAngleErrorDeg(fit.axis, truth.axis), 1.0);
  EXPECT_LT(RadiusError(fit.radius, truth.radius), 0.001);
  EXPECT_LT(AxisLineDistance(fit.point, fit.axis, truth.center, truth.axis, truth.center), 0.001);
  EXPECT_LT(HandlePositionError(fit.point, truth.center), 0.005);
  EXPECT_NEAR(fit.length, truth.length, 0.015);
  EXPECT_TRUE(fit.refined);
  EXPECT_GT(fit.inliers.size(), n * 8 / 10);
  EXPECT_LT(fit.rms, 0.002);
}

// The segment kept a 4 cm piece of a 14 cm bar: the fit grows along its axis over the whole
// cloud to the bar's ends, and stops at a gap (a second bar 3 cm beyond the end stays out).
TEST(RobotGrasp, HandleGrowsAlongItsAxisToTheBarEnds) {
  std::mt19937_64 rng(3);
  const Cylinder bar{Eigen::Vector3d(0.05, 0.02, 1.1), Eigen::Vector3d::UnitX(), 0.01, 0.14};
  Segment whole, piece;
  robot_test::SampleCylinder(bar, 0.003, whole, 0.0, rng);
  robot_test::SampleCylinder({bar.center + Eigen::Vector3d(0.04, 0, 0), bar.axis, bar.radius, 0.04}, 0.003, piece, 0.0, rng);
  robot_test::SampleCylinder({bar.center + Eigen::Vector3d(0.07 + 0.03 + 0.05, 0, 0), bar.axis, bar.radius, 0.1}, 0.003,
                             whole, 0.0, rng);  // beyond a 3 cm gap
  GraspPrimitive g;
  g.cylinder = FitCylinder(piece.points, piece.normals, RobotOptions{});
  ASSERT_NEAR(g.cylinder.length, 0.04, 0.01);
  const int added = ExtendAlongAxis(whole.points, RobotOptions{}, &g);
  std::printf("grown by %d points: length %.1f mm, centre %.1f mm off\n", added, 1000 * g.cylinder.length,
              1000 * HandlePositionError(g.cylinder.point, bar.center));
  EXPECT_NEAR(g.cylinder.length, bar.length, 0.008);
  EXPECT_LT(HandlePositionError(g.cylinder.point, bar.center), 0.005);
  EXPECT_LT((g.T_cam_grasp.translation() - g.cylinder.point).norm(), 1e-12);
}

TEST(RobotGrasp, CylinderFitIsReproducibleForASeed) {
  std::mt19937_64 rng(5);
  Segment s;
  robot_test::SampleCylinder({Eigen::Vector3d(0, 0, 1), Eigen::Vector3d::UnitY(), 0.01, 0.15}, 0.003, s, 0.001, rng);
  RobotOptions o;
  o.cylinder_iterations = 50;
  const CylinderFit a = FitCylinder(s.points, s.normals, o), b = FitCylinder(s.points, s.normals, o);
  EXPECT_EQ(a.point, b.point);
  EXPECT_EQ(a.axis, b.axis);
  EXPECT_EQ(a.radius, b.radius);
  EXPECT_EQ(a.inliers, b.inliers);
}

TEST(RobotGrasp, CylinderFitRejectsTooFewPoints) {
  Segment s;
  std::mt19937_64 rng(1);
  robot_test::SampleCylinder({Eigen::Vector3d(0, 0, 1), Eigen::Vector3d::UnitY(), 0.01, 0.01}, 0.01, s, 0.0, rng);
  ASSERT_LT(s.points.size(), 15u);
  EXPECT_THROW(FitCylinder(s.points, s.normals, RobotOptions{}), std::runtime_error);
}

void ExpectDoorHandle(const robot_test::Door& d, const GraspPrimitive& g, double tol_pos, double tol_radius) {
  std::printf("door handle: position %.2f mm, radius %.2f mm, axis %.2f deg, length %.1f mm (true %.1f)\n",
              1000 * HandlePositionError(g.cylinder.point, d.handle.center),
              1000 * RadiusError(g.cylinder.radius, d.handle.radius), AxisAngleErrorDeg(g.cylinder.axis, d.handle.axis),
              1000 * g.cylinder.length, 1000 * d.handle.length);
  EXPECT_EQ(g.rule, "plane_outliers");
  EXPECT_GT(g.plane_inlier_fraction, 0.8);
  EXPECT_LT(AxisAngleErrorDeg(g.plane.head<3>(), d.T_cam_door.linear().col(2)), 1.0);
  EXPECT_GT(g.plane.head<3>().dot(d.T_cam_door.linear().col(2)), 0.9) << "plane normal faces the camera";
  EXPECT_LT(AxisAngleErrorDeg(g.cylinder.axis, d.handle.axis), 2.0);
  EXPECT_LT(HandlePositionError(g.cylinder.point, d.handle.center), tol_pos);
  EXPECT_LT(RadiusError(g.cylinder.radius, d.handle.radius), tol_radius);
  EXPECT_NEAR(g.cylinder.length, d.handle.length, 0.03);
  // Grasp frame: right-handed, x = handle axis, z = approach into the door.
  const Eigen::Matrix3d R = g.T_cam_grasp.linear();
  EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-9);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-9);
  EXPECT_LT((R.col(0) - g.cylinder.axis).norm(), 1e-9);
  EXPECT_LT(R.col(2).dot(d.T_cam_door.linear().col(2)), -0.99);
  EXPECT_EQ((g.T_cam_grasp.translation() - g.cylinder.point).norm(), 0.0);
}

TEST(RobotGrasp, DoorHandleFromPlaneOutliersNoiseFree) {
  const robot_test::Door d = robot_test::MakeDoor(0.0);
  const GraspPrimitive g = DetectHandle(d.segment.points, d.segment.normals, d.contact, RobotOptions{});
  ExpectDoorHandle(d, g, 0.003, 0.001);
  // The handle points are the bar and its posts, nothing of the panel.
  EXPECT_GT(g.handle_candidates, 100);
  EXPECT_LT(g.handle_candidates, static_cast<int>(d.segment.points.size()) / 10);
}

TEST(RobotGrasp, DoorHandleWithSensorNoise) {
  const robot_test::Door d = robot_test::MakeDoor(0.0015);
  const GraspPrimitive g = DetectHandle(d.segment.points, d.segment.normals, d.contact, RobotOptions{});
  ExpectDoorHandle(d, g, 0.01, 0.003);
}

TEST(RobotGrasp, TheClusterAtTheContactWinsOverALargerOne) {
  robot_test::Door d = robot_test::MakeDoor(0.0);
  // A larger bar elsewhere on the door (a second handle, a towel rail): not the one grasped.
  std::mt19937_64 rng(9);
  const robot_test::Cylinder rail{d.T_cam_door * Eigen::Vector3d(0.3, 0.3, 0.05), d.T_cam_door.linear().col(0), 0.015, 0.4};
  robot_test::SampleCylinder(rail, 0.004, d.segment, 0.0, rng);
  const GraspPrimitive g = DetectHandle(d.segment.points, d.segment.normals, d.contact, RobotOptions{});
  EXPECT_LT(HandlePositionError(g.cylinder.point, d.handle.center), 0.003);
  EXPECT_LT(RadiusError(g.cylinder.radius, d.handle.radius), 0.001);
  // Grasping the rail instead finds the rail.
  const Eigen::Vector3d at_rail = rail.center + rail.radius * d.T_cam_door.linear().col(2);
  const GraspPrimitive r = DetectHandle(d.segment.points, d.segment.normals, at_rail, RobotOptions{});
  EXPECT_LT(HandlePositionError(r.cylinder.point, rail.center), 0.005);
  EXPECT_LT(RadiusError(r.cylinder.radius, rail.radius), 0.001);
}

TEST(RobotGrasp, FlatSegmentHasNoHandle) {
  const robot_test::Door d = robot_test::MakeDoor(0.001, /*with_handle=*/false);
  try {
    DetectHandle(d.segment.points, d.segment.normals, d.contact, RobotOptions{});
    FAIL() << "a flat panel must not produce a handle";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no handle"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("plane rule"), std::string::npos) << e.what();
  }
}

TEST(RobotGrasp, OffPlaneClusterFarFromContactIsNotTheHandle) {
  const robot_test::Door d = robot_test::MakeDoor(0.0);
  const Eigen::Vector3d far_contact = d.T_cam_door * Eigen::Vector3d(0.1, 0.2, 0.0);  // 70 cm from the handle
  try {
    DetectHandle(d.segment.points, d.segment.normals, far_contact, RobotOptions{});
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("robot.contact_radius"), std::string::npos) << e.what();
  }
}

TEST(RobotGrasp, PitcherHandleNearContact) {
  const robot_test::Pitcher p = robot_test::MakePitcher(0.0005);
  const GraspPrimitive g = DetectHandle(p.segment.points, p.segment.normals, p.contact, RobotOptions{});
  EXPECT_EQ(g.rule, "near_contact");
  std::printf("pitcher handle: axis %.2f deg, radius %.2f mm, line %.2f mm\n", AxisAngleErrorDeg(g.cylinder.axis, p.handle.axis),
              1000 * RadiusError(g.cylinder.radius, p.handle.radius),
              1000 * AxisLineDistance(g.cylinder.point, g.cylinder.axis, p.handle.center, p.handle.axis, p.contact));
  EXPECT_LT(g.plane_inlier_fraction, 0.5);
  EXPECT_LT(AxisAngleErrorDeg(g.cylinder.axis, p.handle.axis), 3.0);
  EXPECT_LT(RadiusError(g.cylinder.radius, p.handle.radius), 0.002);
  EXPECT_LT(AxisLineDistance(g.cylinder.point, g.cylinder.axis, p.handle.center, p.handle.axis, p.contact), 0.003);
}

TEST(RobotGrasp, ForcedPlaneRuleOnPitcherDoesNotMakeUpAHandle) {
  // The pitcher body's points off its best plane are not a handle near the contact, or if the
  // cluster happens to be, it must still be a cylinder of handle size: either a clear error or
  // the real handle.
  const robot_test::Pitcher p = robot_test::MakePitcher(0.0005);
  RobotOptions o;
  o.handle_rule = "plane";
  try {
    const GraspPrimitive g = DetectHandle(p.segment.points, p.segment.normals, p.contact, o);
    EXPECT_LT(RadiusError(g.cylinder.radius, p.handle.radius), 0.003);
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("plane rule"), std::string::npos) << e.what();
  }
}

void ExpectRenderedHandle(const robot_test::RenderedDoor& d, double tol_pos, double tol_radius, double tol_axis_deg) {
  const GraspPrimitive g = DetectHandle(d.points, d.normals, d.contact, RobotOptions{});
  std::printf("rendered door (%zu points, %d handle candidates): position %.2f mm, radius %.2f mm, axis %.2f deg, length %.1f mm\n",
              d.points.size(), g.handle_candidates, 1000 * HandlePositionError(g.cylinder.point, d.handle_center),
              1000 * RadiusError(g.cylinder.radius, d.handle_radius), AxisAngleErrorDeg(g.cylinder.axis, d.handle_axis),
              1000 * g.cylinder.length);
  EXPECT_EQ(g.rule, "plane_outliers");
  EXPECT_LT(AxisAngleErrorDeg(g.plane.head<3>(), d.door_normal), 1.0);
  EXPECT_LT(HandlePositionError(g.cylinder.point, d.handle_center), tol_pos);
  EXPECT_LT(RadiusError(g.cylinder.radius, d.handle_radius), tol_radius);
  EXPECT_LT(AxisAngleErrorDeg(g.cylinder.axis, d.handle_axis), tol_axis_deg);
}

TEST(RobotGrasp, RenderedDoorHandleNoiseFree) {
  // Depth-image sampling and image normals, as the pipeline's model has them.
  ExpectRenderedHandle(robot_test::RenderDoor(false), 0.01, 0.002, 2.0);
}

TEST(RobotGrasp, RenderedDoorHandleKinectNoise) {
  ExpectRenderedHandle(robot_test::RenderDoor(true), 0.02, 0.005, 5.0);
}

BackProjectOptions ModelSampling() {
  BackProjectOptions o;  // as the pipeline's frame-0 model
  o.pixel_stride = 2;
  o.voxel_size = 0.01;
  return o;
}

TEST(RobotGrasp, RenderedDoorHandleModelSamplingNoiseFree) {
  ExpectRenderedHandle(robot_test::RenderDoor(false, ModelSampling()), 0.01, 0.003, 3.0);
}

TEST(RobotGrasp, RenderedDoorHandleModelSamplingKinectNoise) {
  ExpectRenderedHandle(robot_test::RenderDoor(true, ModelSampling()), 0.02, 0.006, 6.0);
}

TEST(RobotGrasp, MismatchedNormalsAreAnError) {
  robot_test::Door d = robot_test::MakeDoor(0.0);
  d.segment.normals.pop_back();
  EXPECT_THROW(DetectHandle(d.segment.points, d.segment.normals, d.contact, RobotOptions{}), std::invalid_argument);
}

TEST(RobotGrasp, OptionsCheckNamesTheKey) {
  RobotOptions o;
  o.handle_rule = "guess";
  try {
    o.Check();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("robot.handle_rule"), std::string::npos);
  }
  o = RobotOptions{};
  o.cylinder_max_radius = o.cylinder_min_radius / 2;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
