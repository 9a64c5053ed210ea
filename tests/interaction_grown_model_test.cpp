// The interaction analysis of a model that grew (GainedPoints): gained points are the actor by
// their anchors, and count for contact only from the frame they were first seen.
#include <gtest/gtest.h>

#include "interaction/interaction_analysis.h"

namespace cmx {
namespace {

constexpr int kFrames = 30;
constexpr int kTouch = 20;  // the hand reaches the table

// A table (20 x 20 points, 1 cm apart, z = 1) and a hand (8 x 8 points, 1 cm apart) starting
// 21 cm in front of it and coming 1 cm closer per frame until it touches at frame kTouch; then
// four gained points: two on the hand (anchored to hand points) and two on the table, one of
// them carried back along the hand's path (as a point seen first under a moving hand would be).
struct Scene {
  PointCloud model;
  PointTrajectories traj;
  GainedPoints gained;
  int table = 400, hand = 64;
};

Scene MakeScene() {
  Scene s;
  const int n0 = s.table + s.hand, n = n0 + 4;
  s.traj = PointTrajectories(kFrames, n);
  auto hand_z = [](int t) { return 1.0f - 0.01f * std::max(1, kTouch - t) - 0.002f; };
  for (int t = 0; t < kFrames; ++t) {
    for (int i = 0; i < s.table; ++i) s.traj.at(t, i) = Eigen::Vector3f(0.01f * (i % 20), 0.01f * (i / 20), 1.0f);
    for (int k = 0; k < s.hand; ++k)
      s.traj.at(t, s.table + k) = Eigen::Vector3f(0.05f + 0.01f * (k % 8), 0.05f + 0.01f * (k / 8), hand_z(t));
    s.traj.at(t, n0) = s.traj.at(t, s.table + 9) + Eigen::Vector3f(0.005f, 0, -0.005f);   // hand, seen at 5
    s.traj.at(t, n0 + 1) = s.traj.at(t, s.table + 10) + Eigen::Vector3f(0.005f, 0, -0.005f);
    s.traj.at(t, n0 + 2) = Eigen::Vector3f(0.3f, 0.3f, 1.0f);                               // table, seen at 5
    // table, seen at 25 far from the hand; its carried-back rows ride 5 mm from it
    s.traj.at(t, n0 + 3) = t < 25 ? Eigen::Vector3f(0.055f, 0.055f, hand_z(t) + 0.005f) : Eigen::Vector3f(0.25f, 0.3f, 1.0f);
  }
  for (int i = 0; i < n; ++i) {
    s.model.points.push_back(s.traj.at(0, i));
    s.model.normals.emplace_back(0, 0, -1);
    s.model.colors.emplace_back(0.5f, 0.5f, 0.5f);
    s.model.pixels.emplace_back(i % 64, i / 64);
  }
  s.gained.first_rows.assign(n0, 0);
  s.gained.first_rows.insert(s.gained.first_rows.end(), {5, 5, 5, 25});
  const std::array<int, 6> on_hand = {s.table + 9, s.table + 10, s.table + 1, s.table + 2, s.table + 17, s.table + 18};
  const std::array<int, 6> on_table = {0, 1, 2, 20, 21, 22};
  s.gained.anchors = {on_hand, on_hand, on_table, on_table};
  return s;
}

InteractionOptions Options() {
  InteractionOptions o;
  o.actor.rule = "motion";
  o.actor.min_component_points = 10;
  return o;
}

TEST(GrownModelAnalysis, GainedPointsAreTheActorByTheirAnchors) {
  const Scene s = MakeScene();
  const InteractionAnalysis a =
      AnalyzeTrajectories(s.model, s.traj, 64, 64, Options(), nullptr, {}, {}, nullptr, &s.gained);
  const int n0 = s.table + s.hand;
  ASSERT_EQ(a.actor.is_actor.size(), s.model.size());
  EXPECT_EQ(a.actor.is_actor[s.table], 1);
  EXPECT_EQ(a.actor.is_actor[0], 0);
  EXPECT_EQ(a.actor.is_actor[n0], 1);
  EXPECT_EQ(a.actor.is_actor[n0 + 1], 1);
  EXPECT_EQ(a.actor.is_actor[n0 + 2], 0);
  EXPECT_EQ(a.actor.is_actor[n0 + 3], 0);
  EXPECT_EQ(a.labels[n0], 1);
}

TEST(GrownModelAnalysis, CarriedBackRowsAreNoContact) {
  const Scene s = MakeScene();
  const InteractionAnalysis grown =
      AnalyzeTrajectories(s.model, s.traj, 64, 64, Options(), nullptr, {}, {}, nullptr, &s.gained);
  // The table point seen at 25 (background by its anchors) rode 5 mm from the hand before:
  // counted from frame 0, the contact would start at once.
  ASSERT_FALSE(grown.contact.interactions.empty());
  EXPECT_GT(grown.contact.distance[3], 0.1f);  // the hand to the table, not to that point
  EXPECT_GE(grown.contact.interactions[0].onset, kTouch - 3);
}

}  // namespace
}  // namespace cmx
