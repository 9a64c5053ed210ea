// cmx eval on a tiny hand-made SEQ/groundtruth + RUN with known answers (issue 6): a wall, a
// box with a handle that moves (rotation + translation) while the actor touches it, and a run
// whose errors are planted: pose off by 2 deg / 5 mm, contact point off by 3 mm, an onset one
// frame early (the poses must be re-based), a known segment IoU, actor points tracked 2 mm off.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>

#include "core/camera.h"
#include "core/fs.h"
#include "core/image_io.h"
#include "core/npy.h"
#include "core/ply.h"
#include "core/sequence.h"
#include "core/trajectory_io.h"
#include "eval/evaluate.h"
#include "eval/ground_truth.h"
#include "eval/metrics.h"

namespace cmx {
namespace {

namespace fs = std::filesystem;

constexpr int kFrames = 10, kOnset = 3, kOffset = 8, kW = 64, kH = 48;
enum Part { kWall = 1, kActor = 2, kBox = 3, kHandle = 4 };

Camera TestCamera() {
  Camera c;
  c.width = kW;
  c.height = kH;
  c.fx = c.fy = 50;
  c.cx = 31.5;
  c.cy = 23.5;
  return c;
}

Eigen::Isometry3d WorldFromCam() {
  // Camera looking along world +y, camera x = world x, camera y (down) = world -z; placed at z = 1.
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  T.translation() = Eigen::Vector3d(0.1, -2.0, 1.0);
  return T;
}

Eigen::Isometry3d Rz(double deg, const Eigen::Vector3d& pivot) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = pivot - T.linear() * pivot;
  return T;
}
Eigen::Isometry3d Tr(double x, double y, double z) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

// World poses of the parts per frame (identity at frame 0).
Eigen::Isometry3d PartPose(int id, int t) {
  const int s = std::max(0, t - kOnset);
  switch (id) {
    case kBox:
    case kHandle:
      return Tr(0.01 * s, 0, 0.004 * s) * Rz(3.0 * s, {0.3, 0.0, 1.0});
    case kActor:
      return t <= kOnset ? Tr(-0.02 * (kOnset - t), 0, 0) : PartPose(kBox, t);
    default:
      return Eigen::Isometry3d::Identity();
  }
}

int LabelAt(int u, int v) {
  if (u >= 45 && u < 55 && v >= 10 && v < 20) return kActor;
  if (u >= 20 && u < 40 && v >= 15 && v < 35) return (u >= 36 && v >= 22 && v < 28) ? kHandle : kBox;
  return kWall;
}
float DepthAt(int u, int v, double wall) {
  const int l = LabelAt(u, v);
  return static_cast<float>(l == kWall ? wall : l == kActor ? 1.2 : l == kHandle ? 1.45 : 1.5);
}

Json PoseJson(const Eigen::Isometry3d& T) {
  Json j = Json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) j.push_back(T.matrix()(r, c));
  return j;
}

double Stamp(int t) { return 1.0 + t / 30.0; }

// Writes SEQ/ (TUM images + groundtruth/). `wall` changes the geometry (another scene).
void WriteSeq(const std::string& dir, double wall, int frames = kFrames, bool with_gt = true) {
  const Camera cam = TestCamera();
  {
    RgbdSequenceWriter w(dir, cam);
    for (int t = 0; t < frames; ++t) {
      RgbdFrame f;
      f.index = t;
      f.timestamp = Stamp(t);
      f.depth = DepthImage(kW, kH, 0.f);
      f.color = ColorImage(kW, kH, 128);
      for (int v = 0; v < kH; ++v)
        for (int u = 0; u < kW; ++u) *f.depth.at(u, v) = DepthAt(u, v, wall);
      w.Write(f);
    }
    w.Finish();
  }
  if (!with_gt) return;
  fs::create_directories(dir + "/groundtruth/labels");
  fs::create_directories(dir + "/groundtruth/depth");
  LabelImage labels(kW, kH, 0);
  DepthImage depth(kW, kH, 0.f);
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) {
      *labels.at(u, v) = static_cast<uint16_t>(LabelAt(u, v));
      *depth.at(u, v) = DepthAt(u, v, wall);
    }
  WriteUint16Png(GtLabelPath(dir, 0), labels);
  WriteFloatExr(GtDepthPath(dir, 0), depth);
  Json parts = Json::array();
  const char* names[] = {"", "wall", "hand", "box", "handle"};
  const char* roles[] = {"", "static", "actor", "object", "object"};
  const char* objects[] = {"", "", "", "drawer", "drawer"};
  for (int id = 1; id <= 4; ++id) {
    Json poses = Json::array();
    for (int t = 0; t < frames; ++t) poses.push_back(PoseJson(PartPose(id, t)));
    parts.push_back({{"id", id}, {"name", names[id]}, {"role", roles[id]}, {"object", objects[id]}, {"T_world_part", poses}});
  }
  Json ts = Json::array();
  for (int t = 0; t < frames; ++t) ts.push_back(Stamp(t));
  WriteJsonFile(dir + "/groundtruth/parts.json", {{"frames", frames}, {"fps", 30}, {"timestamps", ts}, {"parts", parts}});
  Json cp = Json::array();
  const int offset = std::min(kOffset, frames - 1);
  for (int t = kOnset; t <= offset; ++t) {
    const Eigen::Vector3d p = PartPose(kBox, t) * Eigen::Vector3d(0.2, -0.5, 1.1);
    cp.push_back({p.x(), p.y(), p.z()});
  }
  Json inter = {{"object", "drawer"}, {"moved_part_ids", {kBox, kHandle}}, {"onset_frame", kOnset}, {"offset_frame", offset},
                {"contact_points_world", cp},
                {"joint", {{"type", "free"}, {"axis", {0, 0, 1}}, {"pivot", {0.3, 0, 1}}, {"range", {0, 1}}}}};
  WriteJsonFile(dir + "/groundtruth/interactions.json", {{"contact_threshold", 0.01}, {"interactions", {inter}}});
  WriteJsonFile(dir + "/groundtruth/camera.json", {{"width", kW}, {"height", kH}, {"fx", cam.fx}, {"fy", cam.fy}, {"cx", cam.cx},
                                                    {"cy", cam.cy}, {"depth_scale", cam.depth_scale}, {"T_world_cam", PoseJson(WorldFromCam())}});
  WriteJsonFile(dir + "/scene.json", {{"name", "toybox"}, {"seed", 7}, {"noise", "none"}, {"frames", frames}});
}

// Truth computed here independently of eval: camera point at frame t of the frame-0 pixel.
Eigen::Vector3d TrueCam(int u, int v, int t) {
  const Camera cam = TestCamera();
  const Eigen::Vector3d pc = cam.BackProject(u, v, DepthAt(u, v, 2.0)).cast<double>();
  const Eigen::Vector3d pw = WorldFromCam() * pc;
  const int l = LabelAt(u, v);
  return WorldFromCam().inverse() * (PartPose(l, t) * PartPose(l, 0).inverse() * pw);
}
Eigen::Isometry3d TrueBoxMotionCam(int a, int b) {
  return WorldFromCam().inverse() * PartPose(kBox, b) * PartPose(kBox, a).inverse() * WorldFromCam();
}

// The planted pose error: 2 deg about an oblique axis and 5 mm along (3, 4, 0) / 5.
Eigen::Isometry3d WithError(const Eigen::Isometry3d& T) {
  Eigen::Isometry3d E = T;
  E.linear() = T.linear() * Eigen::AngleAxisd(2.0 * M_PI / 180, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  E.translation() = T.translation() + 0.005 * Eigen::Vector3d(0.6, 0.8, 0);
  return E;
}

bool PredictedObject(int u, int v) {  // 15 of the box's 20 columns: IoU 300 / 400
  return LabelAt(u, v) == kBox || LabelAt(u, v) == kHandle ? u >= 25 : false;
}
bool PredictedActor(int u, int v) {  // the hand plus 20 wall pixels below it: IoU 100 / 120
  return LabelAt(u, v) == kActor || (u >= 45 && u < 55 && v >= 20 && v < 22);
}

constexpr int kDetOnset = kOnset - 1;  // one frame early: poses relative to frame 2

void WriteRun(const std::string& dir) {
  fs::create_directories(dir);
  const Camera cam = TestCamera();
  PointCloud model;
  std::vector<uint8_t> labels;
  std::vector<std::pair<int, int>> px;
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) {
      model.points.push_back(cam.BackProject(u, v, DepthAt(u, v, 2.0)));
      model.normals.push_back(Eigen::Vector3f(0, 0, -1));
      model.colors.push_back(Eigen::Vector3f(0.5, 0.5, 0.5));
      model.pixels.push_back(Eigen::Vector2i(u, v));
      labels.push_back(PredictedActor(u, v) ? 1 : PredictedObject(u, v) ? 2 : 0);
      px.emplace_back(u, v);
    }
  WritePly(dir + "/model.ply", model, &labels);
  WriteNpyUint8(dir + "/labels.npy", labels, {labels.size()});
  std::vector<float> traj;
  for (int t = 0; t < kFrames; ++t)
    for (const auto& [u, v] : px) {
      Eigen::Vector3d p = TrueCam(u, v, t);
      if (LabelAt(u, v) == kActor) p += Eigen::Vector3d(0, 0.002, 0);  // actor tracked 2 mm off
      for (int k = 0; k < 3; ++k) traj.push_back(static_cast<float>(p[k]));
    }
  WriteNpyFloat32(dir + "/trajectories.npy", traj, {static_cast<size_t>(kFrames), px.size(), 3});

  std::vector<StampedPose> contact, poses;
  // An arbitrary (wrong) motion from frame 2 to 3: eval must re-base to frame 3 and not see it.
  const Eigen::Isometry3d T_2_3 = Tr(0.05, -0.02, 0.01) * Rz(10, {0, 0, 0});
  for (int t = kDetOnset; t <= kOffset; ++t) {
    StampedPose c;
    c.timestamp = Stamp(t);
    if (t >= kOnset) {
      const Eigen::Vector3d truth = WorldFromCam().inverse() * (PartPose(kBox, t) * Eigen::Vector3d(0.2, -0.5, 1.1));
      c.pose.translation() = truth + Eigen::Vector3d(0, 0, 0.003);  // 3 mm off
    }
    contact.push_back(c);
    StampedPose p;
    p.timestamp = Stamp(t);
    if (t == kDetOnset) p.pose = Eigen::Isometry3d::Identity();
    else if (t == kOnset) p.pose = T_2_3;
    else p.pose = WithError(TrueBoxMotionCam(kOnset, t)) * T_2_3;
    poses.push_back(p);
  }
  WriteTumTrajectory(dir + "/contact_1.txt", contact);
  WriteTumTrajectory(dir + "/object_1_poses.txt", poses);

  Json ts = Json::array();
  for (int t = 0; t < kFrames; ++t) ts.push_back(Stamp(t));
  Json result = {
      {"parameters", {{"nonrigid", {{"stiffness_weight", 200.0}}}}},
      {"seed", 1},
      {"threads", 2},
      {"version", "0.1.0"},
      {"commit", "abc"},
      {"sequence", {{"folder", "x"}, {"frames", kFrames}, {"first_frame", 0}, {"timestamps", ts}}},
      {"model_points", static_cast<int>(px.size())},
      {"stage_seconds", {{"tracking", 1.5}, {"contact", 0.5}}},
      {"peak_rss_mb", 123.0},
      {"interactions",
       {{{"onset_frame", kDetOnset}, {"offset_frame", kOffset}, {"onset_time", Stamp(kDetOnset)}, {"offset_time", Stamp(kOffset)},
         {"segment_size", 300}, {"contact_file", "contact_1.txt"}, {"poses_file", "object_1_poses.txt"}},
        {{"onset_frame", 0}, {"offset_frame", 1}, {"onset_time", Stamp(0)}, {"offset_time", Stamp(1)}, {"segment_size", 0},
         {"contact_file", "contact_2.txt"}, {"poses_file", "object_2_poses.txt"}}}}};
  WriteJsonFile(dir + "/result.json", result);
}

class EvalEvaluate : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = (fs::temp_directory_path() / ("cmx_eval_test_" + std::to_string(::getpid()))).string();
    fs::remove_all(root_);
    fs::create_directories(root_);
    WriteSeq(root_ + "/seq", 2.0);
    WriteRun(root_ + "/run");
  }
  static void TearDownTestSuite() {
    if (!std::getenv("CMX_KEEP_TEST_OUTPUT")) fs::remove_all(root_);  // set it to look at the plots
  }
  static std::string root_;
};
std::string EvalEvaluate::root_;

TEST_F(EvalEvaluate, GroundTruthTrajectoryOfModelPoints) {
  const GroundTruth gt = LoadGroundTruth(root_ + "/seq");
  ASSERT_EQ(gt.frames, kFrames);
  ASSERT_EQ(gt.parts.size(), 4u);
  std::vector<Eigen::Vector2i> pixels = {{30, 20}, {50, 15}, {5, 5}, {38, 25}, {-1, 3}};
  const ModelPointTruth truth = ComputeModelPointTruth(gt, pixels, root_ + "/seq", 0);
  EXPECT_EQ(gt.parts[static_cast<size_t>(truth.part_index[0])].id, kBox);
  EXPECT_EQ(gt.parts[static_cast<size_t>(truth.part_index[1])].role, "actor");
  EXPECT_EQ(gt.parts[static_cast<size_t>(truth.part_index[3])].id, kHandle);
  EXPECT_FALSE(truth.valid(4));  // outside the image
  for (size_t i = 0; i < 4; ++i)
    for (int t : {0, 5, 9})
      EXPECT_LT((TruePointCam(gt, truth, i, t) - TrueCam(pixels[i].x(), pixels[i].y(), t)).norm(), 1e-6) << i << " " << t;
}

TEST_F(EvalEvaluate, PlantedErrorsAreMeasured) {
  const EvaluationResult r = EvaluateRunDetailed(root_ + "/seq", root_ + "/run");
  const Json& m = r.metrics;
  EXPECT_EQ(m["scene"], "toybox");
  EXPECT_EQ(m["frames"], kFrames);
  EXPECT_EQ(m["threads"], 2);
  EXPECT_EQ(m["noise"], "none");
  EXPECT_EQ(m["seed"], 7);
  ASSERT_EQ(m["interactions"].size(), 1u);
  const Json& it = m["interactions"][0];
  EXPECT_TRUE(it["detected"].get<bool>());
  EXPECT_EQ(it["onset_error_frames"], -1);
  EXPECT_EQ(it["offset_error_frames"], 0);
  EXPECT_NEAR(it["onset_error_ms"].get<double>(), -1000.0 / 30, 1e-6);
  EXPECT_NEAR(it["contact_point_error_mm"]["mean"].get<double>(), 3.0, 1e-3);
  EXPECT_NEAR(it["contact_point_error_mm"]["max"].get<double>(), 3.0, 1e-3);
  EXPECT_EQ(it["contact_frames"], kOffset - kOnset + 1);
  EXPECT_NEAR(it["segmentation_iou"].get<double>(), 0.75, 1e-12);
  // Frames 4..8 carry the planted error; frame 3 (the evaluated first frame) is not counted.
  EXPECT_EQ(it["pose_frames"], kOffset - kOnset);
  for (const char* k : {"mean", "median", "max"}) {
    EXPECT_NEAR(it["rotation_error_deg"][k].get<double>(), 2.0, 1e-6) << k;
    EXPECT_NEAR(it["translation_error_camera_origin_mm"][k].get<double>(), 5.0, 1e-6) << k;
  }
  // ADD recomputed here from the truth segment at frame 3.
  std::vector<Eigen::Vector3d> seg;
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u)
      if (LabelAt(u, v) == kBox || LabelAt(u, v) == kHandle) seg.push_back(TrueCam(u, v, kOnset));
  std::vector<double> add;
  for (int t = kOnset + 1; t <= kOffset; ++t) {
    const Eigen::Isometry3d T = TrueBoxMotionCam(kOnset, t);
    add.push_back(AddMm(WithError(T), T, seg));
  }
  const SummaryStats s = Summarize(add);
  EXPECT_GT(s.mean, 5.0);
  // (TUM files hold poses to ~1e-7: 1e-4 mm is float rounding, not a regression)
  EXPECT_NEAR(it["add_mm"]["mean"].get<double>(), s.mean, 1e-4);
  EXPECT_NEAR(it["add_mm"]["max"].get<double>(), s.max, 1e-4);
  EXPECT_NEAR(it["object_diameter_mm"].get<double>(), DiameterMm(seg), 1e-6);
  EXPECT_NEAR(it["bop_recall"].get<double>(), AddRecall(add, DiameterMm(seg)), 1e-12);
  // The same frames by the symmetric and the object-centred metrics, recomputed alike.
  std::vector<double> adds, at_centroid;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : seg) centroid += p;
  centroid /= static_cast<double>(seg.size());
  for (int t = kOnset + 1; t <= kOffset; ++t) {
    const Eigen::Isometry3d T = TrueBoxMotionCam(kOnset, t);
    adds.push_back(AddSMm(WithError(T), T, seg));
    at_centroid.push_back(PointTranslationErrorMm(WithError(T), T, centroid));
  }
  EXPECT_NEAR(it["adds_mm"]["mean"].get<double>(), Summarize(adds).mean, 1e-4);
  EXPECT_LE(it["adds_mm"]["mean"].get<double>(), it["add_mm"]["mean"].get<double>() + 1e-9);
  EXPECT_NEAR(it["translation_error_mm"]["mean"].get<double>(), Summarize(at_centroid).mean, 1e-4);
  EXPECT_NEAR(it["translation_error_mm"]["max"].get<double>(), Summarize(at_centroid).max, 1e-4);
  // The planted 2 deg turn about the camera origin moves the centroid too: the two differ.
  EXPECT_GT(std::abs(Summarize(at_centroid).mean - 5.0), 0.5);
  EXPECT_NEAR(it["add_recall"].get<double>(), it["bop_recall"].get<double>(), 1e-12);
  EXPECT_NEAR(it["adds_recall"].get<double>(), AddRecall(adds, DiameterMm(seg)), 1e-12);
  EXPECT_NEAR(it["add_auc"].get<double>(), AccuracyAuc(add), 1e-6);
  EXPECT_NEAR(it["adds_auc"].get<double>(), AccuracyAuc(adds), 1e-6);
  EXPECT_EQ(m["false_interactions"], 1);
  EXPECT_NEAR(m["actor_iou"].get<double>(), 100.0 / 120.0, 1e-12);
  // Tracking: only the actor's 100 points are 2 mm off, in every frame.
  const Json& epe = m["tracking_epe_mm"];
  EXPECT_NEAR(epe["actor"]["mean"].get<double>(), 2.0, 1e-3);
  EXPECT_NEAR(epe["actor"]["median"].get<double>(), 2.0, 0.011);
  EXPECT_NEAR(epe["actor"]["p90"].get<double>(), 2.0, 0.011);
  EXPECT_NEAR(epe["object"]["mean"].get<double>(), 0.0, 1e-3);
  EXPECT_NEAR(epe["background"]["p90"].get<double>(), 0.0, 0.011);
  EXPECT_NEAR(epe["all"]["mean"].get<double>(), 2.0 * 100 / (kW * kH), 1e-3);
  // Runtime from result.json.
  EXPECT_NEAR(m["runtime_s"]["total"].get<double>(), 2.0, 1e-12);
  EXPECT_NEAR(m["runtime_s"]["tracking"].get<double>(), 1.5, 1e-12);
  EXPECT_NEAR(m["fps"].get<double>(), kFrames / 2.0, 1e-12);
  EXPECT_NEAR(m["peak_rss_mb"].get<double>(), 123.0, 1e-12);
  // Per-frame series for the plots.
  const Json& f = r.frames;
  EXPECT_EQ(f["frames"].size(), static_cast<size_t>(kFrames));
  EXPECT_EQ(f["interactions"][0]["rotation_error_deg"].size(), static_cast<size_t>(kOffset - kOnset + 1));
  EXPECT_EQ(f["contact_distance_mm"]["estimated"].size(), static_cast<size_t>(kFrames));
  // Contact distance of frame 5 against brute force over the run's labels and trajectories.
  std::vector<Eigen::Vector3d> act, rest;
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) {
      Eigen::Vector3d p = TrueCam(u, v, 5);
      if (LabelAt(u, v) == kActor) p += Eigen::Vector3d(0, 0.002, 0);
      (PredictedActor(u, v) ? act : rest).push_back(p);
    }
  double brute = 1e9;
  for (const auto& a : act)
    for (const auto& b : rest) brute = std::min(brute, (a - b).norm());
  EXPECT_NEAR(f["contact_distance_mm"]["estimated"][5].get<double>(), 1000 * brute, 1e-3);
  // No NaN anywhere: the JSON must round-trip through a strict parser.
  EXPECT_NO_THROW(Json::parse(m.dump()));
}

TEST_F(EvalEvaluate, WritesMetricsFiles) {
  WriteEvaluation(root_ + "/run", EvaluateRunDetailed(root_ + "/seq", root_ + "/run"));
  const Json m = ReadJsonFile(root_ + "/run/metrics.json");
  EXPECT_NEAR(m["interactions"][0]["rotation_error_deg"]["mean"].get<double>(), 2.0, 1e-6);
  EXPECT_TRUE(PathExists(root_ + "/run/metrics_frames.json"));
  EXPECT_NE(FormatMetricsTable(m).find("segmentation IoU"), std::string::npos);
}

TEST_F(EvalEvaluate, UsesTheRunsOwnContactDistanceAndLabel) {
  const std::string run = root_ + "/run_own";
  WriteRun(run);
  Json r = ReadJsonFile(run + "/result.json");
  Json md = Json::array();
  for (int t = 0; t < kFrames; ++t) md.push_back(0.001 * t);
  r["contact"] = {{"min_distance", md}};
  r["interactions"][0]["label"] = 5;  // no point has label 5: the predicted segment is empty
  WriteJsonFile(run + "/result.json", r);
  const EvaluationResult e = EvaluateRunDetailed(root_ + "/seq", run);
  EXPECT_NEAR(e.frames["contact_distance_mm"]["estimated"][7].get<double>(), 7.0, 1e-9);
  EXPECT_EQ(e.frames["contact_distance_source"], "result.json contact.min_distance");
  EXPECT_NEAR(e.metrics["interactions"][0]["segmentation_iou"].get<double>(), 0.0, 1e-12);
}

TEST_F(EvalEvaluate, ScoresRobotJsonWhenPresent) {
  // Without robot.json (an older run) there are no robot keys.
  EXPECT_FALSE(EvaluateRunDetailed(root_ + "/seq", root_ + "/run").metrics["interactions"][0].contains("robot"));

  // A sequence whose interaction names its handle part, and a run with robot.json: the handle
  // centre 5 mm off the handle part's origin, along its x axis; the joint type right (free).
  const std::string seq = root_ + "/seq_robot", run = root_ + "/run_robot";
  fs::copy(root_ + "/seq", seq, fs::copy_options::recursive);
  Json inter = ReadJsonFile(seq + "/groundtruth/interactions.json");
  inter["interactions"][0]["handle_part_ids"] = {kHandle};
  WriteJsonFile(seq + "/groundtruth/interactions.json", inter);
  WriteRun(run);
  const Eigen::Isometry3d T_cam_handle = WorldFromCam().inverse() * PartPose(kHandle, kOnset);
  const Eigen::Vector3d c = T_cam_handle.translation() + Eigen::Vector3d(0, 0.005, 0);
  const Eigen::Vector3d ax = T_cam_handle.linear().col(0);
  auto entry = [](int onset, int offset) {
    return Json{{"onset_frame", onset}, {"offset_frame", offset}, {"grasp", nullptr}, {"articulation", {{"type", "free"}, {"confidence", 0.9}}}};
  };
  Json first = entry(2, kOffset);
  first["grasp"] = {{"rule", "plane_outliers"}, {"center", {c.x(), c.y(), c.z()}}, {"axis", {ax.x(), ax.y(), ax.z()}},
                    {"radius", 0.01}, {"length", 0.1}};
  WriteJsonFile(run + "/robot.json", {{"frame", "camera"}, {"interactions", {first, entry(0, 1)}}});
  const Json m = EvaluateRunDetailed(seq, run).metrics;
  ASSERT_TRUE(m["interactions"][0].contains("robot"));
  const Json& r = m["interactions"][0]["robot"];
  EXPECT_EQ(r["joint_type"], "free");
  EXPECT_TRUE(r["joint_type_correct"].get<bool>());
  EXPECT_TRUE(r["handle_detected"].get<bool>());
  ASSERT_TRUE(r["handle_position_error_mm"].is_number());
  EXPECT_NEAR(r["handle_position_error_mm"].get<double>(), 5.0, 1e-6);
  EXPECT_NEAR(r["handle_axis_error_deg"].get<double>(), 0.0, 1e-3);
  EXPECT_TRUE(r["handle_radius_error_mm"].is_null());  // scene.json gives no handle_radius
  EXPECT_NE(FormatMetricsTable(m).find("robot handle pos"), std::string::npos);

  // robot.json that does not match result.json's interactions is refused.
  WriteJsonFile(run + "/robot.json", {{"frame", "camera"}, {"interactions", {first}}});
  EXPECT_THROW(EvaluateRunDetailed(seq, run), std::runtime_error);
}

void ExpectThrowWith(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no exception, expected one mentioning \"" << needle << "\"";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST_F(EvalEvaluate, RunOfAnotherSequenceIsRefused) {
  // Same frames and timestamps, another geometry: caught by the model-vs-depth check.
  WriteSeq(root_ + "/other", 2.6);
  ExpectThrowWith([&] { EvaluateRun(root_ + "/other", root_ + "/run"); }, "another sequence");
  // Fewer frames than the run covers.
  WriteSeq(root_ + "/short", 2.0, 6);
  ExpectThrowWith([&] { EvaluateRun(root_ + "/short", root_ + "/run"); }, "another sequence");
}

TEST_F(EvalEvaluate, SequenceWithoutGroundTruthIsRefused) {
  WriteSeq(root_ + "/nogt", 2.0, kFrames, false);
  ExpectThrowWith([&] { EvaluateRun(root_ + "/nogt", root_ + "/run"); }, "groundtruth");
}

TEST_F(EvalEvaluate, RunWithMissingFileIsRefused) {
  const std::string run = root_ + "/run_missing";
  WriteRun(run);
  fs::remove(run + "/labels.npy");
  ExpectThrowWith([&] { EvaluateRun(root_ + "/seq", run); }, "labels.npy");
  WriteRun(run);
  fs::remove(run + "/object_1_poses.txt");
  ExpectThrowWith([&] { EvaluateRun(root_ + "/seq", run); }, "object_1_poses.txt");
}

int RunCmx(const std::string& args, const std::string& log) {
  const std::string cmd = std::string(CMX_BINARY) + " " + args + " > " + log + " 2>&1";
  return std::system(cmd.c_str());
}

TEST_F(EvalEvaluate, CommandLineEvalAndReport) {
  const std::string run = root_ + "/run_cli";
  WriteRun(run);
  const std::string log = root_ + "/cli.log";
  ASSERT_EQ(RunCmx("eval " + root_ + "/seq " + run, log), 0) << ReadTextFile(log);
  EXPECT_NE(ReadTextFile(log).find("segmentation IoU"), std::string::npos);
  const Json m = ReadJsonFile(run + "/metrics.json");
  EXPECT_NEAR(m["interactions"][0]["translation_error_camera_origin_mm"]["mean"].get<double>(), 5.0, 1e-6);
  WriteSeq(root_ + "/other_cli", 2.7);
  EXPECT_NE(RunCmx("eval " + root_ + "/other_cli " + run, log), 0);
  EXPECT_NE(ReadTextFile(log).find("another sequence"), std::string::npos) << ReadTextFile(log);
  ASSERT_EQ(RunCmx("report " + run + " --out " + root_ + "/rep", log), 0) << ReadTextFile(log);
  EXPECT_TRUE(PathExists(root_ + "/rep/report.md"));
  EXPECT_TRUE(PathExists(root_ + "/rep/report.csv"));
  int pngs = 0;
  for (const auto& e : fs::directory_iterator(root_ + "/rep/plots")) pngs += e.path().extension() == ".png";
  EXPECT_EQ(pngs, 2);  // pose error and contact distance of the one run
  EXPECT_NE(ReadTextFile(root_ + "/rep/report.md").find("cmx report " + run), std::string::npos);
}

}  // namespace
}  // namespace cmx
