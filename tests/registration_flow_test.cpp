// Optical-flow pairs (registration/image_flow.h), the camera's motion (registration/
// scene_motion.h) and the tracker that starts each frame from them: a textured wall and a plate
// in front of it, ray-cast into depth and colour images.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>

#include "core/backproject.h"
#include "core/sequence.h"
#include "registration/correspondence.h"
#include "registration/image_flow.h"
#include "registration/scene_motion.h"
#include "registration/tracker.h"
#include "tests/registration_test_scene.h"

namespace cmx {
namespace {

using testscene::Median;
using testscene::Percentile;
using testscene::Rect;

constexpr int kWallId = 1, kPlateId = 2;

// Smooth value noise in [0, 1] on a lattice of `cell` metres (hashed, no period).
double ValueNoise(double x, double y, double cell, uint32_t seed) {
  auto hash = [seed](int64_t i, int64_t j) {
    uint32_t h = static_cast<uint32_t>(i * 73856093) ^ static_cast<uint32_t>(j * 19349663) ^ (seed * 83492791u);
    h ^= h >> 13;
    h *= 0x5bd1e995u;
    h ^= h >> 15;
    return (h & 0xffffu) / 65535.0;
  };
  const double fx = x / cell, fy = y / cell;
  const int64_t i = static_cast<int64_t>(std::floor(fx)), j = static_cast<int64_t>(std::floor(fy));
  double a = fx - i, b = fy - j;
  a = a * a * (3 - 2 * a);
  b = b * b * (3 - 2 * b);
  return (1 - b) * ((1 - a) * hash(i, j) + a * hash(i + 1, j)) + b * ((1 - a) * hash(i, j + 1) + a * hash(i + 1, j + 1));
}

struct Frame {
  RgbdFrame images;
  LabelImage ids;  // rect id per pixel, 0 = nothing
};

// Ray-casts every pixel; a textured rect's colour is its base colour times two octaves of
// value noise in its own coordinates (so the texture moves with it), else the base colour.
Frame RenderFrame(const std::vector<Rect>& rects, const Camera& cam, bool textured) {
  Frame out;
  out.images.depth = DepthImage(cam.width, cam.height, 0.f);
  out.images.color = ColorImage(cam.width, cam.height, 0);
  out.ids = LabelImage(cam.width, cam.height, 0);
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      const testscene::RayHit hit = testscene::CastRay(rects, d);
      if (hit.rect < 0) continue;
      const Rect& r = rects[hit.rect];
      const double ba = hit.a * r.edge_u.norm(), bb = hit.b * r.edge_v.norm();
      const double shade = textured ? 0.35 + 0.65 * (0.6 * ValueNoise(ba, bb, 0.04, r.id) +
                                                     0.4 * ValueNoise(ba, bb, 0.01, 7 * r.id + 1))
                                    : 1.0;
      *out.images.depth.at(u, v) = static_cast<float>(hit.t * d.z());
      for (int c = 0; c < 3; ++c)
        out.images.color.at(u, v)[c] = static_cast<uint8_t>(std::lround(255.0 * std::clamp(shade * r.color[c], 0.0, 1.0)));
      *out.ids.at(u, v) = static_cast<uint16_t>(r.id);
    }
  }
  return out;
}

// A wall 1.2 m away filling the view and a 16 cm plate 0.9 m away, moved by `offset`.
std::vector<Rect> PlateScene(const Eigen::Vector3d& offset) {
  Rect wall{{-1.0, -0.8, 1.2}, {2.0, 0, 0}, {0, 1.6, 0}, {0.55f, 0.75f, 0.95f}, kWallId};
  Rect plate{Eigen::Vector3d(-0.25, -0.08, 0.9) + offset, {0.16, 0, 0}, {0, 0.16, 0}, {0.95f, 0.7f, 0.5f}, kPlateId};
  return {wall, plate};
}

constexpr double kStep = 0.06;  // plate motion per frame [m]: twice the ICP's gate
Eigen::Vector3d PlateOffset(int f) { return Eigen::Vector3d(kStep * f, 0.01 * f, 0.0); }

int IdAt(const Frame& fr, const Eigen::Vector2i& px) { return *fr.ids.at(px.x(), px.y()); }

TEST(ImageFlow, PairsLiftedTo3DAndOccludedPixelsRejected) {
  const Camera cam;  // 640x480, fx 525
  const Frame f0 = RenderFrame(PlateScene(PlateOffset(0)), cam, true);
  const Frame f1 = RenderFrame(PlateScene(PlateOffset(1)), cam, true);
  BackProjectOptions bp;
  bp.pixel_stride = 2;
  const PointCloud state = BackProjectFrame(f0.images, cam, bp);
  PointCloud frame = BackProjectFrame(f1.images, cam, bp);
  const size_t frame_points = frame.size();
  ImageFlow flow;
  flow.Compute(f0.images.color, f1.images.color);
  FrameGrid grid;
  grid.SetCamera(cam, bp.pixel_stride);
  grid.Build(frame);
  std::vector<int> pairs;
  std::vector<FlowTarget> targets;
  FlowTargets(flow, state, cam, f0.images.depth, f1.images.depth, grid, frame, {}, &targets);
  const int count = AppendFlowPairs(targets, state.points, 0.f, &frame, &pairs);  // the static wall's pairs too
  EXPECT_EQ(frame.size(), frame_points + count);
  ASSERT_EQ(pairs.size(), state.size());
  std::vector<double> wall_mm, plate_mm;
  int plate_points = 0, covered = 0, covered_paired = 0, wrong_surface = 0;
  for (size_t i = 0; i < state.size(); ++i) {
    const int id = IdAt(f0, state.pixels[i]);
    const Eigen::Vector3d truth = state.points[i].cast<double>() + (id == kPlateId ? PlateOffset(1) : Eigen::Vector3d::Zero());
    plate_points += id == kPlateId;
    // A wall point the plate covers in frame 1 has nothing to pair with.
    const Eigen::Vector2f uv = cam.Project(truth.cast<float>());
    const bool hidden = id == kWallId && cam.InImage(uv.x(), uv.y()) &&
                        *f1.ids.at(static_cast<int>(uv.x() + 0.5f), static_cast<int>(uv.y() + 0.5f)) == kPlateId;
    covered += hidden;
    const int j = pairs[i];
    if (j < 0) continue;
    covered_paired += hidden;
    wrong_surface += IdAt(f1, frame.pixels[j]) != id;
    (id == kPlateId ? plate_mm : wall_mm).push_back(1e3 * (frame.points[j].cast<double>() - truth).norm());
  }
  std::printf("%d pairs of %zu points; wall %zu pairs, median %.2f mm, p90 %.2f; plate %zu of %d, median %.2f, p90 %.2f;"
              " %d covered wall points, %d paired; %d pairs on the wrong surface\n",
              count, state.size(), wall_mm.size(), Median(wall_mm), Percentile(wall_mm, 0.9), plate_mm.size(),
              plate_points, Median(plate_mm), Percentile(plate_mm, 0.9), covered, covered_paired, wrong_surface);
  EXPECT_GT(wall_mm.size(), state.size() / 2);
  EXPECT_GT(plate_mm.size(), static_cast<size_t>(plate_points) / 2);
  EXPECT_LT(Median(wall_mm), 2.0);
  EXPECT_LT(Median(plate_mm), 2.0);
  EXPECT_LT(Percentile(plate_mm, 0.9), 4.0);
  EXPECT_GT(covered, 500);
  EXPECT_EQ(covered_paired, 0);
  EXPECT_EQ(wrong_surface, 0);
}

TEST(ImageFlow, SamePairsOnAnyThreadCount) {
  const Camera cam;
  const Frame f0 = RenderFrame(PlateScene(PlateOffset(0)), cam, true);
  const Frame f1 = RenderFrame(PlateScene(PlateOffset(1)), cam, true);
  BackProjectOptions bp;
  bp.pixel_stride = 2;
  const PointCloud state = BackProjectFrame(f0.images, cam, bp);
  std::vector<PointCloud> frames;
  std::vector<std::vector<int>> pairs(2);
  const int saved = omp_get_max_threads();
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    frames.push_back(BackProjectFrame(f1.images, cam, bp));
    ImageFlow flow;
    flow.Compute(f0.images.color, f1.images.color);
    FrameGrid grid;
    grid.SetCamera(cam, bp.pixel_stride);
    grid.Build(frames.back());
    std::vector<FlowTarget> targets;
    FlowTargets(flow, state, cam, f0.images.depth, f1.images.depth, grid, frames.back(), {}, &targets);
    AppendFlowPairs(targets, state.points, 0.f, &frames.back(), &pairs[threads - 1]);
  }
  omp_set_num_threads(saved);
  EXPECT_EQ(pairs[0], pairs[1]);
  EXPECT_TRUE(frames[0].points == frames[1].points);
}

TEST(ImageFlow, NoiseIsTheImagesGreyNoiseNotItsTexture) {
  const Camera cam;
  const Frame f = RenderFrame(PlateScene(PlateOffset(0)), cam, true);
  ImageFlow flow;
  EXPECT_EQ(flow.Noise(), 0.f);  // nothing computed
  flow.Compute(f.images.color, f.images.color);
  EXPECT_LT(flow.Noise(), 0.3f);  // two octaves of texture, no noise
  // Gaussian noise of 3 grey levels, the same on every channel (so the grey image's).
  ColorImage noisy = f.images.color;
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, 3.0);
  for (int v = 0; v < noisy.height; ++v)
    for (int u = 0; u < noisy.width; ++u) {
      const double e = n(rng);
      for (int c = 0; c < 3; ++c) noisy.at(u, v)[c] = static_cast<uint8_t>(std::clamp(std::lround(noisy.at(u, v)[c] + e), 0l, 255l));
    }
  flow.Compute(noisy, noisy);
  EXPECT_NEAR(flow.Noise(), 3.0, 0.4);
}

TEST(ImageFlow, RefusesImagesOfDifferentSizes) {
  ImageFlow flow;
  EXPECT_THROW(flow.Compute(ColorImage(8, 8), ColorImage(8, 9)), std::invalid_argument);
  EXPECT_THROW(flow.Compute(ColorImage(), ColorImage()), std::invalid_argument);
  Eigen::Vector2f to;
  EXPECT_FALSE(flow.Map({1, 1}, 1.f, &to));  // nothing computed
}

struct PlateTrack {
  PointCloud model;
  std::vector<int> model_ids;
  TrackingResult result;
};

constexpr int kTrackFrames = 4;

PlateTrack TrackPlate(bool flow_pairs, bool textured, double scene_fraction = TrackerOptions{}.flow_scene_fraction) {
  const Camera cam;
  std::vector<Frame> frames;
  for (int f = 0; f <= kTrackFrames; ++f) frames.push_back(RenderFrame(PlateScene(PlateOffset(f)), cam, textured));
  BackProjectOptions bp;
  bp.pixel_stride = 2;
  PlateTrack t;
  t.model = BackProjectFrame(frames[0].images, cam, bp);
  for (const Eigen::Vector2i& px : t.model.pixels) t.model_ids.push_back(IdAt(frames[0], px));
  TrackerOptions tracking;
  tracking.flow_pairs = flow_pairs;
  tracking.flow_scene_fraction = scene_fraction;
  t.result = TrackSequence([&](int f) { return frames[f].images; }, cam, 0, kTrackFrames, t.model, {}, tracking, bp);
  return t;
}

// Median plate error and 99th-percentile wall error at frame f [mm].
void PlateErrors(const PlateTrack& t, int f, double* plate_median, double* wall_p99) {
  std::vector<double> plate, wall;
  for (size_t i = 0; i < t.model.size(); ++i) {
    const Eigen::Vector3d p = t.model.points[i].cast<double>();
    const Eigen::Vector3d q = t.result.trajectories.at(f, static_cast<int>(i)).cast<double>();
    if (t.model_ids[i] == kPlateId) plate.push_back(1e3 * (q - p - PlateOffset(f)).norm());
    if (t.model_ids[i] == kWallId) wall.push_back(1e3 * (q - p).norm());
  }
  *plate_median = Median(plate);
  *wall_p99 = Percentile(wall, 0.99);
}

TEST(Tracker, FlowPairsFollowAPlateMovingTwiceTheGatePerFrame) {
  const PlateTrack paper = TrackPlate(false, true);
  const PlateTrack flow = TrackPlate(true, true);
  // The camera stands still: its motion never starts a frame, so the paper's search alone
  // (flow_scene_fraction 0) gives the same trajectories.
  const PlateTrack no_camera_start = TrackPlate(false, true, 0.0);
  EXPECT_TRUE(paper.result.trajectories.positions == no_camera_start.result.trajectories.positions);
  for (int f = 1; f <= kTrackFrames; ++f) {
    double plate_paper, wall_paper, plate_flow, wall_flow;
    PlateErrors(paper, f, &plate_paper, &wall_paper);
    PlateErrors(flow, f, &plate_flow, &wall_flow);
    const FrameDiagnostics& d = flow.result.frames[f - 1];
    std::printf("frame %d: plate median %.2f mm (paper's search %.1f), wall p99 %.2f mm (%.2f); %d flow pairs, %.1f ms flow\n",
                f, plate_flow, plate_paper, wall_flow, wall_paper, d.flow_pairs, 1e3 * d.seconds_flow);
    EXPECT_LT(plate_flow, 5.0) << "frame " << f;
    EXPECT_LT(wall_flow, 2.0) << "frame " << f;
    EXPECT_GT(plate_paper, 20.0) << "frame " << f << ": the paper's search should lose a 6 cm step";
    EXPECT_GT(d.flow_pairs, 0);
    EXPECT_EQ(paper.result.frames[f - 1].flow_pairs, 0);
    EXPECT_FALSE(paper.result.frames[f - 1].scene_motion) << "frame " << f;
    EXPECT_FALSE(flow.result.frames[f - 1].scene_motion) << "frame " << f;
  }
}

TEST(Tracker, FlowPairsWithoutTextureFallBackToThePapersSearch) {
  const PlateTrack paper = TrackPlate(false, false);
  const PlateTrack flow = TrackPlate(true, false);
  ASSERT_EQ(paper.result.trajectories.positions.size(), flow.result.trajectories.positions.size());
  for (int f = 1; f <= kTrackFrames; ++f) EXPECT_LT(flow.result.frames[f - 1].flow_pairs, static_cast<int>(flow.model.size() / 100));
  EXPECT_TRUE(paper.result.trajectories.positions == flow.result.trajectories.positions);
}

TEST(Tracker, AFrameWithoutDepthKeepsTheModelWhereItWas) {
  const Camera cam;
  std::vector<Frame> frames;
  for (int f = 0; f <= 3; ++f) frames.push_back(RenderFrame(PlateScene(PlateOffset(f) * 0.2), cam, true));
  std::fill(frames[2].images.depth.data.begin(), frames[2].images.depth.data.end(), 0.f);
  BackProjectOptions bp;
  bp.pixel_stride = 4;
  const PointCloud model = BackProjectFrame(frames[0].images, cam, bp);
  for (bool flow : {false, true}) {
    TrackerOptions tracking;
    tracking.flow_pairs = flow;
    const TrackingResult r =
        TrackSequence([&](int f) { return frames[f].images; }, cam, 0, 3, model, {}, tracking, bp);
    ASSERT_EQ(r.frames.size(), 3u);
    EXPECT_EQ(r.frames[1].frame_points, 0);
    for (int i = 0; i < r.trajectories.points; ++i) ASSERT_EQ(r.trajectories.at(2, i), r.trajectories.at(1, i));
    EXPECT_GT(r.frames[2].correspondences, 0);  // tracking goes on after it
  }
}

// --- a moving camera: the whole view moves (registration/scene_motion.h) -------------------

// The camera at frame f: 5 cm to the side, 1 cm down and 1.5 deg about its vertical axis per
// frame (the scene moves past the ICP's 3 cm gate each frame).
Eigen::Isometry3d CameraPose(int f) {
  return Eigen::Translation3d(0.05 * f, 0.01 * f, 0.0) * Eigen::AngleAxisd(1.5 * f * M_PI / 180, Eigen::Vector3d::UnitY());
}

// The plate scene (the plate at rest) seen from CameraPose(f), tracked on `threads` threads.
PlateTrack TrackFromAMovingCamera(double scene_fraction, int threads = 1) {
  const Camera cam;
  std::vector<Frame> frames;
  for (int f = 0; f <= kTrackFrames; ++f) {
    std::vector<Rect> rects = PlateScene(Eigen::Vector3d::Zero());
    for (Rect& r : rects) r = testscene::Transformed(r, CameraPose(f).inverse());
    frames.push_back(RenderFrame(rects, cam, true));
  }
  BackProjectOptions bp;
  bp.pixel_stride = 2;
  PlateTrack t;
  t.model = BackProjectFrame(frames[0].images, cam, bp);
  TrackerOptions tracking;
  tracking.flow_scene_fraction = scene_fraction;
  const int saved = omp_get_max_threads();
  omp_set_num_threads(threads);
  t.result = TrackSequence([&](int f) { return frames[f].images; }, cam, 0, kTrackFrames, t.model, {}, tracking, bp);
  omp_set_num_threads(saved);
  return t;
}

// Median distance of the tracked model at frame f from where the camera's motion puts it [mm].
double CameraMotionError(const PlateTrack& t, int f) {
  std::vector<double> e;
  const Eigen::Isometry3d T = CameraPose(f).inverse();  // frame-0 camera coordinates -> frame f's
  for (size_t i = 0; i < t.model.size(); ++i)
    e.push_back(1e3 * (t.result.trajectories.at(f, static_cast<int>(i)).cast<double>() -
                       T * t.model.points[i].cast<double>()).norm());
  return Median(e);
}

TEST(Tracker, TheCamerasMotionStartsEveryPoint) {
  const PlateTrack start = TrackFromAMovingCamera(TrackerOptions{}.flow_scene_fraction);
  const PlateTrack paper = TrackFromAMovingCamera(0.0);
  for (int f = 1; f <= kTrackFrames; ++f) {
    const double with = CameraMotionError(start, f), without = CameraMotionError(paper, f);
    std::printf("frame %d: tracked scene %.2f mm from the camera's motion (without the start %.1f mm), %.1f ms\n", f,
                with, without, 1e3 * start.result.frames[f - 1].seconds_flow);
    EXPECT_TRUE(start.result.frames[f - 1].scene_motion) << "frame " << f;
    EXPECT_FALSE(paper.result.frames[f - 1].scene_motion) << "frame " << f;
    EXPECT_LT(with, 0.75 * f) << "frame " << f << ": drifting by more than 0.75 mm a frame";
    EXPECT_GT(without, 20.0) << "frame " << f << ": the paper's search should lose a 5 cm step";
  }
}

TEST(Tracker, TheCamerasMotionIsTheSameOnAnyThreadCount) {
  const PlateTrack one = TrackFromAMovingCamera(TrackerOptions{}.flow_scene_fraction, 1);
  const PlateTrack two = TrackFromAMovingCamera(TrackerOptions{}.flow_scene_fraction, 2);
  EXPECT_TRUE(one.result.trajectories.positions == two.result.trajectories.positions);
}

TEST(SceneMotion, ImagesOfAnotherSizeTellNothing) {
  const Camera cam;
  const Frame f0 = RenderFrame(PlateScene(Eigen::Vector3d::Zero()), cam, true);
  SceneMotionEstimator estimator(cam);
  const SceneMotion none = estimator.Estimate(f0.images.color, f0.images.depth, ColorImage(8, 8, 0), DepthImage(8, 8, 1.f));
  EXPECT_FALSE(none.moved);
  EXPECT_EQ(none.samples, 0);
  const SceneMotion same = estimator.Estimate(f0.images.color, f0.images.depth, f0.images.color, f0.images.depth);
  EXPECT_FALSE(same.moved);
  EXPECT_GT(same.still, same.samples / 2);
  EXPECT_THROW(SceneMotionEstimator(cam, SceneMotionOptions{0}), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
