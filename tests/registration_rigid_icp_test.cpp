// Rigid point-to-plane ICP (the baseline).
#include <gtest/gtest.h>

#include <cmath>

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
}

TEST(RigidIcp, IdentityStaysOnAConvergedInput) {
  const Camera cam = testscene::SmallCamera();
  const auto model = testscene::Render(testscene::DoorScene(0.0), cam, 4);
  const auto frame = testscene::Render(testscene::DoorScene(0.0), cam, 1);
  const RigidIcpResult r = RegisterRigidIcp(model.cloud, frame.cloud);
  EXPECT_LT(r.T_target_source.translation().norm(), 1e-4);
  EXPECT_LT(Eigen::AngleAxisd(r.T_target_source.linear()).angle(), 1e-4);
}

TEST(RigidIcp, DegenerateInputGetsAClearError) {
  PointCloud empty;
  const auto frame = testscene::Render(testscene::DoorScene(0.0), testscene::SmallCamera(), 4);
  EXPECT_THROW(RegisterRigidIcp(empty, frame.cloud), std::invalid_argument);
  EXPECT_THROW(RegisterRigidIcp(frame.cloud, empty), std::invalid_argument);
  RigidIcpOptions bad;
  bad.max_distance = -1;
  EXPECT_THROW(RegisterRigidIcp(frame.cloud, frame.cloud, bad), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
