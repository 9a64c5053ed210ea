// The non-rigid ICP's deformation-graph mode (NonRigidIcpOptions::node_spacing) on the analytic
// scenes of the registration tests: rigid motion, the door tracked frame by frame, the same bits
// on any thread count, and fewer unknowns than points.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>

#include "registration/deformation_graph.h"
#include "registration/nonrigid_icp.h"
#include "registration/tracker.h"
#include "tests/registration_test_scene.h"

namespace cmx {
namespace {

using testscene::Median;
using testscene::Percentile;

NonRigidIcpOptions GraphOptions(double spacing) {
  NonRigidIcpOptions o;
  o.node_spacing = spacing;
  return o;
}

TEST(DeformationGraph, NodesAreOnePointPerVoxelWithFewerUnknowns) {
  const auto model = testscene::Render(testscene::DoorScene(0.0), testscene::SmallCamera(), 2);
  const NonRigidIcp icp(model.cloud, GraphOptions(0.06));
  const std::vector<int>& nodes = icp.graph_points();
  ASSERT_EQ(static_cast<int>(nodes.size()), icp.graph().points);
  std::printf("%zu model points, %zu nodes, %zu node edges\n", model.cloud.size(), nodes.size(), icp.graph().edges());
  EXPECT_LT(nodes.size() * 8, model.cloud.size());
  EXPECT_GT(nodes.size(), 100u);
  for (size_t k = 1; k < nodes.size(); ++k) ASSERT_LT(nodes[k - 1], nodes[k]);
  EXPECT_GE(nodes.front(), 0);
  EXPECT_LT(nodes.back(), static_cast<int>(model.cloud.size()));
  EXPECT_GT(icp.graph().edges(), nodes.size());
  EXPECT_TRUE(icp.aggregates().empty());
  // The paper's mode: every point is a vertex.
  const NonRigidIcp dense(model.cloud, NonRigidIcpOptions{});
  ASSERT_EQ(dense.graph_points().size(), model.cloud.size());
  EXPECT_EQ(dense.graph_points()[5], 5);
}

TEST(DeformationGraph, RigidMotionRecoveredByEveryPoint) {
  const Camera cam = testscene::SmallCamera();
  const Eigen::Isometry3d T = testscene::TurnAndShift();
  const auto model = testscene::RenderBumps(cam, 3, 24);
  const auto frame = testscene::RenderBumps(Camera{}, 1, 0, T);
  NonRigidIcpOptions o = GraphOptions(0.08);
  o.max_distance = 0.08;
  o.max_icp_iterations = 15;
  const NonRigidIcpResult r = RegisterNonRigid(model.cloud, frame.cloud, o);
  double worst_pos = 0, worst_rot = 0;
  std::vector<double> errs;
  for (size_t i = 0; i < model.cloud.size(); ++i) {
    const Eigen::Vector3d x = model.cloud.points[i].cast<double>();
    const double e = (r.warped_points[i].cast<double>() - T * x).norm();
    errs.push_back(1e3 * e);
    worst_pos = std::max(worst_pos, e);
    const Eigen::AngleAxisd aa(r.transforms[i].linear().cast<double>().transpose() * T.linear());
    worst_rot = std::max(worst_rot, std::abs(aa.angle()) * 180.0 / M_PI);
    // The transform carries the point to its warped position.
    ASSERT_LT((r.transforms[i] * model.cloud.points[i] - r.warped_points[i]).norm(), 1e-5f) << i;
    ASSERT_LT((WarpParamsToIsometry(r.parameters[i], x).translation() - r.transforms[i].translation().cast<double>()).norm(), 1e-5);
  }
  std::printf("graph mode, rigid motion: median %.4f mm, worst %.4f mm, worst rotation %.4f deg; %d GN, %d CG\n",
              Median(errs), 1e3 * worst_pos, worst_rot, r.gauss_newton_iterations, r.cg_iterations);
  EXPECT_LT(worst_pos, 0.5e-3);
  EXPECT_LT(worst_rot, 0.1);
  EXPECT_GT(r.correspondences, static_cast<int>(model.cloud.size() * 0.9));
}

constexpr double kStepDeg = 1.5;
constexpr int kFrames = 8;

// The door of Tracker.DoorOpeningTrackedFrameByFrame, tracked in graph mode.
TrackingResult TrackDoor(const testscene::Rendered& model, const NonRigidIcpOptions& o) {
  const Camera cam = testscene::SmallCamera();
  auto frame = [&](int f) { return testscene::Render(testscene::DoorScene(f * kStepDeg * M_PI / 180.0), cam, 1).cloud; };
  return TrackSequence(frame, 0, kFrames, model.cloud, o, TrackerOptions{});
}

TEST(DeformationGraph, DoorOpeningTrackedFrameByFrame) {
  // Every 2nd pixel: 19.2k model points 1.5 cm apart, nodes 3 cm apart.
  const auto model = testscene::Render(testscene::DoorScene(0.0), testscene::SmallCamera(), 2);
  const TrackingResult r = TrackDoor(model, GraphOptions(0.03));
  for (int f = 1; f <= kFrames; ++f) {
    std::vector<double> door, wall;
    const Eigen::Isometry3d T = testscene::DoorMotion(f * kStepDeg * M_PI / 180.0);
    for (size_t i = 0; i < model.cloud.size(); ++i) {
      const Eigen::Vector3d p = model.cloud.points[i].cast<double>();
      const Eigen::Vector3d q = r.trajectories.at(f, static_cast<int>(i)).cast<double>();
      if (model.ids[i] == testscene::kDoor) door.push_back(1e3 * (q - T * p).norm());
      if (model.ids[i] == testscene::kWall) wall.push_back(1e3 * (q - p).norm());
    }
    const FrameDiagnostics& d = r.frames[f - 1];
    std::printf("frame %d: door median %.3f mm, wall median %.3f max %.3f mm; %d GN, %d CG, %.1f ms\n", f, Median(door),
                Median(wall), Percentile(wall, 1.0), d.gauss_newton_iterations, d.cg_iterations, 1e3 * d.seconds_total);
    EXPECT_LT(Median(door), 2.0) << "frame " << f;
    EXPECT_LT(Median(wall), 0.5) << "frame " << f;
    EXPECT_LT(Percentile(wall, 1.0), 2.5) << "frame " << f;
    EXPECT_LE(d.energy_final, d.energy_initial) << "frame " << f;
  }
}

TEST(DeformationGraph, SameResultOnAnyThreadCount) {
  const Camera cam = testscene::SmallCamera();
  const auto model = testscene::Render(testscene::DoorScene(0.0), cam, 3);
  const auto frame = testscene::Render(testscene::DoorScene(3.0 * M_PI / 180.0), cam, 1);
  const int saved = omp_get_max_threads();
  std::vector<NonRigidIcpResult> runs;
  for (int t : {1, 2, 3}) {
    omp_set_num_threads(t);
    NonRigidIcp icp(model.cloud, GraphOptions(0.05));
    icp.SetCamera(cam, 1);
    runs.push_back(icp.Register(model.cloud, frame.cloud));
  }
  omp_set_num_threads(saved);
  ASSERT_GT(runs[0].cg_iterations, 0);
  for (size_t k = 1; k < runs.size(); ++k) {
    EXPECT_EQ(runs[0].cg_iterations, runs[k].cg_iterations) << k;
    EXPECT_EQ(runs[0].energy, runs[k].energy) << k;
    EXPECT_EQ(runs[0].correspondence, runs[k].correspondence) << k;
    for (size_t i = 0; i < runs[0].warped_points.size(); ++i)
      ASSERT_EQ(runs[0].warped_points[i], runs[k].warped_points[i]) << k << " " << i;
  }
}

TEST(DeformationGraph, EnergyOfTheStartAndBadInput) {
  const Camera cam = testscene::SmallCamera();
  const auto model = testscene::Render(testscene::DoorScene(0.0), cam, 4);
  NonRigidIcp icp(model.cloud, GraphOptions(0.05));
  // At rest and paired with itself, E is zero; each solve's energy never rises.
  std::vector<int> self(model.cloud.size());
  for (size_t i = 0; i < self.size(); ++i) self[i] = static_cast<int>(i);
  EXPECT_EQ(icp.Energy(model.cloud, model.cloud, self, std::vector<Vector6d>(model.cloud.size(), Vector6d::Zero())), 0.0);
  const auto frame = testscene::Render(testscene::DoorScene(2.0 * M_PI / 180.0), cam, 1);
  const NonRigidIcpResult r = icp.Register(model.cloud, frame.cloud);
  EXPECT_LT(r.energy.back(), r.energy.front());
  EXPECT_THROW(icp.Register(model.cloud.Select({0, 1, 2, 3}), frame.cloud), std::invalid_argument);
  EXPECT_THROW(icp.Register(model.cloud, frame.cloud, std::vector<Vector6d>(3)), std::invalid_argument);
  EXPECT_THROW(icp.TearEdges(std::vector<char>(icp.graph().edges() + 1, 0)), std::invalid_argument);
  NonRigidIcpOptions bad = GraphOptions(0.0005);
  EXPECT_THROW(NonRigidIcp(model.cloud, bad), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
