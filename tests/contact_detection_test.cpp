// Contact intervals from scripted distance curves (exact onsets/offsets, flicker ignored),
// distances / contact points from constructed trajectories, and the contact held on a posed object.
#include <gtest/gtest.h>
#include <algorithm>
#include <cmath>
#include <limits>

#include "contact/contact_detection.h"

namespace cmx {
namespace {

using Intervals = std::vector<std::pair<int, int>>;

ContactOptions Thresholds() {
  ContactOptions o;
  o.enter_threshold = 0.01;
  o.exit_threshold = 0.015;
  o.min_frames = 3;
  o.max_gap_frames = 1;
  return o;
}

TEST(ContactIntervals, ExactOnsetAndOffset) {
  // far (0.1) until frame 9, below enter from 10 to 19, far again after.
  std::vector<float> d(30, 0.1f);
  for (int t = 10; t <= 19; ++t) d[t] = 0.004f;
  EXPECT_EQ(ContactIntervals(d, Thresholds()), (Intervals{{10, 19}}));
}

TEST(ContactIntervals, OneFrameDipIsNotAContact) {
  std::vector<float> d(30, 0.1f);
  d[5] = 0.001f;  // one-frame flicker into contact
  for (int t = 12; t <= 20; ++t) d[t] = 0.003f;
  EXPECT_EQ(ContactIntervals(d, Thresholds()), (Intervals{{12, 20}}));
}

TEST(ContactIntervals, OneFrameDropoutDoesNotSplitAContact) {
  std::vector<float> d(30, 0.1f);
  for (int t = 8; t <= 22; ++t) d[t] = 0.003f;
  d[15] = 0.05f;  // one-frame loss of contact (tracking noise)
  EXPECT_EQ(ContactIntervals(d, Thresholds()), (Intervals{{8, 22}}));
  // A real release (a gap of several frames) does split it.
  d[14] = d[16] = 0.05f;
  EXPECT_EQ(ContactIntervals(d, Thresholds()), (Intervals{{8, 13}, {17, 22}}));
}

TEST(ContactIntervals, HysteresisKeepsContactBetweenThresholds) {
  std::vector<float> d(30, 0.1f);
  for (int t = 5; t <= 9; ++t) d[t] = 0.005f;
  for (int t = 10; t <= 14; ++t) d[t] = 0.012f;  // above enter, below exit: still in contact
  d[15] = 0.02f;
  // 0.012 alone (never below enter) never starts a contact.
  for (int t = 20; t <= 28; ++t) d[t] = 0.012f;
  EXPECT_EQ(ContactIntervals(d, Thresholds()), (Intervals{{5, 14}}));
}

TEST(ContactIntervals, SeveralInteractionsAndEdges) {
  std::vector<float> d(40, 0.1f);
  for (int t = 0; t <= 4; ++t) d[t] = 0.002f;   // in contact from the first frame
  for (int t = 15; t <= 20; ++t) d[t] = 0.002f;
  for (int t = 35; t <= 39; ++t) d[t] = 0.002f;  // until the last frame
  EXPECT_EQ(ContactIntervals(d, Thresholds()), (Intervals{{0, 4}, {15, 20}, {35, 39}}));
  ContactOptions o = Thresholds();
  o.min_frames = 6;  // the short ones go
  EXPECT_EQ(ContactIntervals(d, o), (Intervals{{15, 20}}));
}

// A hand's tracked distance: an approach at 5 mm a frame that crosses the generous enter
// threshold before it arrives, a hold at 16-18 mm (the back of the hand), a retreat.
std::vector<float> ApproachHoldRetreat() {
  std::vector<float> d(40, 0.1f);
  for (int t = 0; t <= 10; ++t) d[t] = 0.066f - 0.005f * t;   // frame 10: 16 mm, first held
  for (int t = 11; t <= 25; ++t) d[t] = (t % 2) ? 0.018f : 0.016f;
  for (int t = 26; t <= 39; ++t) d[t] = 0.018f + 0.005f * (t - 25);  // frame 26: 23 mm
  return d;
}

TEST(ContactIntervals, EndsRefinedToTheDistanceHeldInContact) {
  ContactOptions o;  // defaults: enter 3 cm, exit 3.5 cm, hold margin 6 mm
  const std::vector<float> d = ApproachHoldRetreat();
  // The hysteresis alone: from the first frame under 30 mm (8: 26 mm) to the last under 35 (28).
  o.refine_ends = false;
  EXPECT_EQ(ContactIntervals(d, o), (Intervals{{8, 28}}));
  // Refined: within 6 mm of the median held distance (18 mm): frames 9 (21 mm) to 26 (23 mm).
  o.refine_ends = true;
  EXPECT_EQ(ContactIntervals(d, o), (Intervals{{9, 26}}));
  o.hold_margin = 0.002;  // only the hold itself
  EXPECT_EQ(ContactIntervals(d, o), (Intervals{{10, 25}}));
}

TEST(ContactIntervals, RefinedOffsetHoldsWhileTheTrackedHandDriftsNotWhenItDeparts) {
  // Held at 16-18 mm (11..25), the tracked hand drifts 1 mm a frame (26..35) to 28-29 mm and
  // holds there (36..45), below the exit threshold, then departs 10 mm a frame (46: 39 mm).
  std::vector<float> d = ApproachHoldRetreat();
  d.resize(50);
  for (int t = 26; t <= 35; ++t) d[t] = 0.018f + 0.001f * (t - 25);
  for (int t = 36; t <= 45; ++t) d[t] = (t % 2) ? 0.029f : 0.028f;
  for (int t = 46; t < 50; ++t) d[t] = 0.029f + 0.01f * (t - 45);
  ContactOptions o;
  // Within 6 mm of the whole interval's median (21 mm): frames 8 (26 mm) to 34 (27 mm).
  o.offset_to_release = false;
  EXPECT_EQ(ContactIntervals(d, o), (Intervals{{8, 34}}));
  // On until the departure.
  o.offset_to_release = true;
  EXPECT_EQ(ContactIntervals(d, o), (Intervals{{8, 45}}));
  // A release at 5 mm a frame still ends it where the refinement did.
  EXPECT_EQ(ContactIntervals(ApproachHoldRetreat(), o), (Intervals{{9, 26}}));
}

TEST(ContactIntervals, RefinedOffsetEndsTheHoldItFollows) {
  // The grasp closes during the interaction: held at 16 mm (10..39), then at 3 mm (40..64), then
  // the hand departs slowly, 9 mm and then 3 mm a frame (65: 12 mm ... 72: 33 mm, 73: 36 mm).
  std::vector<float> d(80, 0.1f);
  for (int t = 0; t <= 9; ++t) d[t] = 0.061f - 0.005f * t;
  for (int t = 10; t <= 39; ++t) d[t] = 0.016f;
  for (int t = 40; t <= 64; ++t) d[t] = 0.003f;
  for (int t = 65; t <= 73; ++t) d[t] = 0.012f + 0.003f * (t - 65);
  ContactOptions o;
  // Against the whole interval's median (16 mm): from 8 (21 mm), and the departure passes for a
  // hold to 68 (21 mm).
  o.offset_from_second_half = false;
  EXPECT_EQ(ContactIntervals(d, o), (Intervals{{8, 68}}));
  // Against the second half's (3 mm) it ends with the hold.
  o.offset_from_second_half = true;
  EXPECT_EQ(ContactIntervals(d, o), (Intervals{{8, 64}}));
}

TEST(ContactIntervals, RefinedEndsIgnoreFramesWithoutDistance) {
  ContactOptions o;
  std::vector<float> d = ApproachHoldRetreat();
  d[9] = std::numeric_limits<float>::quiet_NaN();  // a frame the tracker could not measure
  d[26] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(ContactIntervals(d, o), (Intervals{{10, 25}}));
}

TEST(ContactIntervals, RejectsBadOptions) {
  ContactOptions o = Thresholds();
  o.exit_threshold = 0.005;  // below enter
  EXPECT_THROW(ContactIntervals({0.1f}, o), std::invalid_argument);
  o = Thresholds();
  o.hold_margin = 0;
  EXPECT_THROW(ContactIntervals({0.1f}, o), std::invalid_argument);
}

// An "actor" point moving along x towards a static background row of points at x = 0.
TEST(DetectContacts, DistancesAndContactPointFromTrajectories) {
  const int frames = 20;
  PointTrajectories traj(frames, 4);
  std::vector<uint8_t> is_actor = {0, 0, 0, 1};
  for (int t = 0; t < frames; ++t) {
    traj.at(t, 0) = Eigen::Vector3f(0, -0.01f, 1);
    traj.at(t, 1) = Eigen::Vector3f(0, 0, 1);
    traj.at(t, 2) = Eigen::Vector3f(0, 0.5f, 1);
    // 0.052 m away at t = 0, 5 mm closer each frame until 2 mm at t = 10, then back.
    const float x = 0.005f * std::abs(10 - t) + 0.002f;
    traj.at(t, 3) = Eigen::Vector3f(x, 0, 1);
  }
  ContactOptions o = Thresholds();
  o.point = "closest_pair";
  const ContactResult r = DetectContacts({&traj, &is_actor}, o);
  ASSERT_EQ(r.distance.size(), static_cast<size_t>(frames));
  EXPECT_NEAR(r.distance[0], 0.052f, 1e-6);
  EXPECT_NEAR(r.distance[10], 0.002f, 1e-6);
  EXPECT_EQ(r.closest_actor[10], 3);
  EXPECT_EQ(r.closest_background[10], 1);
  // d = 0.007 at t = 9 (< enter 0.01: onset), 0.012 at t = 12 (< exit 0.015: still in contact),
  // 0.017 at t = 13 (> exit: out). The hysteresis makes the interval asymmetric.
  ASSERT_EQ(r.interactions.size(), 1u);
  EXPECT_EQ(r.interactions[0].onset, 9);
  EXPECT_EQ(r.interactions[0].offset, 12);
  ASSERT_EQ(r.interactions[0].points.size(), 4u);
  EXPECT_TRUE(r.interactions[0].points[1].isApprox(Eigen::Vector3f(0.001f, 0, 1), 1e-6f));
  // Centroid: the two background points within the band above the closest distance at frame 10.
  o.point = "centroid";
  o.point_band = 0.015;
  const ContactResult c = DetectContacts({&traj, &is_actor}, o);
  EXPECT_TRUE(c.point[10].isApprox(Eigen::Vector3f(0, -0.005f, 1), 1e-6f));
}

// A model that grew: a background point first seen at frame 15 sits on the actor's path from
// frame 0 (its carried-back rows); before frame 15 it is no evidence of contact.
TEST(DetectContacts, APointCountsFromTheFrameItWasFirstSeen) {
  const int frames = 20;
  PointTrajectories traj(frames, 3);
  const std::vector<uint8_t> is_actor = {0, 1, 0};
  for (int t = 0; t < frames; ++t) {
    traj.at(t, 0) = Eigen::Vector3f(0, 0.5f, 1);
    traj.at(t, 1) = Eigen::Vector3f(0, 0, 1);
    traj.at(t, 2) = Eigen::Vector3f(0.004f, 0, 1);
  }
  ContactOptions o = Thresholds();
  const ContactResult all = DetectContacts({&traj, &is_actor}, o);
  ASSERT_EQ(all.interactions.size(), 1u);
  EXPECT_EQ(all.interactions[0].onset, 0);
  const std::vector<int> first_rows = {0, 0, 15};
  const ContactResult seen = DetectContacts({&traj, &is_actor, &first_rows}, o);
  EXPECT_NEAR(seen.distance[14], 0.5f, 1e-6);
  EXPECT_NEAR(seen.distance[15], 0.004f, 1e-6);
  ASSERT_EQ(seen.interactions.size(), 1u);
  EXPECT_EQ(seen.interactions[0].onset, 15);
  // An actor not seen yet: no distance (far).
  const std::vector<int> actor_later = {0, 10, 15};
  const ContactResult later = DetectContacts({&traj, &is_actor, &actor_later}, o);
  EXPECT_TRUE(std::isinf(later.distance[9]));
  EXPECT_NEAR(later.distance[10], 0.5f, 1e-6);
}

TEST(DetectContacts, NoActorIsAnError) {
  PointTrajectories traj(3, 2);
  std::vector<uint8_t> none = {0, 0};
  EXPECT_THROW(DetectContacts({&traj, &none}), std::invalid_argument);
}

// A hand of 16 points (a 4 x 4 grid, 1 cm apart) comes to 20 mm of a background row, holds
// from frame 8 to 25 and leaves at 4 cm per frame; one of its points, touching the row's side
// of the grid, stays behind where it held (as the tracker left a point on a drawer's handle).
TEST(DetectContacts, AnActorPointLeftBehindDoesNotHoldTheContact) {
  const int frames = 40, background = 21, release = 25;
  PointTrajectories traj(frames, background + 17);
  std::vector<uint8_t> is_actor(traj.points, 1);
  for (int t = 0; t < frames; ++t) {
    for (int i = 0; i < background; ++i) traj.at(t, i) = Eigen::Vector3f(0, 0.01f * (i - 10), 1);
    const float x = t <= release ? std::max(0.02f, 0.1f - 0.01f * t) : 0.02f + 0.04f * (t - release);
    for (int k = 0; k < 16; ++k)
      traj.at(t, background + k) = Eigen::Vector3f(x + 0.01f * (k % 4), 0.01f * (k / 4) - 0.015f, 1);
    traj.at(t, background + 16) = Eigen::Vector3f(t <= release ? x : 0.02f, 0.005f, 1.005f);
  }
  for (int i = 0; i < background; ++i) is_actor[i] = 0;
  ContactOptions o;  // the defaults: 30 / 35 mm, refined ends, at least 2 points per component
  const ContactResult r = DetectContacts({&traj, &is_actor}, o);
  ASSERT_EQ(r.interactions.size(), 1u);
  EXPECT_EQ(r.interactions[0].onset, 8);
  EXPECT_EQ(r.interactions[0].offset, release);
  EXPECT_EQ(r.actor_points_left_out[release], 0);
  EXPECT_EQ(r.actor_points_left_out[release + 1], 1);  // 4 cm from the grid: alone
  EXPECT_GT(r.distance[release + 1], 0.05f);
  // Counting every actor point (the paper's minimum distance), the point left behind holds it.
  o.min_actor_component = 1;
  const ContactResult all = DetectContacts({&traj, &is_actor}, o);
  ASSERT_EQ(all.interactions.size(), 1u);
  EXPECT_EQ(all.interactions[0].offset, frames - 1);
  EXPECT_EQ(all.actor_points_left_out[release + 1], 0);
  EXPECT_NEAR(all.distance[release + 1], std::sqrt(0.02f * 0.02f + 2 * 0.005f * 0.005f), 1e-6);  // the point left behind
}

// A 3-point object slides 5 mm per frame along x (its poses, relative to onset 5) while its own
// trajectories are lost: they stay where they were at onset. The actor holds on to it `hold`
// metres from its first point until frame `release`, then leaves along y at 20 mm per frame.
struct PosedScene {
  static constexpr int kFrames = 30, kOnset = 5;
  PointTrajectories traj{kFrames, 4};
  std::vector<int> actor = {3}, segment = {0, 1, 2};
  std::vector<Eigen::Isometry3d> motion;  // frames kOnset..kFrames-1
  PosedScene(float hold, int release) {
    const Eigen::Vector3f object[3] = {{0, 0, 1}, {0.02f, 0, 1}, {0, 0.02f, 1}};
    for (int t = 0; t < kFrames; ++t) {
      const float slide = 0.005f * std::max(0, t - kOnset);
      for (int i = 0; i < 3; ++i) traj.at(t, i) = object[i];  // lost: never moves
      const float away = 0.02f * std::max(0, t - release);
      traj.at(t, 3) = object[0] + Eigen::Vector3f(slide, -hold - away, 0);
      if (t >= kOnset) {
        Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
        T.translation() = Eigen::Vector3d(slide, 0, 0);
        motion.push_back(T);
      }
    }
  }
};

TEST(HoldContactOnPosedObject, LastsWhileTheActorStaysOnThePosedObject) {
  PosedScene s(0.008f, 20);
  // The trajectories' contact ended at frame 10 (the lost object points fell behind the hand).
  ContactOptions o = Thresholds();
  o.point = "closest_pair";
  const PosedContact r = HoldContactOnPosedObject(s.traj, s.actor, s.segment, PosedScene::kOnset, 10,
                                                  PosedScene::kFrames - 1, s.motion, o);
  ASSERT_EQ(r.distance.size(), static_cast<size_t>(PosedScene::kFrames - PosedScene::kOnset));
  EXPECT_NEAR(r.distance[0], 0.008f, 1e-6);
  EXPECT_NEAR(r.distance[20 - PosedScene::kOnset], 0.008f, 1e-6);  // held on the posed object
  EXPECT_EQ(r.offset, 20);                                          // 21: 28 mm away
  ASSERT_EQ(r.points.size(), 10u);                                  // frames 11..20
  // Frame 15: the object's first point at x = 0.05, the actor 8 mm below it.
  EXPECT_TRUE(r.points[15 - 11].isApprox(Eigen::Vector3f(0.05f, -0.004f, 1), 1e-5f));
  // Centroid: the posed points within the band above the closest distance, 8 mm. A 14 mm band
  // takes the first two (8 and 21.5 mm away), not the third (28 mm).
  o.point = "centroid";
  o.point_band = 0.014;
  const PosedContact c = HoldContactOnPosedObject(s.traj, s.actor, s.segment, PosedScene::kOnset, 10,
                                                  PosedScene::kFrames - 1, s.motion, o);
  ASSERT_EQ(c.points.size(), 10u);
  EXPECT_TRUE(c.points[15 - 11].isApprox(Eigen::Vector3f(0.06f, 0, 1), 1e-5f));
}

TEST(HoldContactOnPosedObject, NeverShortensNorPassesTheLastFrame) {
  PosedScene held(0.008f, 100);  // never released
  EXPECT_EQ(HoldContactOnPosedObject(held.traj, held.actor, held.segment, PosedScene::kOnset, 10, 24,
                                     std::vector<Eigen::Isometry3d>(held.motion.begin(), held.motion.begin() + 20),
                                     Thresholds()).offset, 24);
  PosedScene gone(0.008f, 9);  // released before the given offset 12: the interval stays
  EXPECT_EQ(HoldContactOnPosedObject(gone.traj, gone.actor, gone.segment, PosedScene::kOnset, 12,
                                     PosedScene::kFrames - 1, gone.motion, Thresholds()).offset, 12);
}

TEST(HoldContactOnPosedObject, HeldDistanceBoundsTheExtension) {
  // Held at 4 mm over the interval 5..10, then at 12 mm from frame 11 (within the exit
  // threshold, 15 mm, but 8 mm above the held distance and the frames' before).
  PosedScene s(0.004f, 100);
  for (int t = 11; t < PosedScene::kFrames; ++t) s.traj.at(t, 3).y() = -0.012f;
  ContactOptions o = Thresholds();
  o.hold_margin = 0.006;
  EXPECT_EQ(HoldContactOnPosedObject(s.traj, s.actor, s.segment, PosedScene::kOnset, 10, PosedScene::kFrames - 1,
                                     s.motion, o).offset, 10);
  o.refine_ends = false;  // the exit threshold alone
  EXPECT_EQ(HoldContactOnPosedObject(s.traj, s.actor, s.segment, PosedScene::kOnset, 10, PosedScene::kFrames - 1,
                                     s.motion, o).offset, PosedScene::kFrames - 1);
  // A single frame above the limit is a gap (max_gap_frames 1), two end the contact.
  PosedScene g(0.008f, 100);
  g.traj.at(15, 3).y() = -0.05f;
  EXPECT_EQ(HoldContactOnPosedObject(g.traj, g.actor, g.segment, PosedScene::kOnset, 10, PosedScene::kFrames - 1,
                                     g.motion, Thresholds()).offset, PosedScene::kFrames - 1);
  g.traj.at(16, 3).y() = -0.05f;
  EXPECT_EQ(HoldContactOnPosedObject(g.traj, g.actor, g.segment, PosedScene::kOnset, 10, PosedScene::kFrames - 1,
                                     g.motion, Thresholds()).offset, 14);
}

TEST(HoldContactOnPosedObject, AGraspCreepingIsHeldADepartureIsNot) {
  // Held at 4 mm to frame 10, then the measured distance creeps 1.3 mm per frame (a pose error
  // growing at the grasp, as the pitcher's spin in its put-down) to 14.4 mm at frame 18, still
  // within the exit threshold (15 mm); at 19 the actor leaves at 20 mm per frame.
  PosedScene s(0.004f, 18);
  for (int t = 11; t < PosedScene::kFrames; ++t) s.traj.at(t, 3).y() -= 0.0013f * std::min(t - 10, 8);
  ContactOptions o = Thresholds();
  o.hold_margin = 0.006;
  const PosedContact r = HoldContactOnPosedObject(s.traj, s.actor, s.segment, PosedScene::kOnset, 10,
                                                  PosedScene::kFrames - 1, s.motion, o);
  EXPECT_NEAR(r.distance[18 - PosedScene::kOnset], 0.0144f, 1e-5);
  EXPECT_EQ(r.offset, 18);  // never more than 6 mm above the distance of the 3 frames before
  // Bounded by the held distance alone, it ends where the creep passes 4 + 6 mm (frame 15 at
  // 10.5 mm is a gap, 16 ends it).
  o.release_window_frames = 0;
  EXPECT_EQ(HoldContactOnPosedObject(s.traj, s.actor, s.segment, PosedScene::kOnset, 10, PosedScene::kFrames - 1,
                                     s.motion, o).offset, 14);
  // A window too long to tell a creep from a departure: 8 frames make 10.4 mm of creep.
  o.release_window_frames = 8;
  EXPECT_EQ(HoldContactOnPosedObject(s.traj, s.actor, s.segment, PosedScene::kOnset, 10, PosedScene::kFrames - 1,
                                     s.motion, o).offset, 14);
}

TEST(HoldContactOnPosedObject, HeldBeyondTheExitThresholdIsJudgedByTheHeldDistance) {
  // The posed segment lacks the part the actor holds: it stays 25 mm from it (above the exit
  // threshold, 15 mm) from the onset to the release at frame 20, then leaves at 20 mm a frame.
  PosedScene s(0.025f, 20);
  ContactOptions o = Thresholds();
  const PosedContact r = HoldContactOnPosedObject(s.traj, s.actor, s.segment, PosedScene::kOnset, 10,
                                                  PosedScene::kFrames - 1, s.motion, o);
  EXPECT_EQ(r.offset, 20);
  o.posed_hold_beyond_exit = false;  // bounded by the exit threshold: nothing is held
  EXPECT_EQ(HoldContactOnPosedObject(s.traj, s.actor, s.segment, PosedScene::kOnset, 10, PosedScene::kFrames - 1,
                                     s.motion, o).offset, 10);
  // Held within the exit threshold the option changes nothing (the bound stays the smaller).
  PosedScene near(0.004f, 100);
  for (int t = 11; t < PosedScene::kFrames; ++t) near.traj.at(t, 3).y() = -0.012f;
  o = Thresholds();
  EXPECT_EQ(HoldContactOnPosedObject(near.traj, near.actor, near.segment, PosedScene::kOnset, 10,
                                     PosedScene::kFrames - 1, near.motion, o).offset, 10);
}

TEST(HoldContactOnPosedObject, InconsistentInputIsAnError) {
  PosedScene s(0.008f, 20);
  const int last = PosedScene::kFrames - 1;
  auto call = [&](int onset, int offset, int end, size_t poses, std::vector<int> actor, std::vector<int> segment) {
    return HoldContactOnPosedObject(s.traj, actor, segment, onset, offset, end,
                                    std::vector<Eigen::Isometry3d>(poses, Eigen::Isometry3d::Identity()), Thresholds());
  };
  EXPECT_THROW(call(5, 10, last, 3, {3}, {0}), std::invalid_argument);         // pose count
  EXPECT_THROW(call(5, 4, last, 25, {3}, {0}), std::invalid_argument);         // offset before onset
  EXPECT_THROW(call(5, 10, last + 1, 26, {3}, {0}), std::invalid_argument);    // beyond the frames
  EXPECT_THROW(call(5, 10, last, 25, {}, {0}), std::invalid_argument);         // no actor
  EXPECT_THROW(call(5, 10, last, 25, {3}, {7}), std::invalid_argument);        // no such point
  EXPECT_NO_THROW(call(5, 10, last, 25, {3}, {0}));
}

}  // namespace
}  // namespace cmx
