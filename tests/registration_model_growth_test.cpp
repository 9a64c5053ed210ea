// A model that grows (TrackerOptions::grow_distance): a surface that frame 0 did not see joins
// the model when it appears, and is tracked from then on.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>

#include "registration/model_growth.h"
#include "registration/tracker.h"
#include "tests/registration_test_scene.h"

namespace cmx {
namespace {

constexpr int kWall = 1, kPanel = 2;
constexpr int kAppears = 3;       // the panel's first frame
constexpr int kFrames = 7;
constexpr double kApproach = 0.004;  // per frame, the panel towards the camera [m]

// A wall 1.5 m away; from frame kAppears a 20 x 16 cm panel 30 cm in front of it, which then
// comes closer by kApproach a frame.
std::vector<testscene::Rect> Scene(int f) {
  std::vector<testscene::Rect> rects = {{{-1.0, -0.8, 1.5}, {2.0, 0, 0}, {0, 1.6, 0}, {0.6f, 0.6f, 0.6f}, kWall}};
  if (f >= kAppears)
    rects.push_back({{0.05, -0.08, 1.2 - kApproach * (f - kAppears)}, {0.2, 0, 0}, {0, 0.16, 0}, {0.8f, 0.5f, 0.4f}, kPanel});
  return rects;
}

TrackerOptions Growing() {
  TrackerOptions t;
  t.grow_distance = 0.02;
  t.grow_every = 1;
  return t;
}

TrackingResult Track(const TrackerOptions& t) {
  const Camera cam = testscene::SmallCamera();
  const PointCloud model = testscene::Render(Scene(0), cam, 4).cloud;
  auto frame = [&](int f) { return testscene::Render(Scene(f), cam, 2).cloud; };
  return TrackSequence(frame, 0, kFrames, model, NonRigidIcpOptions{}, t);
}

TEST(ModelGrowth, ASurfaceThatAppearsAtFrameKJoinsFromFrameK) {
  const Camera cam = testscene::SmallCamera();
  const int n0 = static_cast<int>(testscene::Render(Scene(0), cam, 4).cloud.size());
  const TrackingResult r = Track(Growing());
  ASSERT_EQ(static_cast<int>(r.first_rows.size()), r.trajectories.points);
  const int gained = r.trajectories.points - n0;
  ASSERT_EQ(static_cast<int>(r.grown.size()), gained);
  // The panel, 20 x 16 cm, one point per 1 cm voxel: about 320 points, all from its first frame.
  EXPECT_GT(gained, 200);
  for (int i = 0; i < n0; ++i) ASSERT_EQ(r.first_rows[i], 0);
  std::vector<double> err;
  for (int i = n0; i < r.trajectories.points; ++i) {
    ASSERT_EQ(r.first_rows[i], kAppears) << "point " << i;
    // On the panel in every frame from then on (it only comes closer: z is its whole motion).
    for (int f = kAppears; f <= kFrames; ++f)
      err.push_back(1e3 * std::abs(r.trajectories.at(f, i).z() - (1.2 - kApproach * (f - kAppears))));
    // Before, it rests with the wall points nearest it, which do not move.
    EXPECT_LT((r.trajectories.at(0, i) - r.trajectories.at(kAppears, i)).norm(), 1e-4);
    EXPECT_LT((r.grown.points[i - n0] - r.trajectories.at(0, i)).norm(), 1e-6);
  }
  std::printf("panel: %d points gained at frame %d; depth error median %.2f mm, max %.2f mm\n", gained, kAppears,
              testscene::Median(err), testscene::Percentile(err, 1.0));
  EXPECT_LT(testscene::Percentile(err, 1.0), 2.0);
}

// A panel 6 cm in front of the wall comes closer by kApproach a frame and is gone from frame
// kAppears on: the wall behind it joins the model, carried back by the wall's points (which stay),
// not by the panel's, nearer to most of it, which moved.
TEST(ModelGrowth, AnUncoveredSurfaceIsCarriedByTheSurfaceItContinues) {
  auto scene = [](int f) {
    std::vector<testscene::Rect> rects = {{{-1.0, -0.8, 1.5}, {2.0, 0, 0}, {0, 1.6, 0}, {0.6f, 0.6f, 0.6f}, kWall}};
    if (f < kAppears)
      rects.push_back({{0.05, -0.08, 1.44 - kApproach * f}, {0.2, 0, 0}, {0, 0.16, 0}, {0.8f, 0.5f, 0.4f}, kPanel});
    return rects;
  };
  const Camera cam = testscene::SmallCamera();
  const PointCloud model = testscene::Render(scene(0), cam, 4).cloud;
  auto frame = [&](int f) { return testscene::Render(scene(f), cam, 2).cloud; };
  const TrackingResult r = TrackSequence(frame, 0, kFrames, model, NonRigidIcpOptions{}, Growing());
  const int n0 = static_cast<int>(model.size());
  ASSERT_GT(r.trajectories.points - n0, 200);
  double moved = 0;
  for (int i = n0; i < r.trajectories.points; ++i) {
    EXPECT_EQ(r.first_rows[i], kAppears);
    EXPECT_NEAR(r.trajectories.at(kAppears, i).z(), 1.5, 1e-3);
    moved = std::max(moved, static_cast<double>((r.trajectories.at(0, i) - r.trajectories.at(kAppears, i)).norm()));
  }
  std::printf("uncovered wall: %d points, carried back by at most %.3f mm\n", r.trajectories.points - n0, 1e3 * moved);
  EXPECT_LT(moved, 1e-4);
}

TEST(ModelGrowth, WhatFrameZeroSawAddsNothingAndChangesNoBit) {
  TrackerOptions grow = Growing(), paper;
  std::vector<testscene::Rect> (*scene)(int) = [](int) { return Scene(kAppears); };
  const Camera cam = testscene::SmallCamera();
  const PointCloud model = testscene::Render(scene(0), cam, 4).cloud;
  auto frame = [&](int f) { return testscene::Render(scene(f), cam, 2).cloud; };
  const TrackingResult a = TrackSequence(frame, 0, 4, model, NonRigidIcpOptions{}, grow);
  const TrackingResult b = TrackSequence(frame, 0, 4, model, NonRigidIcpOptions{}, paper);
  EXPECT_TRUE(a.first_rows.empty());
  EXPECT_TRUE(a.trajectories.positions == b.trajectories.positions);
}

TEST(ModelGrowth, TheModelGrowsNoFurtherThanItsCap) {
  TrackerOptions t = Growing();
  t.grow_max_fraction = 0.05;
  const Camera cam = testscene::SmallCamera();
  const int n0 = static_cast<int>(testscene::Render(Scene(0), cam, 4).cloud.size());
  const TrackingResult r = Track(t);
  EXPECT_GT(r.trajectories.points, n0);
  EXPECT_LE(r.trajectories.points - n0, static_cast<int>(0.05 * n0));
}

TEST(ModelGrowth, TheSameBitsOnAnyThreadCount) {
  const TrackingResult two = Track(Growing());
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  const TrackingResult one = Track(Growing());
  omp_set_num_threads(saved);
  EXPECT_TRUE(one.trajectories.positions == two.trajectories.positions);
  EXPECT_EQ(one.first_rows, two.first_rows);
}

TEST(ModelGrowth, UnexplainedPointsNeedAConnectedSurface) {
  // A 3 x 3 patch of pixels 10 cm off the state: fewer than min_points, so nothing.
  PointCloud state, frame;
  for (int v = 0; v < 20; ++v)
    for (int u = 0; u < 20; ++u) {
      state.points.emplace_back(0.005f * u, 0.005f * v, 1.0f);
      const bool patch = u < 3 && v < 3;
      frame.points.emplace_back(0.005f * u, 0.005f * v, patch ? 0.9f : 1.0f);
      frame.pixels.emplace_back(u, v);
    }
  GrowthOptions o;
  o.min_points = 10;
  EXPECT_TRUE(FindUnexplainedPoints(state, frame, static_cast<int>(frame.size()), o, 1000).frame_points.empty());
  o.min_points = 9;
  o.spacing = 0.001;
  const UnexplainedPoints u = FindUnexplainedPoints(state, frame, static_cast<int>(frame.size()), o, 1000);
  EXPECT_EQ(u.frame_points.size(), 9u);
  // Only the frame's own points count (appended flow targets are not the frame's).
  EXPECT_TRUE(FindUnexplainedPoints(state, frame, 2, o, 1000).frame_points.empty());
  EXPECT_EQ(FindUnexplainedPoints(state, frame, static_cast<int>(frame.size()), o, 4).frame_points.size(), 4u);
}

}  // namespace
}  // namespace cmx
