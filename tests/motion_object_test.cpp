// Contact-guided object segmentation and motion on constructed trajectories: a drawer pulled out
// of a cabinet and a door turning on its hinge, with their true segments and motions.
#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Geometry>
#include <random>

#include "motion/object_motion.h"

namespace cmx {
namespace {

struct Scene {
  PointTrajectories traj;
  std::vector<uint8_t> is_actor;
  std::vector<int> moving;  // truth: model indices of the moved part
  std::vector<Eigen::Isometry3d> truth;  // per frame: p_t = truth[t] * p_0 for the moved part
  int onset = 6, offset = 25;
  Eigen::Vector3f contact = Eigen::Vector3f::Zero();
};

// A cabinet front (z = 1.2, 0.6 x 0.5 m, 1 cm grid) with an opening in which a part (0.3 x 0.2
// m) sits 1 cm in front; a hand patch on the part's centre. The part follows `motion(s)`,
// s in [0, 1] over the interaction, and stays put after it; the hand moves with it from onset.
template <class Motion>
Scene MakeScene(Motion motion, float noise, unsigned seed, int frames = 30) {
  Scene s;
  std::vector<Eigen::Vector3f> p0;
  std::vector<int> kind;  // 0 static, 1 part, 2 hand
  for (int y = 0; y < 50; ++y)
    for (int x = 0; x < 60; ++x) {
      const float px = -0.3f + 0.01f * x, py = -0.25f + 0.01f * y;
      const bool in_part = std::abs(px) <= 0.15f && std::abs(py) <= 0.1f;
      p0.push_back({px, py, in_part ? 1.19f : 1.2f});
      kind.push_back(in_part ? 1 : 0);
    }
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 6; ++x) {
      p0.push_back({-0.025f + 0.01f * x, -0.015f + 0.01f * y, 1.17f});
      kind.push_back(2);
    }
  const int n = static_cast<int>(p0.size());
  s.traj = PointTrajectories(frames, n);
  s.is_actor.assign(n, 0);
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.f, noise);
  for (int i = 0; i < n; ++i) {
    if (kind[i] == 1) s.moving.push_back(i);
    if (kind[i] == 2) s.is_actor[i] = 1;
  }
  for (int t = 0; t < frames; ++t) {
    const double a = std::clamp((t - s.onset) / double(s.offset - s.onset), 0.0, 1.0);
    const Eigen::Isometry3d T = motion(a);
    s.truth.push_back(T);
    for (int i = 0; i < n; ++i) {
      Eigen::Vector3f p = p0[i];
      if (kind[i] == 1) p = T.cast<float>() * p;
      if (kind[i] == 2) p = t < s.onset ? Eigen::Vector3f(p + Eigen::Vector3f(0, 0, -0.01f * (s.onset - t))) : Eigen::Vector3f(T.cast<float>() * p);
      s.traj.at(t, i) = p + (noise > 0 ? Eigen::Vector3f(g(rng), g(rng), g(rng)) : Eigen::Vector3f::Zero());
    }
  }
  s.contact = Eigen::Vector3f(0, 0, 1.18f);
  return s;
}

Eigen::Isometry3d Drawer(double s) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(0, 0, -0.25 * s);  // pulled towards the camera
  return T;
}

Eigen::Isometry3d Door(double s) {
  // Hinge along y at the part's left edge (x = -0.15, z = 1.19), up to 50 degrees.
  const Eigen::Vector3d pivot(-0.15, 0, 1.19);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.87 * s, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T.translation() = pivot - T.linear() * pivot;
  return T;
}

double IoU(const std::vector<int>& a, const std::vector<int>& b) {
  std::vector<int> i, u;
  std::set_intersection(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(i));
  std::set_union(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(u));
  return u.empty() ? 0.0 : static_cast<double>(i.size()) / u.size();
}

double RotationErrorDeg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / M_PI;
}

// Pose errors over the interaction (relative to onset, as the result defines them).
void ExpectPoses(const Scene& s, const ObjectMotionResult& r, double max_deg, double max_m) {
  ASSERT_EQ(static_cast<int>(r.motion.size()), s.offset - s.onset + 1);
  const Eigen::Isometry3d T_on = s.truth[s.onset];
  for (int t = s.onset; t <= s.offset; ++t) {
    const Eigen::Isometry3d truth = s.truth[t] * T_on.inverse();
    const Eigen::Isometry3d& est = r.motion[t - s.onset];
    EXPECT_LT(RotationErrorDeg(est, truth), max_deg) << "frame " << t;
    // Translation error measured at the part's centre (the origin is 1.2 m away).
    const Eigen::Vector3d c = T_on * Eigen::Vector3d(0, 0, 1.19);
    EXPECT_LT((est * c - truth * c).norm(), max_m) << "frame " << t;
  }
}

ObjectMotionInput InputOf(const Scene& s) {
  ObjectMotionInput in;
  in.trajectories = &s.traj;
  in.is_actor = &s.is_actor;
  in.onset = s.onset;
  in.offset = s.offset;
  in.contact_point = s.contact;
  in.seed = 3;
  return in;
}

TEST(ObjectMotion, DrawerSegmentAndPosesExact) {
  const Scene s = MakeScene(Drawer, 0.0f, 1);
  const ObjectMotionResult r = SegmentObject(InputOf(s));
  EXPECT_EQ(r.segment, s.moving);
  EXPECT_TRUE(r.moved);
  EXPECT_GT(r.cluster_motion, 10 * r.other_motion);
  for (int i : r.cluster) EXPECT_TRUE(std::binary_search(s.moving.begin(), s.moving.end(), i));
  ExpectPoses(s, r, 1e-3, 1e-5);
  EXPECT_TRUE(r.motion[0].matrix().isIdentity());
}

TEST(ObjectMotion, DoorWithNoise) {
  const Scene s = MakeScene(Door, 0.001f, 2);
  ObjectMotionOptions o;
  const ObjectMotionResult r = SegmentObject(InputOf(s), o);
  // Every door point is found; the only extra points are static ones on the hinge line (within
  // ~1.5 cm of the axis they move by less than the inlier threshold: indistinguishable).
  std::vector<int> fp, fn;
  std::set_difference(r.segment.begin(), r.segment.end(), s.moving.begin(), s.moving.end(), std::back_inserter(fp));
  std::set_difference(s.moving.begin(), s.moving.end(), r.segment.begin(), r.segment.end(), std::back_inserter(fn));
  EXPECT_EQ(fn.size(), 0u);
  for (int i : fp) {
    const Eigen::Vector3f p = s.traj.at(0, i);
    EXPECT_LT(std::hypot(p.x() + 0.15f, p.z() - 1.19f), 0.015f) << "point " << i;
  }
  EXPECT_GE(IoU(r.segment, s.moving), 0.93);
  ExpectPoses(s, r, 0.3, 0.002);
  // The local frame: origin at the contact point, x along the part's long side (world x),
  // z facing the camera.
  EXPECT_TRUE(r.T_cam_local.translation().isApprox(s.contact.cast<double>()));
  EXPECT_GT(std::abs(r.T_cam_local.linear().col(0).x()), 0.99);
  EXPECT_LT(r.T_cam_local.linear().col(2).z(), -0.99);
  EXPECT_NEAR(r.T_cam_local.linear().determinant(), 1.0, 1e-9);
}

TEST(ObjectMotion, IntersectionRemovesAPointThatDeviatesInOneFrameOnly) {
  Scene s = MakeScene(Drawer, 0.0f, 1);
  const int bad = s.moving[37];
  s.traj.at(15, bad) += Eigen::Vector3f(0.03f, 0, 0);  // one frame off the drawer's motion
  ObjectMotionOptions near_only;  // the rule for points that moved far would take it back
  near_only.closer_to_motion_far_ratio = 0;
  ObjectMotionResult r = SegmentObject(InputOf(s), near_only);
  EXPECT_FALSE(std::binary_search(r.segment.begin(), r.segment.end(), bad));
  EXPECT_EQ(r.segment.size(), s.moving.size() - 1);
  // The relaxed rule (inlier in 90 % of the frames) keeps it.
  ObjectMotionOptions o = near_only;
  o.min_inlier_fraction = 0.9;
  r = SegmentObject(InputOf(s), o);
  EXPECT_TRUE(std::binary_search(r.segment.begin(), r.segment.end(), bad));
  EXPECT_EQ(r.segment, s.moving);
  // So does the default: the point went 25 cm with the drawer, 3 cm off it in one frame.
  EXPECT_EQ(SegmentObject(InputOf(s)).segment, s.moving);
}

// The camera at the origin of MakeScene's frame: 1 px = 1 cm at 1.2 m.
Camera DrawerCamera() {
  Camera cam;
  cam.width = 120;
  cam.height = 100;
  cam.fx = cam.fy = 120;
  cam.cx = 59.5;
  cam.cy = 49.5;
  return cam;
}

// How far frame t is through the scene's interaction, in [0, 1] (the argument of its motion).
double InteractionFraction(const Scene& s, int t) {
  return std::clamp((t - s.onset) / double(s.offset - s.onset), 0.0, 1.0);
}

// Depth of the drawer scene at interaction fraction a, ray-cast: the part (its rectangle
// pulled 0.25 a towards the camera), the cabinet front at 1.2 m, the cabinet's inside (1.5 m)
// behind the opening. 1 px = 1 cm at 1.2 m.
DepthImage DrawerDepth(const Camera& cam, double a) {
  DepthImage d(cam.width, cam.height, 0.0f);
  const double zp = 1.19 - 0.25 * a;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const double dx = (u - cam.cx) / cam.fx, dy = (v - cam.cy) / cam.fy;
      const bool on_part = std::abs(dx * zp) <= 0.15 && std::abs(dy * zp) <= 0.1;
      const bool in_opening = std::abs(dx * 1.2) <= 0.15 && std::abs(dy * 1.2) <= 0.1;
      *d.at(u, v) = static_cast<float>(on_part ? zp : in_opening ? 1.5 : 1.2);
    }
  return d;
}

TEST(ObjectMotion, FrameEvidenceMendsTheSegmentWhereTrajectoriesErr) {
  Scene s = MakeScene(Drawer, 0.0f, 1);
  // Three drawer points lag 2 cm in one frame (the tracker fell behind); a cabinet point next
  // to the drawer is dragged along with it (the tracker's error, not the world's).
  const std::vector<int> lagging = {s.moving[5], s.moving[120], s.moving[300]};
  for (int i : lagging) s.traj.at(15, i) += Eigen::Vector3f(0, 0, 0.02f);
  int dragged = -1;
  for (int i = 0; i < s.traj.points && dragged < 0; ++i) {
    const Eigen::Vector3f p = s.traj.at(0, i);
    if (!s.is_actor[i] && std::abs(p.x() - 0.17f) < 0.003f && std::abs(p.y()) < 0.003f) dragged = i;
  }
  ASSERT_GE(dragged, 0);
  for (int t = 0; t < s.traj.frames; ++t) s.traj.at(t, dragged) = s.truth[t].cast<float>() * s.traj.at(0, dragged);
  const Camera cam = DrawerCamera();
  ObjectMotionInput in = InputOf(s);
  in.camera = &cam;
  in.depth = [&](int t) { return DrawerDepth(cam, InteractionFraction(s, t)); };
  // The intersection alone (the closer-to-the-motion rule would take the lagging points back
  // too, from the trajectories: here the frames are to do it).
  ObjectMotionOptions intersection;
  intersection.closer_to_motion_ratio = 0;
  ObjectMotionOptions trajectories_only = intersection;
  trajectories_only.frame_evidence = false;
  const ObjectMotionResult before = SegmentObject(InputOf(s), trajectories_only);
  for (int i : lagging) EXPECT_FALSE(std::binary_search(before.segment.begin(), before.segment.end(), i));
  EXPECT_TRUE(std::binary_search(before.segment.begin(), before.segment.end(), dragged));
  const ObjectMotionResult after = SegmentObject(in, intersection);
  EXPECT_EQ(after.segment, s.moving);
  EXPECT_EQ(after.evidence_added, 3);
  EXPECT_EQ(after.evidence_removed, 1);
  ExpectPoses(s, after, 1e-3, 1e-4);
  // A depth image of the wrong size is an error, not a guess.
  in.depth = [&](int) { return DepthImage(10, 10, 1.0f); };
  EXPECT_THROW(SegmentObject(in, intersection), std::runtime_error);
}

// The door's points 2.5-6 cm from its hinge (x = -0.15) lag 15 mm at `frame`, as the wall's
// stiffness holds them in the tracker; returns them.
std::vector<int> LagNearTheHinge(Scene* s, int frame) {
  std::vector<int> lagging;
  for (int i : s->moving) {
    const Eigen::Vector3f p = s->traj.at(0, i);
    if (p.x() > -0.125f && p.x() < -0.09f) lagging.push_back(i);
  }
  for (int i : lagging) s->traj.at(frame, i) += Eigen::Vector3f(0, 0, -0.015f);
  return lagging;
}

TEST(ObjectMotion, PointsCloserToTheMotionJoinTheSegment) {
  // The door's points 2.5-6 cm from its hinge lag 15 mm in one frame (the wall's stiffness held
  // them): beyond the inlier threshold once, so the intersection drops them, though they follow
  // the door everywhere else and move 2-5 cm.
  Scene s = MakeScene(Door, 0.001f, 2);
  const std::vector<int> lagging = LagNearTheHinge(&s, 18);
  ASSERT_GT(lagging.size(), 40u);
  ObjectMotionOptions intersection;
  intersection.closer_to_motion_ratio = 0;
  const ObjectMotionResult before = SegmentObject(InputOf(s), intersection);
  for (int i : lagging) EXPECT_FALSE(std::binary_search(before.segment.begin(), before.segment.end(), i));
  const ObjectMotionResult after = SegmentObject(InputOf(s));
  EXPECT_EQ(after.closer_added, static_cast<int>(after.segment.size() - before.segment.size()));
  EXPECT_GE(after.closer_added, static_cast<int>(lagging.size()));
  for (int i : lagging) EXPECT_TRUE(std::binary_search(after.segment.begin(), after.segment.end(), i)) << i;
  // Static points stay out, except on the hinge line, where nothing tells them apart.
  for (int i : after.segment)
    if (!std::binary_search(s.moving.begin(), s.moving.end(), i)) {
      const Eigen::Vector3f p = s.traj.at(0, i);
      EXPECT_LT(std::hypot(p.x() + 0.15f, p.z() - 1.19f), 0.015f) << "point " << i;
    }
  // A point 3 cm off in one frame is a glitch, not lag: it stays out.
  Scene g = MakeScene(Door, 0.001f, 2);
  const int bad = lagging.back();
  g.traj.at(18, bad) += Eigen::Vector3f(0.03f, 0, 0);
  const ObjectMotionResult glitch = SegmentObject(InputOf(g));
  EXPECT_FALSE(std::binary_search(glitch.segment.begin(), glitch.segment.end(), bad));
  ObjectMotionOptions bad_ratio;
  bad_ratio.closer_to_motion_ratio = 1.5;
  EXPECT_THROW(SegmentObject(InputOf(s), bad_ratio), std::invalid_argument);
}

TEST(ObjectMotion, PointsThatMovedFarWithTheObjectJoinThoughTheyDrift) {
  // The drawer's top rows drift upwards by a tenth of the drawer's travel (a surface the frames
  // stop seeing slides along itself): up to 25 mm off the motion at the end, beyond every bound
  // of the closer-to-motion rule, yet they moved 25 cm with the drawer. Cabinet points dragged
  // half as far as the drawer went stay out.
  Scene s = MakeScene(Drawer, 0.0f, 1);
  std::vector<int> drifting, dragged;
  for (int i : s.moving)
    if (s.traj.at(0, i).y() > 0.075f) drifting.push_back(i);
  for (int i = 0; i < s.traj.points; ++i) {
    const Eigen::Vector3f p = s.traj.at(0, i);
    if (!s.is_actor[i] && p.y() > 0.115f && p.y() < 0.135f && std::abs(p.x()) < 0.1f) dragged.push_back(i);
  }
  ASSERT_GE(drifting.size(), 40u);
  ASSERT_GE(dragged.size(), 20u);
  for (int t = 1; t < s.traj.frames; ++t) {
    const float travel = (s.truth[t].translation() - s.truth[0].translation()).norm();
    for (int i : drifting) s.traj.at(t, i).y() -= 0.1f * travel;
    for (int i : dragged) s.traj.at(t, i).z() -= 0.5f * travel;
  }
  ObjectMotionOptions near_only;
  near_only.closer_to_motion_far_ratio = 0;
  const ObjectMotionResult before = SegmentObject(InputOf(s), near_only);
  const ObjectMotionResult after = SegmentObject(InputOf(s));
  auto count_in = [](const std::vector<int>& segment, const std::vector<int>& points) {
    int k = 0;
    for (int i : points) k += std::binary_search(segment.begin(), segment.end(), i);
    return k;
  };
  EXPECT_EQ(count_in(before.segment, drifting), 0);
  EXPECT_EQ(count_in(after.segment, drifting), static_cast<int>(drifting.size()));
  EXPECT_EQ(count_in(after.segment, dragged), 0);
  EXPECT_EQ(after.segment, s.moving);
  ObjectMotionOptions bad;
  bad.closer_to_motion_far_ratio = -0.1;
  EXPECT_THROW(SegmentObject(InputOf(s), bad), std::invalid_argument);
}

constexpr int kHeldOffset = 12;

TEST(ObjectMotion, PointsFollowingTheHeldMotionJoinTheSegment) {
  // The trajectories' contact ended at frame 12, a third into a 50 degree door opening that
  // goes on to 25 (the pipeline holds the contact on the posed door meanwhile). The door's
  // points 2.5-6 cm from its hinge lag 15 mm at frame 11 (the wall's stiffness held them), so
  // the intersection drops them, and by frame 12 they have moved too little for the
  // closer-to-motion rule to tell them from the wall.
  Scene s = MakeScene(Door, 0.001f, 5);
  const std::vector<int> lagging = LagNearTheHinge(&s, 11);
  ObjectMotionInput in = InputOf(s);
  in.offset = kHeldOffset;
  ObjectMotionResult r = SegmentObject(in, {});
  const std::vector<int> segment_before = r.segment;
  // The held frames' poses (the truth here, as the object tracking would give them).
  r.motion.clear();
  for (int t = s.onset; t <= s.offset; ++t) r.motion.push_back(s.truth[t] * s.truth[s.onset].inverse());
  const int closer_before = r.closer_added;
  const int added = AddPointsCloserToTheHeldMotion(s.traj, s.is_actor, s.onset, {}, &r);
  std::printf("segment IoU %.3f over frames %d..%d, %.3f with the held motion to %d (+%d points)\n",
              IoU(segment_before, s.moving), s.onset, kHeldOffset, IoU(r.segment, s.moving), s.offset, added);
  EXPECT_EQ(r.closer_added_on_hold, added);
  EXPECT_EQ(r.closer_added, closer_before + added);
  EXPECT_TRUE(std::is_sorted(r.segment.begin(), r.segment.end()));
  int lagging_before = 0, lagging_after = 0;
  for (int i : lagging) {
    lagging_before += std::binary_search(segment_before.begin(), segment_before.end(), i);
    lagging_after += std::binary_search(r.segment.begin(), r.segment.end(), i);
  }
  std::printf("lagging points in the segment: %d -> %d of %zu\n", lagging_before, lagging_after, lagging.size());
  EXPECT_LT(lagging_before, static_cast<int>(lagging.size()) / 2);
  EXPECT_EQ(lagging_after, static_cast<int>(lagging.size()));
  EXPECT_GT(IoU(r.segment, s.moving), IoU(segment_before, s.moving) + 0.03);
  // The points added are the door's, but on the hinge line, where nothing tells them apart.
  int static_added = 0;
  for (int i : r.segment)
    if (!std::binary_search(segment_before.begin(), segment_before.end(), i) &&
        !std::binary_search(s.moving.begin(), s.moving.end(), i)) {
      const Eigen::Vector3f p = s.traj.at(0, i);
      static_added += std::hypot(p.x() + 0.15f, p.z() - 1.19f) > 0.015f;
    }
  EXPECT_EQ(static_added, 0);
  // Off with the ratio: nothing is added.
  ObjectMotionOptions off;
  off.closer_to_motion_ratio = 0;
  EXPECT_EQ(AddPointsCloserToTheHeldMotion(s.traj, s.is_actor, s.onset, off, &r), 0);
  EXPECT_THROW(AddPointsCloserToTheHeldMotion(s.traj, s.is_actor, s.traj.frames - 2, {}, &r), std::invalid_argument);
}

TEST(ObjectMotion, AFragmentTornOffWithTheHandIsNotTheObject) {
  // A door turning 10 degrees whose handle (the ~10 points nearest the contact) the tracker
  // tore off and pulled 6 cm towards the camera with the hand: the single split of the paper
  // cuts off that isolated group, while the door is still joined to the wall along its hinge,
  // and takes the handle for the object (as in kinect door_open runs).
  Scene s = MakeScene([](double a) { return Door(0.2 * a); }, 0.001f, 2);
  std::vector<int> handle;
  for (int i : s.moving)
    if ((s.traj.at(0, i) - s.contact).norm() < 0.022f) handle.push_back(i);
  ASSERT_GE(handle.size(), 8u);
  for (int t = s.onset + 1; t < s.traj.frames; ++t)
    for (int i : handle) s.traj.at(t, i) += Eigen::Vector3f(0, 0, -0.06f * static_cast<float>(InteractionFraction(s, t)));
  std::vector<int> door;
  std::set_difference(s.moving.begin(), s.moving.end(), handle.begin(), handle.end(), std::back_inserter(door));
  ObjectMotionOptions single;
  single.min_cluster_fraction = 0;
  const ObjectMotionResult paper = SegmentObject(InputOf(s), single);
  EXPECT_LE(paper.cluster.size(), handle.size());
  for (int i : paper.cluster) EXPECT_TRUE(std::binary_search(handle.begin(), handle.end(), i)) << i;
  EXPECT_LT(IoU(paper.segment, door), 0.1);
  EXPECT_TRUE(paper.fragments.empty());
  // Set aside, the rest splits into door and wall.
  const ObjectMotionResult r = SegmentObject(InputOf(s));
  EXPECT_EQ(r.fragments, paper.cluster);
  for (int i : r.cluster) EXPECT_TRUE(std::binary_search(door.begin(), door.end(), i)) << i;
  std::vector<int> found, extra;
  std::set_intersection(r.segment.begin(), r.segment.end(), door.begin(), door.end(), std::back_inserter(found));
  std::set_difference(r.segment.begin(), r.segment.end(), s.moving.begin(), s.moving.end(), std::back_inserter(extra));
  EXPECT_GE(found.size(), 0.95 * door.size());
  // Static points join only near the hinge, where a 10 degree turn moves them little: 1 cm /
  // sin(10 deg) = 5.8 cm for the inlier threshold, a little more with the closer-to-motion
  // rule and 1 mm of noise.
  for (int i : extra) {
    const Eigen::Vector3f p = s.traj.at(0, i);
    EXPECT_LT(std::hypot(p.x() + 0.15f, p.z() - 1.19f), 0.08f) << "point " << i;
  }
  ExpectPoses(s, r, 0.5, 0.002);
  // A small object on a still scene is not a fragment: nothing else moves.
  const Scene drawer = MakeScene(Drawer, 0.0f, 1);
  ObjectMotionOptions large;
  large.min_cluster_fraction = 0.5;
  large.neighbourhood_radius = 0.3;  // the drawer a quarter of it
  const ObjectMotionResult d = SegmentObject(InputOf(drawer), large);
  EXPECT_TRUE(d.fragments.empty());
  EXPECT_EQ(d.segment, drawer.moving);
  // (It is small enough to be tested: without the motion tests the still cabinet replaces it.)
  large.fragment_motion_ratio = 0;
  large.min_motion = 0;
  EXPECT_FALSE(SegmentObject(InputOf(drawer), large).fragments.empty());
}

// A flat rectangle for the ray caster below: centre, two half-axes (their cross product is the
// normal).
struct Rect {
  Eigen::Vector3f c, a, b;
  Eigen::Vector3f normal() const { return a.cross(b).normalized(); }
};

// Depth along pixel rays of the nearest rectangle, 0 where none.
DepthImage CastRects(const Camera& cam, const std::vector<Rect>& rects) {
  DepthImage d(cam.width, cam.height, 0.0f);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3f ray((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.f);
      float best = 0;
      for (const Rect& r : rects) {
        const Eigen::Vector3f n = r.normal();
        const float nr = n.dot(ray);
        if (std::abs(nr) < 1e-6f) continue;
        const float t = n.dot(r.c) / nr;  // ray.z = 1: t is the depth
        const Eigen::Vector3f q = t * ray - r.c;
        if (t <= 0 || std::abs(q.dot(r.a)) > r.a.squaredNorm() || std::abs(q.dot(r.b)) > r.b.squaredNorm()) continue;
        if (best == 0 || t < best) best = t;
      }
      *d.at(u, v) = best;
    }
  return d;
}

TEST(ObjectMotion, FrameEvidenceSeesSurfacesAtAGrazingAngle) {
  // An object slides 8 cm sideways in front of a far wall: a frontal panel, tracked, and a
  // panel seen nearly edge-on (turned 70 degrees, 2.7 cm of depth per pixel), whose trajectories
  // the tracker lost (they stayed put). With the points' normals the frames' depth answers for
  // the edge-on panel too; with depth alone its pixels never agree with their neighbours.
  const Camera cam = DrawerCamera();  // 1 px = 1 cm at 1.2 m
  const float turn = 70.f * static_cast<float>(M_PI) / 180.f;
  const Rect front{{-0.12f, 0, 1.2f}, {0.08f, 0, 0}, {0, 0.1f, 0}};
  const Rect edge_on{{0.15f, 0, 1.3f}, {0.2f * std::cos(turn), 0, 0.2f * std::sin(turn)}, {0, 0.1f, 0}};
  const Rect wall{{0, 0, 2.0f}, {1.5f, 0, 0}, {0, 1.5f, 0}};
  const int frames = 20, onset = 4, offset = 16;
  auto shift = [&](int t) {
    return Eigen::Vector3f(-0.08f * std::clamp((t - onset) / float(offset - onset), 0.f, 1.f), 0, 0);
  };
  // Model points: the three surfaces sampled on a 1 cm grid (the visible side), plus a hand patch.
  std::vector<Eigen::Vector3f> p0, n0;
  std::vector<int> kind;  // 0 wall, 1 front, 2 edge-on, 3 hand
  auto sample = [&](const Rect& r, int k, float step) {
    const int na = static_cast<int>(2 * r.a.norm() / step), nb = static_cast<int>(2 * r.b.norm() / step);
    for (int i = 0; i <= na; ++i)
      for (int j = 0; j <= nb; ++j) {
        p0.push_back(r.c + r.a * (-1.f + 2.f * i / na) + r.b * (-1.f + 2.f * j / nb));
        n0.push_back(r.normal().z() < 0 ? r.normal() : Eigen::Vector3f(-r.normal()));
        kind.push_back(k);
      }
  };
  sample(front, 1, 0.01f);
  sample(edge_on, 2, 0.01f);
  const DepthImage at_onset = CastRects(cam, {front, edge_on, wall});
  for (int v = 0; v < cam.height; v += 2)  // the wall where it is seen at onset
    for (int u = 0; u < cam.width; u += 2)
      if (std::abs(*at_onset.at(u, v) - 2.0f) < 1e-3f) {
        p0.push_back(cam.BackProject(u, v, 2.0f));
        n0.emplace_back(0, 0, -1);
        kind.push_back(0);
      }
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 3; ++x) {
      p0.emplace_back(-0.13f + 0.01f * x, -0.01f + 0.01f * y, 1.18f);
      n0.emplace_back(0, 0, -1);
      kind.push_back(3);
    }
  const int n = static_cast<int>(p0.size());
  PointTrajectories traj(frames, n);
  std::vector<uint8_t> is_actor(n, 0);
  for (int t = 0; t < frames; ++t)
    for (int i = 0; i < n; ++i) {
      const bool follows = kind[i] == 1 || (kind[i] == 3 && t >= onset);
      traj.at(t, i) = follows ? Eigen::Vector3f(p0[i] + shift(t)) : p0[i];  // edge-on: lost, stays
      if (kind[i] == 3) is_actor[i] = 1;
    }
  ObjectMotionInput in;
  in.trajectories = &traj;
  in.is_actor = &is_actor;
  in.onset = onset;
  in.offset = offset;
  in.contact_point = Eigen::Vector3f(-0.12f, 0, 1.19f);
  in.camera = &cam;
  in.depth = [&](int t) {
    Rect f = front, e = edge_on;
    f.c += shift(t);
    e.c += shift(t);
    return CastRects(cam, {f, e, wall});
  };
  ObjectMotionOptions o;
  o.neighbourhood_radius = 0.35;
  o.closer_to_motion_ratio = 0;
  auto count = [&](const ObjectMotionResult& r, int k) {
    int c = 0;
    for (int i : r.segment) c += kind[i] == k;
    return c;
  };
  int edge_on_points = 0;
  for (int k : kind) edge_on_points += k == 2;
  const ObjectMotionResult depth_only = SegmentObject(in, o);
  const std::vector<Eigen::Vector3f> normals = n0;
  in.normals = &normals;
  const ObjectMotionResult with_normals = SegmentObject(in, o);
  std::printf("edge-on panel points in the segment: %d with depth alone, %d with normals (of %d); wall %d / %d\n",
              count(depth_only, 2), count(with_normals, 2), edge_on_points, count(depth_only, 0), count(with_normals, 0));
  EXPECT_EQ(count(depth_only, 1), count(with_normals, 1));
  EXPECT_LT(count(depth_only, 2), edge_on_points / 4);
  // Not all: where the panel's moved place was already panel at onset, the frames say nothing.
  EXPECT_GT(count(with_normals, 2), edge_on_points / 2);
  EXPECT_EQ(count(with_normals, 0), 0);
  // Normals that do not match the trajectories are an error, not a silent fallback.
  const std::vector<Eigen::Vector3f> too_few(normals.begin(), normals.end() - 1);
  in.normals = &too_few;
  EXPECT_THROW(SegmentObject(in, o), std::invalid_argument);
}

// The hand is lost ten frames before it lets go (contact "ends" at 15 while the drawer slides
// on to 25): ExtendObjectMotion poses the frames after the contact's end from the segment.
TEST(ObjectMotion, ExtendedFramesArePosedFromTheSegment) {
  Scene s = MakeScene(Drawer, 0.0f, 6);
  ObjectMotionInput in = InputOf(s);
  in.offset = 15;
  ObjectMotionResult r = SegmentObject(in);
  ASSERT_EQ(r.segment, s.moving);
  ExtendObjectMotion(s.traj, s.onset, s.offset, ObjectMotionOptions{}, 11, &r);
  ASSERT_EQ(r.residual_rms.size(), r.motion.size());
  EXPECT_EQ(r.extended_frames, s.offset - 15);
  ExpectPoses(s, r, 1e-3, 1e-5);
  EXPECT_THROW(ExtendObjectMotion(s.traj, s.onset, s.traj.frames, ObjectMotionOptions{}, 11, &r), std::invalid_argument);
}

TEST(ObjectMotion, ConsistentInliersRule) {
  const std::vector<std::vector<uint8_t>> table = {{1, 1, 0, 1}, {1, 0, 0, 1}, {1, 1, 0, 0}};
  EXPECT_EQ(ConsistentInliers(table, 1.0), (std::vector<int>{0}));
  EXPECT_EQ(ConsistentInliers(table, 0.6), (std::vector<int>{0, 1, 3}));
}

TEST(ObjectMotion, SameResultOnAnyThreadCount) {
  const Scene s = MakeScene(Door, 0.002f, 4);
  ObjectMotionOptions o;
  o.max_cluster_points = 400;  // subsampled: the seed matters
  omp_set_num_threads(1);
  const ObjectMotionResult a = SegmentObject(InputOf(s), o);
  omp_set_num_threads(2);
  const ObjectMotionResult b = SegmentObject(InputOf(s), o);
  omp_set_num_threads(omp_get_num_procs());
  EXPECT_EQ(a.neighbourhood, b.neighbourhood);
  EXPECT_EQ(a.segment, b.segment);
  for (size_t f = 0; f < a.motion.size(); ++f) EXPECT_TRUE(a.motion[f].matrix() == b.motion[f].matrix());
}

TEST(ObjectMotion, RefitMatchesOrImprovesRansacPoses) {
  const Scene s = MakeScene(Door, 0.002f, 5);
  ObjectMotionOptions o;
  o.refit_poses = false;
  const ObjectMotionResult plain = SegmentObject(InputOf(s), o);
  o.refit_poses = true;
  const ObjectMotionResult refit = SegmentObject(InputOf(s), o);
  double e_plain = 0, e_refit = 0;
  const Eigen::Isometry3d T_on = s.truth[s.onset];
  for (int t = s.onset; t <= s.offset; ++t) {
    const Eigen::Isometry3d truth = s.truth[t] * T_on.inverse();
    e_plain += RotationErrorDeg(plain.motion[t - s.onset], truth);
    e_refit += RotationErrorDeg(refit.motion[t - s.onset], truth);
  }
  EXPECT_LE(e_refit, e_plain * 1.05);
}

TEST(ObjectMotion, PrincipalAxesAreARightHandedRotation) {
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 10; ++j) pts.push_back({0.01f * j, 0.01f * i, 1.0f + 0.001f * ((i + j) % 2)});
  const Eigen::Matrix3d R = PrincipalAxes(pts, Eigen::Vector3d::Zero());
  EXPECT_TRUE((R.transpose() * R).isIdentity(1e-9));
  EXPECT_NEAR(R.determinant(), 1.0, 1e-9);
  EXPECT_GT(R.col(0).y(), 0.99);   // longest extent along y, positive
  EXPECT_LT(R.col(2).z(), -0.99);  // towards the camera at the origin
}

}  // namespace
}  // namespace cmx
