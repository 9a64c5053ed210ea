// AnalyzeInteraction end to end on a synthetic door, and the files it writes.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <unistd.h>

#include "core/fs.h"
#include "core/trajectory_io.h"
#include "eval/articulation_metrics.h"
#include "robot/robot.h"
#include "robot_render_scene.h"
#include "robot_test_scenes.h"

namespace cmx {
namespace {

constexpr double kDeg = M_PI / 180.0;

RobotInput DoorInput(const robot_test::Door& d, double opening, int frames) {
  RobotInput in;
  in.segment.points = d.segment.points;
  in.segment.normals = d.segment.normals;
  in.contact_point = d.contact;
  in.onset_frame = 12;
  in.offset_frame = 12 + frames - 1;
  for (int t = 0; t < frames; ++t) {
    const double s = t / (frames - 1.0), a = opening * s * s * (3 - 2 * s);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(a, d.hinge_axis).toRotationMatrix();
    T.translation() = d.hinge_point - T.linear() * d.hinge_point;
    in.motions.push_back(T);
    in.timestamps.push_back(0.4 + t / 30.0);
  }
  return in;
}

std::string TempDir() {
  const std::string dir = (std::filesystem::temp_directory_path() / ("cmx_robot_test_" + std::to_string(getpid()))).string();
  std::filesystem::create_directories(dir);
  return dir;
}

// The dense cloud is searched around the segment and around the grasp: a handle the segment
// lost (covered by the hand) is still found near the contact point, and nothing farther.
TEST(RobotExports, DenseSelectionCoversTheSegmentAndTheGrasp) {
  PointCloud dense, segment;
  auto add = [](PointCloud& c, float x) {
    c.points.emplace_back(x, 0.f, 1.f);
    c.normals.emplace_back(0.f, 0.f, -1.f);
  };
  for (int i = 0; i < 10; ++i) add(segment, 0.01f * i);          // x in [0, 0.09]
  for (int i = 0; i < 60; ++i) add(dense, 0.005f * i);           // x in [0, 0.295]
  const Eigen::Vector3d grasp(0.2, 0, 1);
  const PointCloud around_segment = SelectNear(dense, segment, 0.015);
  const PointCloud both = SelectNear(dense, segment, 0.015, grasp, 0.026);
  auto count_near_grasp = [&](const PointCloud& c) {
    int k = 0;
    for (const auto& p : c.points) k += std::abs(p.x() - 0.2f) <= 0.03f;
    return k;
  };
  EXPECT_EQ(count_near_grasp(around_segment), 0);
  EXPECT_EQ(count_near_grasp(both), 11);  // x = 0.175 .. 0.225
  EXPECT_EQ(both.size(), around_segment.size() + 11);
}

TEST(RobotExports, DoorInteractionGivesHandleHingeAndGraspTrajectory) {
  const robot_test::Door d = robot_test::MakeDoor(0.0);
  const RobotInput in = DoorInput(d, 45 * kDeg, 30);
  const RobotResult r = AnalyzeInteraction(in, RobotOptions{});
  ASSERT_TRUE(r.has_grasp) << r.grasp_error;
  EXPECT_EQ(r.grasp.rule, "plane_outliers");
  EXPECT_LT(HandlePositionError(r.grasp.cylinder.point, d.handle.center), 0.01);
  ASSERT_EQ(r.articulation.type, "revolute") << r.articulation.reason;
  EXPECT_LT(AxisAngleErrorDeg(r.articulation.axis, d.hinge_axis), 1.0);
  EXPECT_LT(AxisLineDistance(r.articulation.point, r.articulation.axis, d.hinge_point, d.hinge_axis, d.contact), 0.01);
  EXPECT_LT(RangeError(r.articulation.range_lo, r.articulation.range_hi, 0, 45 * kDeg), 2 * kDeg);
  // The grasp frame rides with the door: observed = motion * grasp pose; the model path agrees.
  ASSERT_EQ(r.grasp_observed.size(), in.motions.size());
  ASSERT_EQ(r.grasp_model.size(), in.motions.size());
  for (size_t t = 0; t < in.motions.size(); ++t) {
    const Eigen::Isometry3d expected = in.motions[t] * r.grasp.T_cam_grasp;
    EXPECT_LT((r.grasp_observed[t].pose.matrix() - expected.matrix()).norm(), 1e-9);
    EXPECT_LT((r.grasp_model[t].pose.matrix() - expected.matrix()).norm(), 1e-6);
    EXPECT_EQ(r.grasp_observed[t].timestamp, in.timestamps[t]);
  }
  // The handle swings on a circle about the hinge: its distance to the axis stays constant.
  const double radius0 = AxisLineDistance(r.articulation.point, r.articulation.axis, r.grasp_model[0].pose.translation(),
                                          r.articulation.axis, r.grasp_model[0].pose.translation());
  const double radius1 = AxisLineDistance(r.articulation.point, r.articulation.axis, r.grasp_model.back().pose.translation(),
                                          r.articulation.axis, r.grasp_model.back().pose.translation());
  EXPECT_NEAR(radius0, radius1, 1e-6);
  EXPECT_GT(radius0, 0.5);
}

TEST(RobotExports, FilesRoundTrip) {
  const robot_test::Door d = robot_test::MakeDoor(0.0);
  const RobotResult r = AnalyzeInteraction(DoorInput(d, 40 * kDeg, 25), RobotOptions{});
  const std::string dir = TempDir();
  WriteRobotOutputs(dir, std::vector<RobotResult>{r});
  // TUM trajectory of the grasp frame.
  const std::vector<StampedPose> tum = ReadTumTrajectory(dir + "/grasp_1.txt");
  ASSERT_EQ(tum.size(), r.grasp_observed.size());
  EXPECT_LT((tum.back().pose.translation() - r.grasp_observed.back().pose.translation()).norm(), 1e-5);
  EXPECT_EQ(ReadTumTrajectory(dir + "/grasp_1_model.txt").size(), r.grasp_model.size());
  // robot.json back.
  const std::vector<RobotSummary> s = ReadRobotJson(dir + "/robot.json");
  ASSERT_EQ(s.size(), 1u);
  EXPECT_TRUE(s[0].has_grasp);
  EXPECT_EQ(s[0].joint_type, "revolute");
  EXPECT_EQ(s[0].onset_frame, 12);
  EXPECT_LT((s[0].handle_center - r.grasp.cylinder.point).norm(), 1e-9);
  EXPECT_NEAR(s[0].range_hi, r.articulation.range_hi, 1e-9);
  const Json robot = ReadJsonFile(dir + "/robot.json");
  EXPECT_EQ(robot["frame"], "camera");
  EXPECT_TRUE(robot["parameters"].contains("plane_distance_threshold"));
  // Waypoints: position + unit quaternion xyzw per frame.
  const Json w = ReadJsonFile(dir + "/waypoints_1.json");
  ASSERT_EQ(w["waypoints"].size(), r.grasp_model.size());
  const Json& q = w["waypoints"][3]["orientation_xyzw"];
  ASSERT_EQ(q.size(), 4u);
  EXPECT_NEAR(Eigen::Vector4d(q[0], q[1], q[2], q[3]).norm(), 1.0, 1e-9);
  EXPECT_EQ(w["source"], "articulation_model");
  // Action graph: approach -> grasp -> move -> release -> retreat.
  const Json g = ReadJsonFile(dir + "/action_graph_1.json");
  std::vector<std::string> order;
  for (const Json& n : g["nodes"]) order.push_back(n["id"]);
  EXPECT_EQ(order, (std::vector<std::string>{"approach", "grasp", "move", "release", "retreat"}));
  EXPECT_EQ(g["nodes"][1]["primitive"]["shape"], "cylinder");
  EXPECT_EQ(g["nodes"][2]["joint"]["type"], "revolute");
  EXPECT_NEAR(g["nodes"][2]["duration"].get<double>(), 24 / 30.0, 1e-9);
  EXPECT_EQ(g["nodes"][3]["frame"], 12 + 24);
  // The pre-grasp pose stands approach_distance back from the handle.
  const Json& pre = g["nodes"][0]["target"]["position"];
  const Eigen::Vector3d pre_p(pre[0], pre[1], pre[2]);
  EXPECT_NEAR((pre_p - r.grasp.cylinder.point).norm(), RobotOptions{}.approach_distance, 1e-9);
  EXPECT_GT((pre_p - r.grasp.cylinder.point).dot(d.T_cam_door.linear().col(2)), 0.09) << "in front of the door";
  std::filesystem::remove_all(dir);
}

TEST(RobotExports, MissingHandleIsReportedNotMadeUp) {
  const robot_test::Door d = robot_test::MakeDoor(0.0, /*with_handle=*/false);
  const RobotInput in = DoorInput(d, 40 * kDeg, 25);
  const RobotResult r = AnalyzeInteraction(in, RobotOptions{});
  EXPECT_FALSE(r.has_grasp);
  EXPECT_NE(r.grasp_error.find("no handle"), std::string::npos) << r.grasp_error;
  EXPECT_EQ(r.articulation.type, "revolute");  // the motion is still analysed
  // The fallback grasp frame is the contact point, and says so.
  EXPECT_LT((r.grasp_observed.front().pose.translation() - d.contact).norm(), 1e-9);
  const Json j = RobotResultToJson(1, r);
  EXPECT_TRUE(j["grasp"].is_null());
  EXPECT_EQ(j["grasp_frame_source"], "contact_point");
  RobotOptions strict;
  strict.require_handle = true;
  EXPECT_THROW(AnalyzeInteraction(in, strict), std::runtime_error);
}

TEST(RobotExports, DenseCloudSharpensTheHandleOfADownsampledModel) {
  // The pipeline's model (every 2nd pixel, 1 cm voxels) keeps ~40 points of the bar; the
  // full-resolution frame near the segment has ~300. Same rendering and noise for both.
  BackProjectOptions model_sampling;
  model_sampling.pixel_stride = 2;
  model_sampling.voxel_size = 0.01;
  const robot_test::RenderedDoor sparse = robot_test::RenderDoor(true, model_sampling);
  const robot_test::RenderedDoor full = robot_test::RenderDoor(true);
  RobotInput in;
  in.segment.points = sparse.points;
  in.segment.normals = sparse.normals;
  in.contact_point = sparse.contact;
  for (int t = 0; t < 20; ++t) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(-0.04 * t, sparse.hinge_axis).toRotationMatrix();
    T.translation() = sparse.hinge_point - T.linear() * sparse.hinge_point;
    in.motions.push_back(T);
    in.timestamps.push_back(t / 30.0);
  }
  const RobotResult without = AnalyzeInteraction(in, RobotOptions{});
  in.dense = full.all;  // the whole frame: the wall around the door too
  const RobotResult with = AnalyzeInteraction(in, RobotOptions{});
  ASSERT_TRUE(without.has_grasp && with.has_grasp) << without.grasp_error << with.grasp_error;
  EXPECT_FALSE(without.grasp_from_dense);
  EXPECT_TRUE(with.grasp_from_dense);
  const double e_without = HandlePositionError(without.grasp.cylinder.point, sparse.handle_center);
  const double e_with = HandlePositionError(with.grasp.cylinder.point, sparse.handle_center);
  std::printf("kinect door handle: model points %.2f mm (radius %.2f mm), with the dense frame %.2f mm (radius %.2f mm)\n",
              1000 * e_without, 1000 * RadiusError(without.grasp.cylinder.radius, sparse.handle_radius), 1000 * e_with,
              1000 * RadiusError(with.grasp.cylinder.radius, sparse.handle_radius));
  EXPECT_LT(e_with, 0.01);
  EXPECT_LT(e_with, e_without);
  EXPECT_LT(RadiusError(with.grasp.cylinder.radius, sparse.handle_radius), 0.004);
  // The dense points kept are about those of the door, not the wall's.
  EXPECT_GT(with.grasp.segment_points, 3 * without.grasp.segment_points);
  EXPECT_LT(with.grasp.segment_points, static_cast<int>(full.points.size() * 11 / 10));
  EXPECT_LT(static_cast<int>(full.points.size() * 11 / 10), static_cast<int>(full.all.size()));
}

TEST(RobotExports, MismatchedTimestampsAreAnError) {
  const robot_test::Door d = robot_test::MakeDoor(0.0);
  RobotInput in = DoorInput(d, 40 * kDeg, 25);
  in.timestamps.pop_back();
  EXPECT_THROW(AnalyzeInteraction(in, RobotOptions{}), std::invalid_argument);
}

TEST(RobotMetrics, Definitions) {
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(AxisAngleErrorDeg(z, -z), 0.0, 1e-12);
  EXPECT_NEAR(AxisAngleErrorDeg(z, Eigen::Vector3d::UnitX()), 90.0, 1e-9);
  EXPECT_NEAR(AxisAngleErrorDeg(z, Eigen::Vector3d(0, std::sin(0.01), std::cos(0.01))), 0.01 * 180 / M_PI, 1e-9);
  // Parallel lines 3 cm apart, any measuring point, either sign.
  EXPECT_NEAR(AxisLineDistance(Eigen::Vector3d(0.03, 0, 5), -z, Eigen::Vector3d::Zero(), z, Eigen::Vector3d(1, 1, 1)), 0.03, 1e-12);
  // Tilted estimate: the distance grows with the distance of `at` from the crossing point.
  const Eigen::Vector3d tilted = Eigen::Vector3d(0.01, 0, 1).normalized();
  EXPECT_NEAR(AxisLineDistance(Eigen::Vector3d::Zero(), tilted, Eigen::Vector3d::Zero(), z, Eigen::Vector3d(0, 0, 1)),
              0.01 / std::sqrt(1.0001), 1e-9);
  EXPECT_NEAR(RangeError(0, 0.7, 0.1, 0.9), 0.1, 1e-12);
  EXPECT_NEAR(RangeError(0, -0.8, 0, 0.8), 0.0, 1e-12);  // a sign flip of the axis flips the range
  EXPECT_NEAR(HandlePositionError(Eigen::Vector3d(1, 2, 2), Eigen::Vector3d::Zero()), 3.0, 1e-12);
  EXPECT_NEAR(RadiusError(0.012, 0.01), 0.002, 1e-12);
  EXPECT_THROW(AxisAngleErrorDeg(Eigen::Vector3d::Zero(), z), std::invalid_argument);
}

}  // namespace
}  // namespace cmx

namespace cmx {
namespace {

TEST(RobotMetrics, ScoreRobotUnitsAndApplicability) {
  RobotSummary e;
  e.joint_type = "revolute";
  e.joint_axis = Eigen::Vector3d(0, 0, -1);  // sign-free
  e.joint_point = Eigen::Vector3d(0.005, 0, 0.3);
  e.range_lo = 0;
  e.range_hi = 44 * M_PI / 180;
  e.has_grasp = true;
  e.handle_center = Eigen::Vector3d(0.7, 0.003, 1.0);
  e.handle_axis = Eigen::Vector3d(1, 0, 0);
  e.handle_radius = 0.012;
  RobotTruth t;
  t.joint_type = "revolute";
  t.joint_axis = Eigen::Vector3d::UnitZ();
  t.range_hi = 45 * M_PI / 180;
  t.contact_point = Eigen::Vector3d(0.7, 0, 1.0);
  t.has_handle = true;
  t.handle_center = Eigen::Vector3d(0.7, 0, 1.0);
  t.handle_axis = Eigen::Vector3d(-1, 0, 0);
  t.handle_radius = 0.011;
  const RobotScores s = ScoreRobot(e, t);
  EXPECT_TRUE(s.joint_type_correct);
  EXPECT_NEAR(s.axis_error_deg, 0.0, 1e-9);
  EXPECT_NEAR(s.axis_line_distance_mm, 5.0, 1e-9);
  EXPECT_NEAR(s.range_error, 1.0, 1e-9);
  EXPECT_EQ(s.range_unit, "deg");
  EXPECT_NEAR(s.handle_position_error_mm, 3.0, 1e-9);
  EXPECT_NEAR(s.handle_radius_error_mm, 1.0, 1e-9);
  const Json j = RobotScoresToJson(e, s);
  EXPECT_TRUE(j["range_error_mm"].is_null());
  EXPECT_NEAR(j["range_error_deg"].get<double>(), 1.0, 1e-9);
  // Wrong type: no joint scores, still handle scores.
  t.joint_type = "prismatic";
  const RobotScores w = ScoreRobot(e, t);
  EXPECT_FALSE(w.joint_type_correct);
  EXPECT_FALSE(w.joint);
  EXPECT_TRUE(RobotScoresToJson(e, w)["axis_error_deg"].is_null());
  EXPECT_TRUE(w.handle);
}

}  // namespace
}  // namespace cmx
