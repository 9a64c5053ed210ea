// The active region (TrackerOptions::active_hops): each frame solves only the points that may
// move and their graph neighbourhood; the still rest keeps its state.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>

#include "core/backproject.h"
#include "registration/active_region.h"
#include "registration/correspondence.h"
#include "registration/tracker.h"
#include "tests/registration_test_scene.h"

namespace cmx {
namespace {

constexpr int kFrames = 6;
constexpr double kStepDeg = 1.0;  // the door opens by this per frame

// The door scene's frame f as images (depth and colour of every pixel).
RgbdFrame DoorFrame(int f, const Camera& cam) {
  return testscene::Images(testscene::Render(testscene::DoorScene(f * kStepDeg * M_PI / 180.0), cam, 1), cam, f, f / 30.0);
}

struct DoorRun {
  PointCloud model;
  std::vector<int> ids;  // rect id per model point
  TrackingResult result;
};

DoorRun TrackDoor(int hops) {
  const Camera cam = testscene::SmallCamera();
  DoorRun run;
  const auto rendered = testscene::Render(testscene::DoorScene(0), cam, 2);  // 1.5 cm apart, as cmx run's
  run.model = rendered.cloud;
  run.ids = rendered.ids;
  BackProjectOptions bp;
  bp.pixel_stride = 2;
  TrackerOptions t;
  t.active_hops = hops;
  run.result = TrackSequence([&](int f) { return DoorFrame(f, cam); }, cam, 0, kFrames, run.model, NonRigidIcpOptions{},
                             t, bp);
  return run;
}

TEST(ActiveRegion, TheDoorIsTrackedAsByTheWholeSolveAndStillPointsKeepTheirState) {
  const DoorRun whole = TrackDoor(0);
  const DoorRun part = TrackDoor(TrackerOptions{}.active_hops);
  const int n = static_cast<int>(part.model.size());
  int most = 0;
  for (const FrameDiagnostics& d : part.result.frames) most = std::max(most, d.active_points);
  for (const FrameDiagnostics& d : whole.result.frames) EXPECT_EQ(d.active_points, n);
  std::printf("model %d points, at most %d solved in a frame\n", n, most);
  EXPECT_GT(most, 0);
  EXPECT_LT(most, n / 2);
  std::vector<double> err_whole, err_part, diff;
  int still = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d x = part.model.points[i].cast<double>();
    if (part.ids[i] == testscene::kDoor) {
      const Eigen::Vector3d truth = testscene::DoorMotion(kFrames * kStepDeg * M_PI / 180.0) * x;
      err_whole.push_back(1e3 * (whole.result.trajectories.at(kFrames, i).cast<double>() - truth).norm());
      err_part.push_back(1e3 * (part.result.trajectories.at(kFrames, i).cast<double>() - truth).norm());
    }
    diff.push_back(1e3 * (part.result.trajectories.at(kFrames, i) - whole.result.trajectories.at(kFrames, i)).norm());
    // The wall and background left of the hinge (more than 60 pixels from the door in the
    // image) never move: they keep their frame-0 positions to the bit in the active region's run.
    const bool far = part.model.pixels[i].x() < 100;
    if (far && (part.ids[i] == testscene::kWall || part.ids[i] == testscene::kBackground)) {
      ++still;
      for (int f = 1; f <= kFrames; ++f)
        ASSERT_EQ(part.result.trajectories.at(f, i), part.model.points[i])
            << i << " frame " << f << " moved " << (part.result.trajectories.at(f, i) - part.model.points[i]).norm()
            << " pixel " << part.model.pixels[i].transpose();
    }
  }
  std::printf("door error median: whole %.2f mm, active region %.2f mm; the two runs differ by %.3f mm (median), "
              "%.2f mm (max); %d still points checked\n",
              testscene::Median(err_whole), testscene::Median(err_part), testscene::Median(diff),
              testscene::Percentile(diff, 1.0), still);
  EXPECT_GT(still, 100);
  // Door points near the hinge, 2 m away, move less than active_min_motion a frame and lag
  // until the depth test or the hops reach them (measured 4.5 against 3.3 mm).
  EXPECT_LT(testscene::Median(err_part), 5.0);
  EXPECT_LT(testscene::Median(err_part), testscene::Median(err_whole) + 1.5);
}

TEST(ActiveRegion, TheSameBitsOnAnyThreadCount) {
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const DoorRun one = TrackDoor(5);
  omp_set_num_threads(2);
  const DoorRun two = TrackDoor(5);
  omp_set_num_threads(threads);
  EXPECT_TRUE(one.result.trajectories.positions == two.result.trajectories.positions);
}

TEST(ActiveRegion, SeedsAreDepthChangesAndMotionsGrownByGraphHops) {
  const Camera cam = testscene::SmallCamera();
  // A wall 1.5 m away; the frame also shows a 10 x 10 cm panel 20 cm in front of it.
  const testscene::Rect wall{{-1.0, -0.8, 1.5}, {2.0, 0, 0}, {0, 1.6, 0}, {0.6f, 0.6f, 0.6f}, 1};
  const testscene::Rect panel{{0.3, 0.1, 1.3}, {0.1, 0, 0}, {0, 0.1, 0}, {0.8f, 0.5f, 0.4f}, 2};
  const PointCloud model = testscene::Render({wall}, cam, 4).cloud;
  const PointCloud frame = testscene::Render({wall, panel}, cam, 2).cloud;
  FrameGrid grid;
  grid.SetCamera(cam, 2);
  grid.Build(frame);
  const StiffnessGraph graph = BuildStiffnessGraph(model.points, NonRigidIcpOptions{}, &model.normals);
  const TrackerOptions defaults;
  ActiveRegionOptions o;
  o.depth_change = defaults.active_depth_change;
  o.min_motion = defaults.active_min_motion;
  o.hops = 0;
  const int n = static_cast<int>(model.size());
  EXPECT_EQ(static_cast<int>(SelectActivePoints(model, {}, {}, frame, grid, graph, o).size()), n);  // off
  // The wall points behind the panel are the seeds: with 0 hops beyond them (hops 1 grows them).
  int behind = 0;
  for (const Eigen::Vector3f& p : model.points) {
    const Eigen::Vector2f uv = cam.Project(p * (1.3f / p.z()));
    const Eigen::Vector2f lo = cam.Project(Eigen::Vector3f(0.3f, 0.1f, 1.3f)), hi = cam.Project(Eigen::Vector3f(0.4f, 0.2f, 1.3f));
    behind += uv.x() > lo.x() + 2 && uv.x() < hi.x() - 2 && uv.y() > lo.y() + 2 && uv.y() < hi.y() - 2 ? 1 : 0;
  }
  o.hops = 1;
  const std::vector<int> one_hop = SelectActivePoints(model, {}, {}, frame, grid, graph, o);
  o.hops = 4;
  const std::vector<int> four_hops = SelectActivePoints(model, {}, {}, frame, grid, graph, o);
  std::printf("%d model points, %d well behind the panel; active with 1 hop %zu, with 4 hops %zu\n", n, behind,
              one_hop.size(), four_hops.size());
  EXPECT_GE(static_cast<int>(one_hop.size()), behind);
  EXPECT_GT(four_hops.size(), one_hop.size());
  EXPECT_TRUE(std::includes(four_hops.begin(), four_hops.end(), one_hop.begin(), one_hop.end()));
  EXPECT_LT(static_cast<int>(four_hops.size()), n / 4);
  // Past max_fraction: every point.
  o.max_fraction = 0.01;
  EXPECT_EQ(static_cast<int>(SelectActivePoints(model, {}, {}, frame, grid, graph, o).size()), n);
  // A point that moved in the last frame is a seed; the frame as the model: no depth change.
  o.max_fraction = 0.5;
  o.hops = 1;
  std::vector<Eigen::Vector3f> previous = model.points;
  previous[n / 2].x() += 1.5f * static_cast<float>(o.min_motion);
  FrameGrid same;
  same.SetCamera(cam, 2);
  same.Build(model);
  EXPECT_TRUE(SelectActivePoints(model, {}, {}, model, same, graph, o).empty());
  const std::vector<int> moved = SelectActivePoints(model, previous, {}, model, same, graph, o);
  ASSERT_FALSE(moved.empty());
  EXPECT_TRUE(std::binary_search(moved.begin(), moved.end(), n / 2));
  EXPECT_EQ(static_cast<int>(moved.size()), 1 + graph.offsets[n / 2 + 1] - graph.offsets[n / 2]);
}

TEST(ActiveRegion, SubGraphKeepsTheEdgesBetweenItsVertices) {
  const Camera cam = testscene::SmallCamera();
  const testscene::Rect wall{{-1.0, -0.8, 1.5}, {2.0, 0, 0}, {0, 1.6, 0}, {0.6f, 0.6f, 0.6f}, 1};
  const PointCloud model = testscene::Render({wall}, cam, 8).cloud;
  const StiffnessGraph graph = BuildStiffnessGraph(model.points, NonRigidIcpOptions{}, &model.normals);
  std::vector<int> even;
  for (int i = 0; i < graph.points; i += 2) even.push_back(i);
  std::vector<int> edge_of;
  const StiffnessGraph sub = SubGraph(graph, even, &edge_of);
  ASSERT_EQ(sub.points, static_cast<int>(even.size()));
  ASSERT_EQ(edge_of.size(), sub.edges());
  size_t expected = 0;
  for (size_t e = 0; e < graph.edges(); ++e) expected += graph.edge_i[e] % 2 == 0 && graph.edge_j[e] % 2 == 0 ? 1 : 0;
  EXPECT_EQ(sub.edges(), expected);
  for (size_t e = 0; e < sub.edges(); ++e) {
    EXPECT_EQ(even[sub.edge_i[e]], graph.edge_i[edge_of[e]]);
    EXPECT_EQ(even[sub.edge_j[e]], graph.edge_j[edge_of[e]]);
    EXPECT_EQ(sub.weight[e], graph.weight[edge_of[e]]);
  }
  ASSERT_EQ(static_cast<int>(sub.offsets.size()), sub.points + 1);
  EXPECT_EQ(sub.offsets.back(), static_cast<int>(2 * sub.edges()));
}

TEST(ActiveRegion, TheDeformationGraphSolvesEveryNode) {
  const Camera cam = testscene::SmallCamera();
  const PointCloud model = testscene::Render(testscene::DoorScene(0), cam, 8).cloud;
  NonRigidIcpOptions o;
  o.node_spacing = 0.05;
  BackProjectOptions bp;
  const TrackingResult r = TrackSequence([&](int f) { return DoorFrame(f, cam); }, cam, 0, 2, model, o, TrackerOptions{}, bp);
  for (const FrameDiagnostics& d : r.frames) EXPECT_EQ(d.active_points, static_cast<int>(model.size()));
  TrackerOptions t;
  t.active_hops = -1;
  EXPECT_THROW(t.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
