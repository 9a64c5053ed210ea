// Rigid point-to-plane ICP (the baseline).
#include <gtest/gtest.h>

#include <cmath>

#include "registration/kdtree.h"
#include "registration/rigid_icp.h"
#include "tests/registration_test_scene.h"

namespace cmx {
namespace {

TEST(RigidIcp, RecoversARigidMotion) {
  const Camera cam = testscene::SmallCamera();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(2.0 * M_PI / 180.0, Eigen::Vector3d(0.2, 1.0, -0.3).normalized()).toRotationMatrix();
  const Eigen::Vector3d centre(0, 0, 2.0);
  T.translation() = centre - T.linear() * centre + Eigen::Vector3d(-0.01, 0.015, 0.01);
  const auto model = testscene::RenderBumps(cam, 3, 24);
  const auto frame = testscene::RenderBumps(Camera{}, 1, 0, T);  // 640x480
  RigidIcpOptions o;
  o.max_distance = 0.08;
  const RigidIcpResult r = RegisterRigidIcp(model.cloud, frame.cloud, o);
  const double rot_err = Eigen::AngleAxisd(r.T_target_source.linear().transpose() * T.linear()).angle() * 180 / M_PI;
  double worst = 0;
  for (const auto& p : model.cloud.points)
    worst = std::max(worst, (r.T_target_source * p.cast<double>() - T * p.cast<double>()).norm());
  std::printf("rigid ICP: %d iterations, rotation error %.4f deg, worst point %.4f mm, rmse %.3f mm\n", r.iterations,
              rot_err, 1e3 * worst, 1e3 * r.rmse);
  EXPECT_TRUE(r.converged);
  EXPECT_LT(rot_err, 0.05);
  EXPECT_LT(worst, 0.5e-3);
  // A shared kd-tree over the target gives the same answer; one over another cloud is an error.
  const PointKdTree tree(frame.cloud.points);
  const RigidIcpResult shared = RegisterRigidIcp(model.cloud, frame.cloud, o, Eigen::Isometry3d::Identity(), &tree);
  EXPECT_TRUE(shared.T_target_source.isApprox(r.T_target_source, 1e-12));
  const PointKdTree other(model.cloud.points);
  EXPECT_THROW(RegisterRigidIcp(model.cloud, frame.cloud, o, Eigen::Isometry3d::Identity(), &other), std::invalid_argument);
}

TEST(RigidIcp, IdentityStaysOnAConvergedInput) {
  const Camera cam = testscene::SmallCamera();
  const auto model = testscene::Render(testscene::DoorScene(0.0), cam, 4);
  const auto frame = testscene::Render(testscene::DoorScene(0.0), cam, 1);
  const RigidIcpResult r = RegisterRigidIcp(model.cloud, frame.cloud);
  EXPECT_LT(r.T_target_source.translation().norm(), 1e-4);
  EXPECT_LT(Eigen::AngleAxisd(r.T_target_source.linear()).angle(), 1e-4);
}

// A 40 x 40 cm panel (normal -z) at z = 1 m with a lip at its right edge (normal +x; 4 % of the
// points): only the lip fixes the x translation.
PointCloud PanelWithLip(double lip_dx, double dz, const Eigen::Vector3f& panel_color, int grid = 40) {
  PointCloud c;
  for (int a = 0; a < grid; ++a)
    for (int b = 0; b < grid; ++b) {
      c.points.emplace_back(-0.2f + 0.4f * a / (grid - 1), -0.2f + 0.4f * b / (grid - 1), 1.0f + dz);
      c.normals.emplace_back(0, 0, -1);
      c.colors.push_back(panel_color);
    }
  for (int a = 0; a < 8; ++a)
    for (int b = 0; b < 8; ++b) {
      c.points.emplace_back(0.2f + lip_dx, -0.05f + 0.1f * a / 7, 0.97f + 0.03f * b / 7 + dz);
      c.normals.emplace_back(1, 0, 0);
      c.colors.push_back(panel_color);
    }
  return c;
}

TEST(RigidIcp, WeaklyConstrainedDirectionsKeepTheirStart) {
  // The panel moves 3 mm along its normal; the lip's target is 8 mm off in x (a hand pulling
  // at a handle): with the degeneracy test the x translation, which only the lip's 4 % fix,
  // keeps its start and z is still corrected; without it the lip drags the panel 8 mm.
  const Eigen::Vector3f blue(0.1f, 0.2f, 0.7f);
  const PointCloud source = PanelWithLip(0, 0, blue), target = PanelWithLip(0.008, 0.003, blue);
  RigidIcpOptions o;
  o.point_to_point_weight = 0;
  o.max_distance = 0.02;
  const RigidIcpResult plain = RegisterRigidIcp(source, target, o);
  o.min_constraint_ratio = 0.05;
  const RigidIcpResult aware = RegisterRigidIcp(source, target, o);
  const Eigen::Vector3d tp = plain.T_target_source.translation(), ta = aware.T_target_source.translation();
  std::printf("x / z translation [mm]: plain %.2f / %.2f, degeneracy-aware %.2f / %.2f\n", 1e3 * tp.x(), 1e3 * tp.z(),
              1e3 * ta.x(), 1e3 * ta.z());
  EXPECT_GT(tp.x(), 0.006);
  EXPECT_LT(std::abs(ta.x()), 0.5e-3);
  EXPECT_NEAR(ta.z(), 0.003, 0.3e-3);
  EXPECT_LT(Eigen::AngleAxisd(aware.T_target_source.linear()).angle(), 1e-3);
}

TEST(RigidIcp, ColourTestIgnoresAnOccluder) {
  // A skin-coloured hand 6 mm in front of a blue panel hides a third of it; the panel did not
  // move. Paired with the hand, the panel is pulled towards the camera and tilted.
  const Eigen::Vector3f blue(0.1f, 0.2f, 0.7f), skin(0.88f, 0.67f, 0.55f);
  const PointCloud source = PanelWithLip(0, 0, blue);
  PointCloud target = PanelWithLip(0, 0, blue);
  for (size_t i = 0; i < target.size(); ++i)
    if (target.points[i].x() < -0.07f && target.normals[i].z() < 0) {
      target.points[i].z() -= 0.006f;
      target.colors[i] = skin;
    }
  RigidIcpOptions o;
  o.point_to_point_weight = 0;
  o.max_distance = 0.01;
  const RigidIcpResult plain = RegisterRigidIcp(source, target, o);
  o.max_chromaticity_difference = 0.05;
  const RigidIcpResult colour = RegisterRigidIcp(source, target, o);
  double worst_plain = 0, worst_colour = 0;
  for (const auto& p : source.points) {
    worst_plain = std::max(worst_plain, (plain.T_target_source * p.cast<double>() - p.cast<double>()).norm());
    worst_colour = std::max(worst_colour, (colour.T_target_source * p.cast<double>() - p.cast<double>()).norm());
  }
  std::printf("panel behind a hand: worst point moved %.2f mm without, %.4f mm with the colour test\n", 1e3 * worst_plain,
              1e3 * worst_colour);
  EXPECT_GT(worst_plain, 2e-3);
  EXPECT_LT(worst_colour, 0.1e-3);
  EXPECT_LT(colour.correspondences, plain.correspondences);
}

TEST(RigidIcp, DegenerateInputGetsAClearError) {
  PointCloud empty;
  const auto frame = testscene::Render(testscene::DoorScene(0.0), testscene::SmallCamera(), 4);
  EXPECT_THROW(RegisterRigidIcp(empty, frame.cloud), std::invalid_argument);
  EXPECT_THROW(RegisterRigidIcp(frame.cloud, empty), std::invalid_argument);
  RigidIcpOptions bad;
  bad.max_distance = -1;
  EXPECT_THROW(RegisterRigidIcp(frame.cloud, frame.cloud, bad), std::invalid_argument);
  bad.max_distance = 0.03;
  bad.min_constraint_ratio = 2;
  EXPECT_THROW(RegisterRigidIcp(frame.cloud, frame.cloud, bad), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
