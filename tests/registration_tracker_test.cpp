// Tracking through a sequence: the frame-0 model warped frame by frame.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <filesystem>

#include "core/sequence.h"
#include "registration/tracker.h"
#include "tests/registration_test_scene.h"

namespace cmx {
namespace {

using testscene::Median;
using testscene::Percentile;

constexpr double kStepDeg = 1.5;  // per frame: a door opened 90 degrees in 2 s at 30 fps
constexpr int kFrames = 8;

struct DoorTrack {
  testscene::Rendered model;
  TrackingResult result;
};

DoorTrack TrackDoor(const NonRigidIcpOptions& o, const TrackerOptions& tracking = {}) {
  const Camera cam = testscene::SmallCamera();
  DoorTrack t;
  t.model = testscene::Render(testscene::DoorScene(0.0), cam, 4);
  auto frame = [&](int f) { return testscene::Render(testscene::DoorScene(f * kStepDeg * M_PI / 180.0), cam, 1).cloud; };
  t.result = TrackSequence(frame, 0, kFrames, t.model.cloud, o, tracking);
  return t;
}

void DoorErrors(const DoorTrack& t, int f, double* door_median_mm, double* wall_max_mm) {
  std::vector<double> door, wall;
  const Eigen::Isometry3d T = testscene::DoorMotion(f * kStepDeg * M_PI / 180.0);
  for (size_t i = 0; i < t.model.cloud.size(); ++i) {
    const Eigen::Vector3d p = t.model.cloud.points[i].cast<double>();
    const Eigen::Vector3d q = t.result.trajectories.at(f, static_cast<int>(i)).cast<double>();
    if (t.model.ids[i] == testscene::kDoor) door.push_back(1e3 * (q - T * p).norm());
    if (t.model.ids[i] == testscene::kWall) wall.push_back(1e3 * (q - p).norm());
  }
  *door_median_mm = Median(door);
  *wall_max_mm = Percentile(wall, 1.0);
}

TEST(Tracker, DoorOpeningTrackedFrameByFrame) {
  const DoorTrack t = TrackDoor({});
  const TrackingResult& r = t.result;
  ASSERT_EQ(r.trajectories.frames, kFrames + 1);
  ASSERT_EQ(r.trajectories.points, static_cast<int>(t.model.cloud.size()));
  for (int i = 0; i < r.trajectories.points; ++i) ASSERT_EQ(r.trajectories.at(0, i), t.model.cloud.points[i]);
  ASSERT_EQ(r.frames.size(), static_cast<size_t>(kFrames));
  for (int f = 1; f <= kFrames; ++f) {
    double door, wall;
    DoorErrors(t, f, &door, &wall);
    const FrameDiagnostics& d = r.frames[f - 1];
    std::printf("frame %d: door median %.3f mm, wall max %.3f mm; %d ICP, %d GN, %d CG, rel %.1e, E %.3e -> %.3e, "
                "%.1f ms\n", f, door, wall, d.icp_iterations, d.gauss_newton_iterations, d.cg_iterations,
                d.cg_relative_residual, d.energy_initial, d.energy_final, 1e3 * d.seconds_total);
    EXPECT_LT(door, 2.0) << "frame " << f;
    EXPECT_LT(wall, 1.0) << "frame " << f;
    EXPECT_EQ(d.frame, f);
    EXPECT_GT(d.correspondences, 0);
    EXPECT_GT(d.gauss_newton_iterations, 0);
    EXPECT_LE(d.energy_final, d.energy_initial);
  }
  // The per-point transforms of the last frame carry the frame-0 points to their last positions.
  for (int i = 0; i < r.trajectories.points; ++i) {
    const Eigen::Vector3f p = r.T_last_first[i] * t.model.cloud.points[i];
    ASSERT_LT((p - r.trajectories.at(kFrames, i)).norm(), 1e-4f) << i;
  }
}

// A box resting on the floor, lifted straight up 5 mm per frame: its front and side slide
// along themselves, only its top and edges say it rises, while the stiffness graph ties its
// bottom to the static floor.
constexpr double kLiftStep = 0.005;
constexpr int kLiftFrames = 6;
constexpr int kBox = 7;

std::vector<testscene::Rect> BoxOnFloor(double lift) {
  const Eigen::Vector3f box_color(0.25f, 0.35f, 0.85f);
  std::vector<testscene::Rect> rects = {
      {{-2.0, 0.7, 1.0}, {4.0, 0, 0}, {0, 0, 1.8}, {0.45f, 0.40f, 0.35f}, testscene::kFloor},
      {{-2.0, -1.5, 2.8}, {4.0, 0, 0}, {0, 2.2, 0}, {0.60f, 0.60f, 0.55f}, testscene::kBackground},
      {{0.05, 0.4 - lift, 1.6}, {0.3, 0, 0}, {0, 0.3, 0}, box_color, kBox},  // front
      {{0.05, 0.4 - lift, 1.6}, {0, 0, 0.3}, {0, 0.3, 0}, box_color, kBox},  // left side
      {{0.05, 0.4 - lift, 1.6}, {0.3, 0, 0}, {0, 0, 0.3}, box_color, kBox},  // top
  };
  return rects;
}

// Median box error and largest floor drift at the last frame [mm].
std::pair<double, double> TrackLiftedBox(const NonRigidIcpOptions& o) {
  const Camera cam = testscene::SmallCamera();
  const testscene::Rendered model = testscene::Render(BoxOnFloor(0), cam, 2);
  auto frame = [&](int f) { return testscene::Render(BoxOnFloor(f * kLiftStep), cam, 1).cloud; };
  const TrackingResult r = TrackSequence(frame, 0, kLiftFrames, model.cloud, o);
  std::vector<double> box, floor;
  const Eigen::Vector3f lift(0, static_cast<float>(-kLiftFrames * kLiftStep), 0);
  for (size_t i = 0; i < model.cloud.size(); ++i) {
    const Eigen::Vector3f q = r.trajectories.at(kLiftFrames, static_cast<int>(i));
    if (model.ids[i] == kBox) box.push_back(1e3 * (q - model.cloud.points[i] - lift).norm());
    if (model.ids[i] == testscene::kFloor) floor.push_back(1e3 * (q - model.cloud.points[i]).norm());
  }
  return {Median(box), Percentile(floor, 1.0)};
}

TEST(Tracker, BoxLiftedOffTheFloorLeavesIt) {
  const auto [box, floor] = TrackLiftedBox({});
  NonRigidIcpOptions paper_graph;
  paper_graph.concave_crease_deg = 0;
  const auto [box_tied, floor_tied] = TrackLiftedBox(paper_graph);
  std::printf("lifted box after %.0f mm: box median %.2f mm, floor max %.2f mm; without the crease cut %.2f / %.2f mm\n",
              1e3 * kLiftFrames * kLiftStep, box, floor, box_tied, floor_tied);
  // Measured 3.8 mm behind after 30 mm (the tracking target is 5 mm); tied to the
  // floor by the paper's graph it stays 25 mm behind.
  EXPECT_LT(box, 5.0);
  EXPECT_LT(floor, 1.0);
  // The concave crease where box meets floor is what frees it.
  EXPECT_GT(box_tied, 3.0 * box);
}

// A box floating in front of a wall, moving sideways by kSlideStep a frame: faster than the
// non-rigid ICP's updates follow its textureless faces, which slide along themselves.
constexpr double kSlideStep = 0.02;
constexpr int kSlideFrames = 6;

std::vector<testscene::Rect> FloatingBox(double shift) {
  const Eigen::Vector3f box_color(0.85f, 0.55f, 0.40f);
  // A 20 cm cube turned to show the camera three faces at about 45 degrees.
  const Eigen::Isometry3d T = Eigen::Translation3d(shift, 0.05, 1.5) * Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(-M_PI / 5, Eigen::Vector3d::UnitX());
  const Eigen::Vector3d c(-0.1, -0.1, -0.1);
  std::vector<testscene::Rect> rects = {
      {{-2.0, -1.5, 2.8}, {4.0, 0, 0}, {0, 2.2, 0}, {0.60f, 0.60f, 0.55f}, testscene::kBackground}};
  for (const testscene::Rect& face : {testscene::Rect{c, {0.2, 0, 0}, {0, 0.2, 0}, box_color, kBox},
                                      testscene::Rect{c, {0, 0, 0.2}, {0, 0.2, 0}, box_color, kBox + 1},
                                      testscene::Rect{c, {0.2, 0, 0}, {0, 0, 0.2}, box_color, kBox + 2}})
    rects.push_back(testscene::Transformed(face, T));
  return rects;
}

struct SlideErrors {
  double box_mm = 0, wall_max_mm = 0;  // median box error, largest wall drift at the last frame
};

SlideErrors TrackSlidingBox(const TrackerOptions& tracking, double step, TrackingResult* result = nullptr) {
  const Camera cam = testscene::SmallCamera();
  const testscene::Rendered model = testscene::Render(FloatingBox(0), cam, 2);
  auto frame = [&](int f) { return testscene::Render(FloatingBox(f * step), cam, 1).cloud; };
  const TrackingResult r = TrackSequence(frame, 0, kSlideFrames, model.cloud, NonRigidIcpOptions{}, tracking);
  if (result) *result = r;
  std::vector<double> box, wall;
  const Eigen::Vector3f shift(static_cast<float>(kSlideFrames * step), 0, 0);
  for (size_t i = 0; i < model.cloud.size(); ++i) {
    const Eigen::Vector3f q = r.trajectories.at(kSlideFrames, static_cast<int>(i));
    if (model.ids[i] >= kBox) box.push_back(1e3 * (q - model.cloud.points[i] - shift).norm());
    if (model.ids[i] == testscene::kBackground) wall.push_back(1e3 * (q - model.cloud.points[i]).norm());
  }
  return SlideErrors{Median(box), Percentile(wall, 1.0)};
}

TEST(Tracker, CoarseLevelFollowsABoxMovingPastTheGate) {
  // 5 cm per frame: beyond the 3 cm gate of the paper's search, within the coarse level's 9 cm.
  const double step = 0.05;
  TrackerOptions coarse;
  coarse.coarse_spacing = 0.03;
  TrackingResult two_threads;
  const SlideErrors on = TrackSlidingBox(coarse, step, &two_threads), off = TrackSlidingBox({}, step);
  std::printf("box slid %.0f mm: median error %.2f mm coarse to fine, %.2f mm with the paper's search; wall max "
              "%.2f / %.2f mm\n", 1e3 * kSlideFrames * step, on.box_mm, off.box_mm, on.wall_max_mm, off.wall_max_mm);
  EXPECT_LT(on.box_mm, 2.0);
  EXPECT_GT(off.box_mm, 10.0 * on.box_mm);
  EXPECT_LT(on.wall_max_mm, 1.0);
  // At rest the level moves no point by coarse_min_motion: the paper's search, bit for bit.
  TrackingResult still_coarse, still_paper;
  const SlideErrors still = TrackSlidingBox(coarse, 0.0, &still_coarse);
  TrackSlidingBox({}, 0.0, &still_paper);
  EXPECT_LT(still.box_mm, 0.5);
  EXPECT_TRUE(still_coarse.trajectories.positions == still_paper.trajectories.positions);
  // The same bits on one thread.
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  TrackingResult one_thread;
  TrackSlidingBox(coarse, step, &one_thread);
  omp_set_num_threads(saved);
  EXPECT_TRUE(one_thread.trajectories.positions == two_threads.trajectories.positions);
}

TEST(Tracker, ReadsAFolderSequence) {
  // A short sequence written with the TUM writer, read back, back-projected, tracked.
  Camera cam;
  cam.width = 160;
  cam.height = 120;
  cam.fx = cam.fy = 131.25;
  cam.cx = 79.5;
  cam.cy = 59.5;
  const std::string dir = (std::filesystem::temp_directory_path() / "cmx_registration_tracker_seq").string();
  std::filesystem::remove_all(dir);
  {
    RgbdSequenceWriter w(dir, cam);
    for (int f = 0; f < 3; ++f) {
      w.Write(testscene::Images(testscene::Render(testscene::DoorScene(f * M_PI / 180.0), cam, 1), cam, f, f / 30.0));
    }
    w.Finish();
  }
  const RgbdSequenceReader reader(dir);
  ASSERT_EQ(reader.size(), 3);
  BackProjectOptions bp;
  const PointCloud full = BackProjectFrame(reader.ReadFrame(0), reader.camera(), bp);
  std::vector<int> every4;
  for (size_t i = 0; i < full.size(); i += 4) every4.push_back(static_cast<int>(i));
  const PointCloud model = full.Select(every4);
  int calls = 0;
  const TrackingResult r = TrackSequence(reader, 0, 2, model, {}, {}, bp, [&](const FrameDiagnostics& d, int done, int total) {
    ++calls;
    EXPECT_EQ(total, 2);
    EXPECT_EQ(done, calls);
    EXPECT_GT(d.frame_points, 1000);
  });
  EXPECT_EQ(calls, 2);
  ASSERT_EQ(r.trajectories.frames, 3);
  EXPECT_NEAR(r.frames[1].timestamp, 2 / 30.0, 1e-6);
  EXPECT_THROW(TrackSequence(reader, 0, 3, model, {}, {}, bp), std::invalid_argument);
  EXPECT_THROW(TrackSequence(reader, 2, 1, model, {}, {}, bp), std::invalid_argument);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cmx
