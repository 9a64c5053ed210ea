// The pipeline end to end on a small ray-cast box scene (a drawer pulled by a thin arm), with
// the tracker replaced by the scene's exact trajectories: actor, contact, object segment and
// poses against the scene's truth, RUN/ files, no-interaction and error cases.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "core/fs.h"
#include "core/npy.h"
#include "core/trajectory_io.h"
#include "robot/robot.h"
#include "pipeline.h"
#include "pipeline_box_scene.h"

namespace cmx {
namespace {

namespace fs = std::filesystem;

std::string TempFolder(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("cmx_pipeline_test_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  return p.string();
}

PipelineOptions TestOptions() {
  PipelineOptions o;
  o.model.pixel_stride = 1;
  o.model.voxel_size = 0.01;
  // The box arm is 6 mm thick (its visible front face is 6 mm from what its back touches):
  // thresholds for that, not for a hand (defaults).
  o.contact.enter_threshold = 0.015;
  o.contact.exit_threshold = 0.02;
  return o;
}

PipelineHooks ExactTracking(const test::BoxScene& scene) {
  PipelineHooks h;
  h.track = [scene](const PointCloud& model, int first, int last) { return scene.Trajectories(model, first, last); };
  return h;
}

std::vector<int> PointsOnBox(const test::BoxScene& scene, const PointCloud& model, int box) {
  std::vector<int> v;
  for (size_t i = 0; i < model.size(); ++i)
    if (scene.BoxOf(model.pixels[i]) == box) v.push_back(static_cast<int>(i));
  return v;
}

double IoU(const std::vector<int>& a, const std::vector<int>& b) {
  std::vector<int> i, u;
  std::set_intersection(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(i));
  std::set_union(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(u));
  return u.empty() ? 0.0 : static_cast<double>(i.size()) / u.size();
}

class PipelineRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scene_ = new test::BoxScene(test::DrawerScene());
    seq_ = new std::string(TempFolder("drawer"));
    scene_->Write(*seq_);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*seq_);
    delete scene_;
    delete seq_;
  }
  static test::BoxScene* scene_;
  static std::string* seq_;
};
test::BoxScene* PipelineRun::scene_ = nullptr;
std::string* PipelineRun::seq_ = nullptr;

TEST_F(PipelineRun, DrawerInteractionSegmentAndPoses) {
  const RgbdSequenceReader reader(*seq_);
  PipelineOptions from_trajectories = TestOptions();
  from_trajectories.object.track_on_frames = false;  // the poses from the trajectories alone
  const PipelineResult r = RunPipeline(reader, from_trajectories, ExactTracking(*scene_));
  const InteractionAnalysis& a = r.analysis;
  // Actor: exactly the arm's points, found by motion.
  EXPECT_EQ(a.actor.rule, "motion");
  EXPECT_EQ(a.actor.actor_indices, PointsOnBox(*scene_, r.model, 3));
  // One interaction: the arm's back face is within 1 cm of the drawer from frame 9 to 18.
  ASSERT_EQ(a.interactions.size(), 1u);
  const ContactInterval& ci = a.contact.interactions[a.interactions[0]];
  EXPECT_EQ(ci.onset, 9);
  EXPECT_EQ(ci.offset, 18);
  // The contact point lies on the drawer front (x in [-0.2, 0.2], where the arm overlaps it).
  for (const Eigen::Vector3f& p : ci.points) {
    EXPECT_GT(p.x(), -0.01f);
    EXPECT_LT(p.x(), 0.21f);
  }
  // Segment = the drawer front; poses = its translation relative to onset: exact from the
  // exact trajectories.
  const ObjectMotionResult& o = a.objects[0];
  EXPECT_GE(IoU(o.segment, PointsOnBox(*scene_, r.model, 2)), 0.95);
  auto expect_poses = [&](const ObjectMotionResult& obj, float max_translation_error, double max_angle) {
    ASSERT_EQ(obj.motion.size(), 10u);
    for (int t = ci.onset; t <= ci.offset; ++t) {
      const Eigen::Vector3f truth = scene_->boxes[2].offset(t) - scene_->boxes[2].offset(ci.onset);
      const Eigen::Isometry3d& m = obj.motion[t - ci.onset];
      EXPECT_LT((m.translation().cast<float>() - truth).norm(), max_translation_error) << "frame " << t;
      EXPECT_LT(Eigen::AngleAxisd(m.linear()).angle(), max_angle) << "frame " << t;
    }
  };
  EXPECT_EQ(o.tracked_frames, 0);
  expect_poses(o, 1e-3f, 1e-3);
  // Tracked on the frames (object.track_on_frames, the default): this flat, one-colour front
  // is pinned in its plane only by its outline, whose normals the frames estimate across the
  // 3 cm step to the cabinet: the frame where the arm lands slides 3.8 mm, 0.06 deg; the
  // others keep the trajectories' pose (docs/object.md). Lost tracking is centimetres off.
  const PipelineResult rt = RunPipeline(reader, TestOptions(), ExactTracking(*scene_));
  ASSERT_EQ(rt.analysis.objects.size(), 1u);
  EXPECT_GT(rt.analysis.objects[0].tracked_frames, 0);
  expect_poses(rt.analysis.objects[0], 5e-3f, 2e-3);
  // Labels: actor 1, object 2, the rest 0.
  for (int i : a.actor.actor_indices) EXPECT_EQ(a.labels[i], 1);
  for (int i : o.segment) EXPECT_EQ(a.labels[i], 2);
}

// A model that grows (tracker.grow_distance): the surfaces the moving arm uncovers join it, and
// each gained point that is not the actor carries the label most of its anchors carry.
TEST_F(PipelineRun, AGrownModelsPointsTakeTheirAnchorsLabels) {
  const RgbdSequenceReader reader(*seq_);
  PipelineOptions o = TestOptions();
  o.tracker.grow_distance = 0.02;
  o.tracker.grow_every = 2;
  const PipelineResult r = RunPipeline(reader, o);
  const int n = static_cast<int>(r.model.size()), gained = static_cast<int>(r.grown_anchors.size());
  ASSERT_GT(gained, 0);
  ASSERT_EQ(static_cast<int>(r.first_rows.size()), n);
  const std::vector<uint8_t>& labels = r.analysis.labels;
  int checked = 0;
  for (int i = n - gained; i < n; ++i) {
    const std::array<int, 6>& a = r.grown_anchors[i - (n - gained)];
    EXPECT_GT(r.first_rows[i], 0);
    int actor_votes = 0;
    for (int x : a) actor_votes += labels[x] == 1 ? 1 : 0;
    if (2 * actor_votes > 6) {
      EXPECT_EQ(labels[i], 1) << "point " << i;
      ++checked;
      continue;
    }
    for (int x : a) {
      const int votes = static_cast<int>(std::count_if(a.begin(), a.end(), [&](int y) { return labels[y] == labels[x]; }));
      if (labels[x] != 1 && 2 * votes > 6) {
        EXPECT_EQ(labels[i], labels[x]) << "point " << i;
        ++checked;
        break;
      }
    }
  }
  std::printf("grown model: %d of %d points gained, %d labels checked against their anchors\n", gained, n, checked);
  EXPECT_GT(checked, gained / 2);
}

TEST_F(PipelineRun, TheAnalysisReadsNoFrameTheTrackingRead) {
  const RgbdSequenceReader reader(*seq_);
  const PipelineOptions opt = TestOptions();
  const FrameStore frames(reader, opt.frames, size_t{1} << 30);
  PipelineResult r = RunTracking(frames, opt, ExactTracking(*scene_));
  for (int f = 0; f < reader.size(); ++f) frames.Read(f);  // what the non-rigid tracker reads
  const long after_tracking = frames.images_read();
  RunAnalysis(frames, opt, &r);
  ASSERT_EQ(r.analysis.objects.size(), 1u);
  // Only the robot stage's full-resolution cloud of the model's frame is read again.
  EXPECT_EQ(frames.images_read(), after_tracking + 2);
  // A store that keeps nothing: the analysis reads its frames through it, again.
  const FrameStore none(reader, opt.frames, 0);
  PipelineResult r0 = RunTracking(none, opt, ExactTracking(*scene_));
  const long before = none.images_read();
  RunAnalysis(none, opt, &r0);
  EXPECT_GT(none.images_read(), before + 2);
  EXPECT_EQ(r0.analysis.labels, r.analysis.labels);

  const PipelineResult plain = RunPipeline(reader, opt, ExactTracking(*scene_));
  EXPECT_EQ(r.analysis.labels, plain.analysis.labels);
  ASSERT_EQ(plain.analysis.objects.size(), 1u);
  const auto& a = r.analysis.objects[0].motion;
  const auto& b = plain.analysis.objects[0].motion;
  ASSERT_EQ(a.size(), b.size());
  for (size_t f = 0; f < a.size(); ++f) EXPECT_TRUE(a[f].matrix() == b[f].matrix()) << "frame " << f;

  PipelineOptions other = opt;
  other.frames.pixel_stride = 3;
  EXPECT_THROW(RunTracking(frames, other, ExactTracking(*scene_)), std::invalid_argument);
}

TEST_F(PipelineRun, WritesTheRunFolder) {
  const RgbdSequenceReader reader(*seq_);
  const PipelineOptions opt = TestOptions();
  const PipelineResult r = RunPipeline(reader, opt, ExactTracking(*scene_));
  const std::string run = TempFolder("run");
  WriteRunFolder(run, r, opt);
  for (const char* f : {"result.json", "model.ply", "trajectories.npy", "labels.npy", "contact_1.txt", "object_1_poses.txt", "object_1_cluster.npy"})
    EXPECT_TRUE(fs::exists(fs::path(run) / f)) << f;
  // No staging folder left next to it.
  for (const auto& e : fs::directory_iterator(fs::path(run).parent_path()))
    EXPECT_EQ(e.path().filename().string().find(fs::path(run).filename().string() + ".tmp"), std::string::npos);

  const Json j = ReadJsonFile(run + "/result.json");
  EXPECT_EQ(j["seed"], 1);
  EXPECT_EQ(j["sequence"]["frames"], 24);
  EXPECT_EQ(j["sequence"]["first_frame"], 0);
  EXPECT_EQ(j["model_points"], r.model.size());
  EXPECT_TRUE(j["parameters"].contains("object"));
  EXPECT_EQ(j["parameters"]["contact"]["enter_threshold"], opt.contact.enter_threshold);
  for (const char* s : {"model", "tracking", "actor", "contact", "object", "robot"}) EXPECT_TRUE(j["stage_seconds"].contains(s)) << s;
  ASSERT_EQ(j["interactions"].size(), 1u);
  EXPECT_EQ(j["interactions"][0]["onset_frame"], 9);
  EXPECT_EQ(j["interactions"][0]["offset_frame"], 18);
  EXPECT_DOUBLE_EQ(j["interactions"][0]["onset_time"].get<double>(), reader.timestamp(9));
  EXPECT_EQ(j["interactions"][0]["contact_file"], "contact_1.txt");
  EXPECT_EQ(j["interactions"][0]["poses_file"], "object_1_poses.txt");

  const NpyArray traj = ReadNpy(run + "/trajectories.npy");
  EXPECT_EQ(traj.shape, (std::vector<size_t>{24, r.model.size(), 3}));
  EXPECT_FLOAT_EQ(traj.f32[3 * 5 + 2], r.trajectories.at(0, 5).z());
  const NpyArray labels = ReadNpy(run + "/labels.npy");
  EXPECT_EQ(labels.u8, r.analysis.labels);
  const auto poses = ReadTumTrajectory(run + "/object_1_poses.txt");
  ASSERT_EQ(poses.size(), 10u);
  EXPECT_NEAR(poses.front().timestamp, reader.timestamp(9), 1e-6);
  EXPECT_TRUE(poses.front().pose.matrix().isIdentity(1e-9));
  EXPECT_NEAR(poses.back().pose.translation().z(), -0.15, 1e-3);
  EXPECT_EQ(ReadTumTrajectory(run + "/contact_1.txt").size(), 10u);

  // Robot stage (issue 8 wiring): robot.json names the drawer's slide as a prismatic joint
  // along its true motion; the action graph is written per interaction.
  EXPECT_TRUE(j["parameters"].contains("robot"));
  ASSERT_EQ(r.robot.size(), 1u);
  ASSERT_TRUE(fs::exists(run + "/robot.json"));
  EXPECT_TRUE(fs::exists(run + "/action_graph_1.json"));
  const std::vector<RobotSummary> robot = ReadRobotJson(run + "/robot.json");
  ASSERT_EQ(robot.size(), 1u);
  EXPECT_EQ(robot[0].onset_frame, 9);
  EXPECT_EQ(robot[0].offset_frame, 18);
  EXPECT_EQ(robot[0].joint_type, "prismatic");
  const Eigen::Vector3d slide = (scene_->boxes[2].offset(18) - scene_->boxes[2].offset(9)).cast<double>();
  ASSERT_GT(slide.norm(), 0.05);
  ASSERT_GT(robot[0].joint_axis.norm(), 0.5);
  const double cos_angle = std::abs(robot[0].joint_axis.normalized().dot(slide.normalized()));
  EXPECT_GT(cos_angle, std::cos(3.0 * M_PI / 180.0)) << "axis " << robot[0].joint_axis.transpose();
  // The span of the slide: its distance over the interaction (within 1 cm).
  EXPECT_NEAR(robot[0].range_hi - robot[0].range_lo, slide.norm(), 0.01);
  fs::remove_all(run);
}

TEST_F(PipelineRun, FrameRangeAndTooShort) {
  const RgbdSequenceReader reader(*seq_);
  PipelineOptions opt = TestOptions();
  opt.run.first_frame = 2;
  opt.run.end_frame = 16;  // cut inside the interaction
  const PipelineResult r = RunPipeline(reader, opt, ExactTracking(*scene_));
  EXPECT_EQ(r.trajectories.frames, 14);
  ASSERT_EQ(r.analysis.interactions.size(), 1u);
  const ContactInterval& ci = r.analysis.contact.interactions[r.analysis.interactions[0]];
  EXPECT_EQ(r.first_frame + ci.onset, 9);
  EXPECT_EQ(r.first_frame + ci.offset, 15);  // in contact until the last processed frame

  opt.run.first_frame = 23;
  opt.run.end_frame = -1;
  try {
    RunPipeline(reader, opt, ExactTracking(*scene_));
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("too short"), std::string::npos) << e.what();
  }
  opt.run.first_frame = 30;
  EXPECT_THROW(RunPipeline(reader, opt, ExactTracking(*scene_)), std::invalid_argument);
}

TEST_F(PipelineRun, SeedPixelOffTheImageIsAnError) {
  const RgbdSequenceReader reader(*seq_);
  PipelineOptions opt = TestOptions();
  opt.actor.seed_pixel = {400, 10};
  EXPECT_THROW(RunPipeline(reader, opt, ExactTracking(*scene_)), std::invalid_argument);
  // On the arm (its frame-0 pixels), the seed gives the same actor as the motion rule.
  opt.actor.seed_pixel = {255, 116};  // x 0.4, y -0.015 at z 1.1
  const PipelineResult r = RunPipeline(reader, opt, ExactTracking(*scene_));
  EXPECT_EQ(r.analysis.actor.rule, "seed_pixel");
  EXPECT_EQ(r.analysis.actor.actor_indices, PointsOnBox(*scene_, r.model, 3));
}

TEST(PipelineRunScenes, NoInteractionIsAValidResult) {
  test::BoxScene s = test::DrawerScene();
  s.boxes[3].offset = [](int t) { return Eigen::Vector3f(-0.01f * t, 0, 0); };  // waves, never touches
  s.boxes[2].offset = [](int) { return Eigen::Vector3f::Zero(); };
  const std::string seq = TempFolder("none");
  s.Write(seq);
  const RgbdSequenceReader reader(seq);
  const PipelineOptions opt = TestOptions();
  const PipelineResult r = RunPipeline(reader, opt, ExactTracking(s));
  EXPECT_TRUE(r.analysis.interactions.empty());
  const std::string run = TempFolder("none_run");
  WriteRunFolder(run, r, opt);
  EXPECT_EQ(ReadJsonFile(run + "/result.json")["interactions"].size(), 0u);
  EXPECT_FALSE(fs::exists(run + "/contact_1.txt"));
  fs::remove_all(run);
  fs::remove_all(seq);
}

// Nothing moves and nothing looks like skin (a static scene): no actor, which is a result
// (analysis.no_actor says why), not an error; labels all 0, no interaction.
TEST(PipelineRunScenes, NoActorIsAValidResult) {
  test::BoxScene s = test::DrawerScene();
  for (auto& box : s.boxes) box.offset = [](int) { return Eigen::Vector3f::Zero(); };
  const std::string seq = TempFolder("static");
  s.Write(seq);
  const RgbdSequenceReader reader(seq);
  PipelineOptions opt = TestOptions();
  opt.actor.rule = "motion";  // the arm's colour alone does not make it the actor
  const PipelineResult r = RunPipeline(reader, opt, ExactTracking(s));
  EXPECT_NE(r.analysis.no_actor.find("no actor candidate"), std::string::npos) << r.analysis.no_actor;
  EXPECT_EQ(r.analysis.actor.rule, "none");
  EXPECT_EQ(r.analysis_status, "complete");
  EXPECT_TRUE(r.analysis.interactions.empty());
  ASSERT_EQ(r.analysis.labels.size(), r.model.size());
  for (uint8_t l : r.analysis.labels) ASSERT_EQ(l, 0);
  const std::string run = TempFolder("static_run");
  WriteRunFolder(run, r, opt);
  const Json result = ReadJsonFile(run + "/result.json");
  EXPECT_EQ(result["actor"]["rule"], "none");
  EXPECT_TRUE(result["analysis"].contains("no_actor"));
  fs::remove_all(run);
  fs::remove_all(seq);
}

TEST(PipelineRunScenes, TouchingWithoutMovingIsNotAnInteraction) {
  test::BoxScene s = test::DrawerScene();
  s.boxes[2].offset = [](int) { return Eigen::Vector3f::Zero(); };  // the drawer is stuck
  s.boxes[3].offset = [](int t) { return test::ArmOffset(t, 0.f, 18, 0.02f); };
  const std::string seq = TempFolder("stuck");
  s.Write(seq);
  const RgbdSequenceReader reader(seq);
  PipelineOptions opt = TestOptions();
  PipelineResult r = RunPipeline(reader, opt, ExactTracking(s));
  EXPECT_EQ(r.analysis.contact.interactions.size(), 1u);  // the contact is there ...
  EXPECT_TRUE(r.analysis.interactions.empty());          // ... but nothing was manipulated
  EXPECT_EQ(r.analysis.static_contacts.size(), 1u);
  opt.run.keep_static_contacts = true;
  r = RunPipeline(reader, opt, ExactTracking(s));
  ASSERT_EQ(r.analysis.interactions.size(), 1u);
  EXPECT_FALSE(r.analysis.objects[0].moved);
  for (uint8_t l : r.analysis.labels) EXPECT_LE(l, 1);  // no object label for an unmoved "object"
  fs::remove_all(seq);
}

// The drawer slides 6 mm per frame (10..34: slow enough for the object tracking's ICP to follow
// it), held by the arm until 34.
test::BoxScene SlowlyPulledDrawer() {
  test::BoxScene s = test::DrawerScene();
  s.frames = 40;
  auto pull = [](int t) { return -0.15f * std::clamp((t - 10) / 24.0f, 0.f, 1.f); };
  s.boxes[2].offset = [pull](int t) { return Eigen::Vector3f(0, 0, pull(t)); };
  s.boxes[3].offset = [pull](int t) { return test::ArmOffset(t, pull(t), 34, 0.03f); };
  return s;
}

// The scene's exact trajectories, but the drawer's points lost at frame 20 (they stay where
// they were), and the arm's points back where they were at frame 20 for `arm_back` frames.
PipelineHooks DrawerLostAtFrame20(const test::BoxScene& s, std::pair<int, int> arm_back = {1, 0}) {
  PipelineHooks hooks;
  hooks.track = [s, arm_back](const PointCloud& model, int first, int last) {
    PointTrajectories tr = s.Trajectories(model, first, last);
    for (size_t i = 0; i < model.size(); ++i) {
      const int box = s.BoxOf(model.pixels[i]);
      const int k = static_cast<int>(i);
      if (box == 2)
        for (int t = 21; t < tr.frames; ++t) tr.at(t, k) = tr.at(20, k);
      if (box == 3)
        for (int t = arm_back.first; t <= arm_back.second && t < tr.frames; ++t) tr.at(t, k) = tr.at(20, k);
    }
    return tr;
  };
  return hooks;
}

// One contact and interaction, the arm's hold 9..34, posed within 5 mm of the drawer's slide.
void ExpectTheArmsWholeHold(const test::BoxScene& s, const PipelineResult& r) {
  ASSERT_EQ(r.analysis.contact.interactions.size(), 1u);
  ASSERT_EQ(r.analysis.interactions.size(), 1u);
  const ContactInterval& ci = r.analysis.contact.interactions[0];
  EXPECT_EQ(ci.onset, 9);
  EXPECT_EQ(ci.offset, 34);
  ASSERT_EQ(ci.points.size(), static_cast<size_t>(ci.frames()));
  const ObjectMotionResult& o = r.analysis.objects[0];
  ASSERT_EQ(o.motion.size(), static_cast<size_t>(ci.frames()));
  for (int t = ci.onset; t <= ci.offset; ++t) {
    const Eigen::Vector3f truth = s.boxes[2].offset(t) - s.boxes[2].offset(ci.onset);
    EXPECT_LT((o.motion[t - ci.onset].translation().cast<float>() - truth).norm(), 5e-3f) << "frame " << t;
  }
}

// The slowly pulled drawer with its tracked points lost at frame 20. The contact measured on the trajectories ends a frame or two later; held on the
// drawer as the object tracking poses it (object.hold_contact_on_pose, the default) it lasts
// to the arm's release, with the tracked poses and a contact point per frame.
TEST(PipelineRunScenes, ContactHeldOnThePosedObjectWhereItsTrajectoriesAreLost) {
  const test::BoxScene s = SlowlyPulledDrawer();
  const std::string seq = TempFolder("lost");
  s.Write(seq);
  const RgbdSequenceReader reader(seq);
  const PipelineHooks lost = DrawerLostAtFrame20(s);
  PipelineOptions opt = TestOptions();
  opt.object.hold_contact_on_pose = false;
  const PipelineResult plain = RunPipeline(reader, opt, lost);
  ASSERT_EQ(plain.analysis.interactions.size(), 1u);
  const ContactInterval& cp = plain.analysis.contact.interactions[plain.analysis.interactions[0]];
  EXPECT_EQ(cp.onset, 9);
  EXPECT_LE(cp.offset, 23);
  const PipelineResult r = RunPipeline(reader, TestOptions(), lost);
  ASSERT_EQ(r.analysis.interactions.size(), 1u);
  const ContactInterval& ci = r.analysis.contact.interactions[r.analysis.interactions[0]];
  const ObjectMotionResult& o = r.analysis.objects[0];
  EXPECT_EQ(ci.onset, cp.onset);
  EXPECT_EQ(ci.offset, 34);
  EXPECT_EQ(o.extended_frames, 34 - cp.offset);
  ASSERT_EQ(ci.points.size(), static_cast<size_t>(ci.frames()));
  ASSERT_EQ(o.motion.size(), static_cast<size_t>(ci.frames()));
  EXPECT_EQ(o.residual_rms.size(), o.motion.size());
  EXPECT_EQ(o.ransac_inliers.size(), o.motion.size());
  for (int t = ci.onset; t <= ci.offset; ++t) {
    // The tracked poses: within the flat front's slide (DrawerInteractionSegmentAndPoses).
    const Eigen::Vector3f truth = s.boxes[2].offset(t) - s.boxes[2].offset(ci.onset);
    EXPECT_LT((o.motion[t - ci.onset].translation().cast<float>() - truth).norm(), 5e-3f) << "frame " << t;
    // The contact point on the drawer front where the arm holds it, moving with it.
    const Eigen::Vector3f& p = ci.points[t - ci.onset];
    EXPECT_GT(p.x(), -0.01f) << "frame " << t;
    EXPECT_LT(p.x(), 0.21f) << "frame " << t;
    EXPECT_NEAR(p.z(), 1.22f + s.boxes[2].offset(t).z(), 0.01f) << "frame " << t;
  }
  fs::remove_all(seq);
}

// As above, and the arm's tracked points also jump back to where they held the drawer at frame
// 20 for frames 29..33, next to its lost points: the trajectories show a second contact from
// 29. Held on the posed drawer, the first contact reaches frame 28, so the two are one; the
// interval is the arm's hold, 9..34, not a contact to 28 and a second one.
TEST(PipelineRunScenes, AContactHeldOnThePosedObjectUpToTheNextIsJoinedWithIt) {
  const test::BoxScene s = SlowlyPulledDrawer();
  const std::string seq = TempFolder("rejoined");
  s.Write(seq);
  const RgbdSequenceReader reader(seq);
  const PipelineResult r = RunPipeline(reader, TestOptions(), DrawerLostAtFrame20(s, {29, 33}));
  ExpectTheArmsWholeHold(s, r);
  fs::remove_all(seq);
}

// The drawer's tracked points stop at frame 20 and the arm's are flung 30 cm towards the camera
// for frames 21..28; from 29 both are tracked again. The trajectories show two contacts, 9..20
// and 29..34, and the posed hold cannot bridge the gap (the arm's points are far from the
// drawer there); but the drawer, as the object tracking poses it, went on sliding 48 mm between
// them, and the second contact touches it: objects do not move on their own, so the two are one
// (object.join_moved_distance). Off, they are two interactions.
TEST(PipelineRunScenes, ContactsWithTheObjectMovingBetweenThemAreOne) {
  const test::BoxScene s = SlowlyPulledDrawer();
  const std::string seq = TempFolder("moved_between");
  s.Write(seq);
  const RgbdSequenceReader reader(seq);
  PipelineHooks hooks;
  hooks.track = [s](const PointCloud& model, int first, int last) {
    PointTrajectories tr = s.Trajectories(model, first, last);
    for (size_t i = 0; i < model.size(); ++i) {
      const int box = s.BoxOf(model.pixels[i]);
      const int k = static_cast<int>(i);
      for (int t = 21; t <= 28 && t < tr.frames; ++t) {
        if (box == 2) tr.at(t, k) = tr.at(20, k);
        if (box == 3) tr.at(t, k) += Eigen::Vector3f(0, 0, -0.3f);
      }
    }
    return tr;
  };
  PipelineOptions off = TestOptions();
  off.object.join_moved_distance = 0;
  const PipelineResult two = RunPipeline(reader, off, hooks);
  ASSERT_EQ(two.analysis.interactions.size(), 2u);
  EXPECT_LE(two.analysis.contact.interactions[two.analysis.interactions[0]].offset, 22);
  EXPECT_GE(two.analysis.contact.interactions[two.analysis.interactions[1]].onset, 28);
  const PipelineResult r = RunPipeline(reader, TestOptions(), hooks);
  ExpectTheArmsWholeHold(s, r);
  fs::remove_all(seq);
}

}  // namespace
}  // namespace cmx
