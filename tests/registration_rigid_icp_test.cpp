// Rigid point-to-plane ICP (the baseline).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/point_kdtree.h"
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

// A cup: cylinder side (radius 7 cm, height 20 cm, axis z) and bottom disk around
// `centre`, sampled on a grid shifted by `phase` (0..1) so that two samples share no point.
PointCloud Cup(const Eigen::Vector3f& centre, float phase) {
  PointCloud c;
  const float r = 0.07f, h = 0.2f;
  for (int a = 0; a < 90; ++a)
    for (int k = 0; k < 40; ++k) {
      const float phi = 2.0f * static_cast<float>(M_PI) * (a + phase) / 90, z = -h / 2 + h * (k + phase) / 40;
      c.points.push_back(centre + Eigen::Vector3f(r * std::cos(phi), r * std::sin(phi), z));
      c.normals.emplace_back(std::cos(phi), std::sin(phi), 0);
    }
  for (int a = 0; a < 24; ++a)
    for (int b = 0; b < 24; ++b) {
      const Eigen::Vector3f q(-r + 2 * r * (a + phase) / 24, -r + 2 * r * (b + phase) / 24, -h / 2);
      if (q.head<2>().norm() >= r) continue;
      c.points.push_back(centre + q);
      c.normals.emplace_back(0, 0, -1);
    }
  return c;
}

TEST(RigidIcp, ConvergesFromAStartFarFromTheSourceFrame) {
  // The object tracker's case: a cup turned over and carried 35 cm since its model was made, the
  // start 3 degrees off in tilt. The spin about the cup's axis is unconstrained, so the
  // degeneracy test must find it, wherever the source's coordinates lie. Linearized about the
  // source's unposed centroid, the lever arms mixed spin and tilt: the tilt was frozen with the
  // spin and ICP stopped 0.53 degrees and 1 mm short.
  const Eigen::Vector3f centre(0.1f, -0.05f, 0.9f);
  const PointCloud source = Cup(centre, 0.0f);
  Eigen::Isometry3d G = Eigen::Isometry3d::Identity();  // the object's motion since the model
  G.linear() = Eigen::AngleAxisd(150 * M_PI / 180, Eigen::Vector3d(1, 0.2, 0).normalized()).toRotationMatrix();
  const Eigen::Vector3d c = centre.cast<double>();
  G.translation() = c - G.linear() * c + Eigen::Vector3d(0.3, 0.15, -0.1);
  const PointCloud target = [&] {
    PointCloud t = Cup(centre, 0.5f);
    for (size_t i = 0; i < t.size(); ++i) {
      t.points[i] = (G * t.points[i].cast<double>()).cast<float>();
      t.normals[i] = (G.linear() * t.normals[i].cast<double>()).cast<float>();
    }
    return t;
  }();
  // The start: 3 degrees of tilt about the cup's centre (x in the cup's frame) and 2 mm off.
  Eigen::Isometry3d off = Eigen::Isometry3d::Identity();
  off.linear() = Eigen::AngleAxisd(3 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();
  off.translation() = c - off.linear() * c + Eigen::Vector3d(0.002, 0, 0.001);
  RigidIcpOptions o;
  o.point_to_point_weight = 0;
  o.max_distance = 0.01;
  o.min_constraint_ratio = 0.005;  // the object tracker's track_min_constraint
  const RigidIcpResult r = RegisterRigidIcp(source, target, o, G * off);
  // The cup's axis and bottom centre, posed by the estimate and by the truth.
  const Eigen::Vector3d axis = r.T_target_source.linear() * Eigen::Vector3d::UnitZ(), true_axis = G.linear() * Eigen::Vector3d::UnitZ();
  const double tilt_deg = std::acos(std::min(1.0, axis.dot(true_axis))) * 180 / M_PI;
  const Eigen::Vector3d bottom = c - Eigen::Vector3d(0, 0, 0.1);
  const double bottom_mm = 1e3 * (r.T_target_source * bottom - G * bottom).norm();
  std::printf("cup far from its model: tilt error %.4f deg, bottom centre %.3f mm, %d iterations\n", tilt_deg, bottom_mm,
              r.iterations);
  EXPECT_LT(tilt_deg, 0.1);
  EXPECT_LT(bottom_mm, 0.3);
}

TEST(RigidIcp, EnergyRatioEndsTheJitterOfNoisyPairs) {
  // With depth noise the pairs change every iteration and the pose jitters above the step
  // thresholds; the energy test ends the ICP there, no farther from the truth than the full
  // budget, whose last iterations only follow the noise.
  const Camera cam = testscene::SmallCamera();
  const Eigen::Isometry3d T = testscene::TurnAndShift();
  const auto model = testscene::RenderBumps(cam, 3, 24);
  auto frame = testscene::RenderBumps(Camera{}, 2, 0, T);  // every 2nd pixel, as the frames
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.0f, 0.004f);
  for (auto& p : frame.cloud.points) p *= 1.0f + noise(rng) / p.z();  // along the ray, 4 mm (Kinect at 2 m)
  // The start: the motion known to 0.3 deg and 3 mm (a tracker's last pose).
  Eigen::Isometry3d start = T;
  start.prerotate(Eigen::AngleAxisd(0.3 * M_PI / 180, Eigen::Vector3d::UnitY()));
  start.pretranslate(Eigen::Vector3d(0.003, 0, 0));
  RigidIcpOptions o;
  o.max_distance = 0.02;
  o.max_iterations = 30;
  const RigidIcpResult full = RegisterRigidIcp(model.cloud, frame.cloud, o, start);
  o.convergence_energy_ratio = 5e-4;
  const RigidIcpResult early = RegisterRigidIcp(model.cloud, frame.cloud, o, start);
  double to_truth = 0, full_to_truth = 0;  // worst model point [m]
  for (const auto& p : model.cloud.points) {
    const Eigen::Vector3d x = p.cast<double>();
    to_truth = std::max(to_truth, (early.T_target_source * x - T * x).norm());
    full_to_truth = std::max(full_to_truth, (full.T_target_source * x - T * x).norm());
  }
  std::printf("noisy pairs: %d iterations (full budget %d), worst point %.3f mm from the truth (full budget %.3f mm)\n",
              early.iterations, full.iterations, 1e3 * to_truth, 1e3 * full_to_truth);
  EXPECT_TRUE(early.converged);
  EXPECT_LT(2 * early.iterations, full.iterations);
  EXPECT_LT(to_truth, full_to_truth + 0.1e-3);  // no worse than the iterations it saved
  EXPECT_LT(to_truth, 1.5e-3);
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
  bad.min_constraint_ratio = 0;
  bad.convergence_energy_ratio = -1e-3;
  EXPECT_THROW(RegisterRigidIcp(frame.cloud, frame.cloud, bad), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
