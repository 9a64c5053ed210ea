// object.track_on_frames: a box turned about its vertical axis, whose frame-0 faces turn out
// of view, tracked by rigid ICP of a growing model to ray-cast frames while the trajectories'
// poses are lost (they never move).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "motion/object_motion.h"
#include "registration_test_scene.h"

namespace cmx {
namespace {

using testscene::Rect;

constexpr int kFrames = 61;
constexpr double kTurnDeg = 180.0;
const Eigen::Vector3d kBoxCentre(0.0, 0.12, 1.0);  // below the optical axis: its top is seen

// The turn at frame t [deg]: eased in and out (up to 4.7 degrees per frame), as a hand turns
// an object; at a constant rate the tracker's constant-velocity start would follow even a
// model that sees nothing.
double TurnDeg(int t) { return kTurnDeg * 0.5 * (1 - std::cos(M_PI * t / (kFrames - 1))); }

// The box's motion at frame t: a turn about the vertical (camera y) axis through its centre.
Eigen::Isometry3d BoxMotion(int t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(TurnDeg(t) * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T.translation() = kBoxCentre - T.linear() * kBoxCentre;
  return T;
}

// The six faces of a box with half sizes h, placed by T (id 1).
void AddBox(const Eigen::Vector3d& h, const Eigen::Isometry3d& T, const Eigen::Vector3f& color, std::vector<Rect>* rects) {
  const Eigen::Vector3d ex(2 * h.x(), 0, 0), ey(0, 2 * h.y(), 0), ez(0, 0, 2 * h.z()), lo = -h;
  const std::vector<Rect> faces = {
      {lo, ex, ey, color, 1}, {lo + ez, ex, ey, color, 1},  // front, back
      {lo, ez, ey, color, 1}, {lo + ex, ez, ey, color, 1},  // left, right
      {lo, ex, ez, color, 1}, {lo + ey, ex, ez, color, 1},  // top (y down), bottom
  };
  for (const Rect& f : faces) rects->push_back(testscene::Transformed(f, T));
}

// A 0.2 x 0.1 x 0.16 m box with a 12-sided prism on its top (radius 4.5 cm, 6 cm high: at any
// turn its facets face every horizontal direction in view, so no slide goes unobserved; with
// a second box there, one horizontal slide had no constraint at all from 105 degrees on), in
// one colour, the whole turned 25 degrees at frame 0 and moved by BoxMotion(t); a static back
// wall (id 2) behind.
std::vector<Rect> BoxScene(int t) {
  const Eigen::Vector3f color(0.80f, 0.35f, 0.20f);
  auto yaw = [](double deg, const Eigen::Vector3d& at) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
    T.translation() = at;
    return T;
  };
  const Eigen::Isometry3d body = BoxMotion(t) * yaw(25.0, kBoxCentre);
  std::vector<Rect> rects;
  AddBox({0.10, 0.05, 0.08}, body, color, &rects);
  const Eigen::Isometry3d prism = body * Eigen::Translation3d(0.04, -0.05, 0.0);  // on the box's top (y down)
  const double r = 0.045, h = 0.06;
  for (int k = 0; k < 12; ++k) {
    const double a0 = M_PI * k / 6, a1 = M_PI * (k + 1) / 6;
    const Eigen::Vector3d p0(r * std::cos(a0), 0, r * std::sin(a0)), p1(r * std::cos(a1), 0, r * std::sin(a1));
    rects.push_back(testscene::Transformed({p0, p1 - p0, {0, -h, 0}, color, 1}, prism));
  }
  const double q = r / std::sqrt(2.0);  // its top: the inscribed square
  rects.push_back(testscene::Transformed({{-q, -h, -q}, {2 * q, 0, 0}, {0, 0, 2 * q}, color, 1}, prism));
  rects.push_back({{-1.5, -1.2, 1.6}, {3.0, 0, 0}, {0, 2.4, 0}, {0.6f, 0.6f, 0.55f}, 2});
  return rects;
}

// Per frame: the estimated pose's rotation error [deg] and the box centre's error [mm].
struct Tracked {
  ObjectMotionResult result;
  std::vector<double> rotation_deg, centre_mm;
};

// max_points: the model's cap (10: no growth); dropouts: frames whose cloud is empty;
// icp_max_points: the ICP's subset; on_grid: the camera given, so pairs come from its pixel grid.
Tracked Track(int max_points, const std::vector<int>& dropouts = {}, int icp_max_points = 20000, bool on_grid = false) {
  Camera cam = testscene::SmallCamera();  // at half its resolution, 160 x 120: a short test
  cam.width /= 2;
  cam.height /= 2;
  cam.fx /= 2;
  cam.fy /= 2;
  cam.cx = (cam.width - 1) / 2.0;
  cam.cy = (cam.height - 1) / 2.0;
  const testscene::Rendered first = testscene::Render(BoxScene(0), cam);
  const int n = static_cast<int>(first.cloud.size());
  // Trajectories lost from the start: every model point stays where frame 0 saw it.
  PointTrajectories traj(kFrames, n);
  for (int t = 0; t < kFrames; ++t)
    for (int i = 0; i < n; ++i) traj.at(t, i) = first.cloud.points[i];
  const std::vector<uint8_t> is_actor(n, 0);
  ObjectMotionInput in;
  in.trajectories = &traj;
  in.is_actor = &is_actor;
  in.onset = 0;
  in.offset = kFrames - 1;
  in.normals = &first.cloud.normals;
  in.colors = &first.cloud.colors;
  if (on_grid) in.camera = &cam;
  in.frame_cloud = [&](int t) {
    if (std::find(dropouts.begin(), dropouts.end(), t) != dropouts.end()) return PointCloud{};
    return testscene::Render(BoxScene(t), cam).cloud;
  };
  Tracked out;
  ObjectMotionResult& r = out.result;
  for (int i = 0; i < n; ++i)
    if (first.ids[i] == 1) r.segment.push_back(i);
  r.motion.assign(kFrames, Eigen::Isometry3d::Identity());
  ObjectMotionOptions o;
  o.track_on_frames = true;
  o.track_max_points = max_points;
  o.track_icp_max_points = icp_max_points;
  TrackObjectOnFrames(in, o, &r);
  for (int t = 0; t < kFrames; ++t) {
    const Eigen::Isometry3d error = r.motion[t] * BoxMotion(t).inverse();
    out.rotation_deg.push_back(Eigen::AngleAxisd(error.linear()).angle() * 180.0 / M_PI);
    out.centre_mm.push_back(1e3 * (r.motion[t] * kBoxCentre - kBoxCentre).norm());  // the turn keeps it
  }
  return out;
}

double Worst(const std::vector<double>& v, int last) { return *std::max_element(v.begin(), v.begin() + last + 1); }

// Scored through 143 degrees (frame 42). Beyond, at this resolution, the growing model falls
// behind too: the box's back faces come into view edge-on, a few pixels wide, and the pairs
// halve (822 at frame 40, 419 at 44) until the turn itself is below track_min_constraint.
constexpr int kLastScored = 42;

TEST(ObjectTracking, GrowingModelFollowsSurfaceTheFirstFrameNeverSaw) {
  const Tracked grown = Track(20000);
  const Tracked fixed = Track(10);  // the model never grows beyond the segment
  const int last = kLastScored;
  std::printf("box turned to %.0f deg: worst rotation / centre error %.2f deg / %.2f mm with the growing model "
              "(+%d points), %.2f deg / %.2f mm with the frame-0 model\n",
              TurnDeg(last), Worst(grown.rotation_deg, last), Worst(grown.centre_mm, last),
              grown.result.grown_points, Worst(fixed.rotation_deg, last), Worst(fixed.centre_mm, last));
  EXPECT_EQ(grown.result.tracked_frames, kFrames - 1);
  EXPECT_GT(grown.result.grown_points, 500);
  EXPECT_EQ(fixed.result.grown_points, 0);
  EXPECT_LT(Worst(grown.rotation_deg, last), 0.5);
  EXPECT_LT(Worst(grown.centre_mm, last), 2.0);
  // The frame-0 model falls behind once its faces leave the view (3.8 deg; from frame 44 it is
  // 150 deg off).
  EXPECT_GT(Worst(fixed.rotation_deg, last), 2.0);
  // Rotations stay rotations over the 60 frames (the constant-velocity start multiplies poses).
  for (const Eigen::Isometry3d& T : grown.result.motion)
    EXPECT_LT((T.linear().transpose() * T.linear() - Eigen::Matrix3d::Identity()).norm(), 1e-9);
}

// Frames without depth (a dropout) keep the trajectories' pose; the tracker goes on from its
// last pose at its velocity and picks the box up again.
TEST(ObjectTracking, FramesWithoutDepthKeepTheTrajectoriesPose) {
  const std::vector<int> dropouts = {20, 21};
  const Tracked r = Track(20000, dropouts);
  EXPECT_EQ(r.result.tracked_frames, kFrames - 1 - static_cast<int>(dropouts.size()));
  for (int t : dropouts) EXPECT_TRUE(r.result.motion[t].isApprox(Eigen::Isometry3d::Identity()));  // the trajectories'
  double worst_after = 0;
  for (int t = 22; t <= kLastScored; ++t) worst_after = std::max(worst_after, r.rotation_deg[t]);
  std::printf("dropout at frames 20-21: worst rotation error over frames 22-%d %.2f deg\n", kLastScored, worst_after);
  EXPECT_LT(worst_after, 0.5);
}

// The frame's pixel grid instead of a kd-tree, and the ICP on every k-th point of a model grown
// past twice the subset: the box is followed as closely.
TEST(ObjectTracking, OnThePixelGridAndAModelSubsetTheBoxIsFollowedAsClosely) {
  const Tracked r = Track(20000, {}, 1500, true);
  const int last = kLastScored;
  std::printf("pixel grid, ICP on at most 1500 of %d model points: worst rotation / centre error %.2f deg / %.2f mm\n",
              static_cast<int>(r.result.segment.size()) + r.result.grown_points, Worst(r.rotation_deg, last),
              Worst(r.centre_mm, last));
  EXPECT_GT(static_cast<int>(r.result.segment.size()) + r.result.grown_points, 3000);  // a subset of every 2nd or 3rd point
  EXPECT_EQ(r.result.tracked_frames, kFrames - 1);
  EXPECT_LT(Worst(r.rotation_deg, last), 0.5);
  EXPECT_LT(Worst(r.centre_mm, last), 2.0);
}

TEST(ObjectTracking, BadOptionsAreRejected) {
  ObjectMotionOptions o;
  o.track_grow_spacing = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = ObjectMotionOptions{};
  o.track_min_pairs = 2;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = ObjectMotionOptions{};
  o.track_min_constraint = 1.5;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = ObjectMotionOptions{};
  o.track_icp_max_points = 5;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = ObjectMotionOptions{};
  o.track_convergence_energy_ratio = 2;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
