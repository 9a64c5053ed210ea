// Scoring of another tool's results (eval/external.h) against a reduced drawer sequence, and the
// generator's ground truth as TUM trajectories: the truth scores 0, planted errors are measured.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <tuple>

#include "core/fs.h"
#include "core/image_io.h"
#include "core/npy.h"
#include "core/scene_flow.h"
#include "core/trajectory_io.h"
#include "eval/external.h"
#include "eval/ground_truth.h"
#include "eval/metrics.h"
#include "synth/synth.h"
#include "tests/support/temp_dir.h"

namespace cmx {
namespace {

struct Sequence {
  testing::TempDir dir;
  std::string seq;
  GroundTruth gt;
};

// One reduced drawer sequence (80x60, 10 fps) shared by the tests of this file.
const Sequence& Drawer() {
  static std::unique_ptr<Sequence> s;
  if (!s) {
    s = std::make_unique<Sequence>();
    s->seq = s->dir / "seq";
    Json scene = synth::LoadSceneFile(std::string(CMX_SOURCE_DIR) + "/scenes/drawer_open.json");
    synth::ApplySceneOverride(scene, "image_scale=0.125");
    synth::ApplySceneOverride(scene, "fps=10");
    synth::ApplySceneOverride(scene, "frames=" + std::to_string(scene["frames"].get<int>() / 3));
    synth::SynthOptions with_flow;
    with_flow.scene_flow = true;
    const int last = scene["frames"].get<int>() - 1;
    with_flow.scene_flow_pairs = {0, last, last, 2};
    synth::SynthesizeScene(scene, s->seq, 2, "drawer_open", with_flow);
    s->gt = LoadGroundTruth(s->seq);
  }
  return *s;
}

const GtPart& MovedPart(const GroundTruth& gt) { return *gt.FindPart(gt.interactions.at(0).moved_part_ids.at(0)); }

std::string PartTum(const GroundTruth& gt, const GtPart& p) { return synth::PartPosesPath(gt.folder, p.id, p.name); }

TEST(GroundTruthTum, EveryPartHasItsCameraFramePoses) {
  const Sequence& s = Drawer();
  const Eigen::Isometry3d T_cam_world = s.gt.T_world_cam.inverse();
  for (const GtPart& p : s.gt.parts) {
    const std::vector<StampedPose> poses = ReadTumTrajectory(PartTum(s.gt, p));
    ASSERT_EQ(static_cast<int>(poses.size()), s.gt.frames) << p.name;
    for (int f = 0; f < s.gt.frames; ++f) {
      EXPECT_NEAR(poses[f].timestamp, s.gt.timestamps[f], 1e-6);
      const Eigen::Isometry3d truth = T_cam_world * p.T_world_part[f];
      EXPECT_LT((poses[f].pose.matrix() - truth.matrix()).cwiseAbs().maxCoeff(), 1e-5) << p.name << " frame " << f;
    }
  }
}

// cmx's own run scored by a user with only the TUM files (as evo would): the estimate's motion
// since its first scored frame against the truth's, from groundtruth/poses/, gives the same
// per-frame rotation and translation errors (about the camera origin: the TUM files carry no
// segment centroid) as cmx eval's parts.json path.
TEST(GroundTruthTum, ReScoreCmxsOwnRunToTheSameErrors) {
  testing::TempDir dir;
  const std::string seq = dir / "seq", run = dir / "run", bin = CMX_BINARY;
  const std::string scene = std::string(CMX_SOURCE_DIR) + "/scenes/drawer_open.json";
  for (const std::string& cmd : {bin + " -q synth " + scene + " --out " + seq + " --threads 2 --set scene.image_scale=0.25",
                                 bin + " -q run " + seq + " --out " + run + " --threads 2", bin + " -q eval " + seq + " " + run})
    ASSERT_EQ(std::system((cmd + " > " + (dir / "log.txt") + " 2>&1").c_str()), 0) << cmd << "\n" << ReadTextFile(dir / "log.txt");
  const GroundTruth gt = LoadGroundTruth(seq);
  const Json metrics = ReadJsonFile(run + "/metrics.json"), metrics_frames = ReadJsonFile(run + "/metrics_frames.json");
  const Json& m = metrics["interactions"].at(0);
  const Json& mf = metrics_frames["interactions"].at(0);
  ASSERT_TRUE(m["detected"].get<bool>());
  const Json& frames = mf["pose_frames"];
  ASSERT_GE(frames.size(), 10u);

  const std::vector<StampedPose> truth_tum = ReadTumTrajectory(PartTum(gt, MovedPart(gt)));
  const Json result = ReadJsonFile(run + "/result.json");
  const std::string est_file = run + "/" + result["interactions"].at(0)["poses_file"].get<std::string>();
  std::map<int, Eigen::Isometry3d> est;
  for (const auto& [f, T] : PosesByFrame(ReadTumTrajectory(est_file), est_file, gt.timestamps, 5e-4)) est[f] = T;
  const int first = frames.front().get<int>();
  ASSERT_TRUE(est.count(first));
  std::vector<double> rot, tra;
  for (size_t k = 0; k < frames.size(); ++k) {
    const int f = frames[k].get<int>();
    ASSERT_TRUE(est.count(f)) << f;
    const Eigen::Isometry3d T_est = RebaseMotion(est[f], est[first]);
    const Eigen::Isometry3d T_true = truth_tum[static_cast<size_t>(f)].pose * truth_tum[static_cast<size_t>(first)].pose.inverse();
    const double r = RotationErrorDeg(T_est.linear(), T_true.linear()), t = TranslationErrorMm(T_est, T_true);
    EXPECT_NEAR(r, mf["rotation_error_deg"][k].get<double>(), 1e-3) << "frame " << f;
    EXPECT_NEAR(t, mf["translation_error_camera_origin_mm"][k].get<double>(), 1e-2) << "frame " << f;
    if (f == first) continue;
    rot.push_back(r);
    tra.push_back(t);
  }
  EXPECT_NEAR(Summarize(rot).median, m["rotation_error_deg"]["median"].get<double>(), 1e-3);
  EXPECT_NEAR(Summarize(tra).median, m["translation_error_camera_origin_mm"]["median"].get<double>(), 1e-2);
  EXPECT_GT(Summarize(tra).max, 1.0) << "a run with no error would not show a difference between the two truths";
}

// A folder with poses.json naming the drawer's TUM file, `frame` and `motion` as given.
std::string PosesFolder(const testing::TempDir& dir, const std::string& name, const std::vector<StampedPose>& poses,
                        const std::string& frame, const std::string& motion) {
  const std::string folder = dir / name;
  std::filesystem::create_directories(folder);
  WriteTumTrajectory(folder + "/drawer.txt", poses);
  WriteJsonFile(folder + "/poses.json",
                Json{{"frame", frame}, {"motion", motion}, {"objects", {{Drawer().gt.interactions[0].object, "drawer.txt"}}}});
  return folder;
}

std::string FlowName(int i) {
  char b[32];
  std::snprintf(b, sizeof b, "%06d.sflow", i);
  return b;
}

// Pixels of frame a moved by the true flow file `name` (a -> b): how many land in view on frame
// b's exact depth, how many of these agree with it (on the surface, or hidden behind something
// nearer), how many move.
struct FlowCheck {
  long checked = 0, agree = 0, moving = 0;
};
void CheckFlowLandsOnSurface(const Sequence& s, const std::string& name, int a, int b, FlowCheck* out) {
  const Camera& c = s.gt.camera;
  const SceneFlow flow = ReadSceneFlow(s.gt.folder + "/scene_flow/" + name);
  ASSERT_EQ(flow.width, c.width);
  ASSERT_EQ(flow.height, c.height);
  const DepthImage here = ReadFloatExr(GtDepthPath(s.seq, a)), there = ReadFloatExr(GtDepthPath(s.seq, b));
  for (int v = 0; v < c.height; ++v)
    for (int u = 0; u < c.width; ++u) {
      const float z = *here.at(u, v);
      ASSERT_EQ(flow.Valid(u, v), z > 0) << name << " pixel " << u << "," << v;
      if (!(z > 0)) continue;
      const Eigen::Vector3f p((u - c.cx) / c.fx * z, (v - c.cy) / c.fy * z, z);
      const Eigen::Vector3f q = p + flow.At(u, v);
      out->moving += flow.At(u, v).norm() > 1e-3f ? 1 : 0;
      const int u2 = static_cast<int>(std::lround(c.fx * q.x() / q.z() + c.cx)), v2 = static_cast<int>(std::lround(c.fy * q.y() / q.z() + c.cy));
      if (u2 < 0 || v2 < 0 || u2 >= c.width || v2 >= c.height || !(*there.at(u2, v2) > 0)) continue;
      ++out->checked;
      // On the surface within 2 cm (a pixel is about 1.5 cm here), or hidden: b sees something nearer.
      out->agree += std::abs(*there.at(u2, v2) - q.z()) < 0.02f || *there.at(u2, v2) < q.z() - 0.02f ? 1 : 0;
    }
}

// Each pixel moved by the true scene flow lands where frame i + 1's own exact depth sees a
// surface at that depth (unless something hides it there): the flow agrees with the rendering.
TEST(GroundTruthSceneFlow, FlowCarriesPixelsOntoTheNextFramesSurface) {
  const Sequence& s = Drawer();
  FlowCheck k;
  for (int i = 0; i + 1 < s.gt.frames; ++i) CheckFlowLandsOnSurface(s, FlowName(i), i, i + 1, &k);
  std::printf("scene flow: %ld pixels landed in view, %.2f %% agree with the next depth; %ld moving\n", k.checked,
              100.0 * k.agree / k.checked, k.moving);
  EXPECT_GT(k.checked, 1000);
  EXPECT_GT(k.moving, 100);
  EXPECT_GT(static_cast<double>(k.agree) / k.checked, 0.97);
}

// The flow between chosen frames (synth.scene_flow_pairs), forwards across the whole drawer
// motion and backwards: it carries frame a's pixels onto frame b's surface as well.
TEST(GroundTruthSceneFlow, FlowBetweenChosenFramesCarriesPixelsOntoTheirSurface) {
  const Sequence& s = Drawer();
  const int last = s.gt.frames - 1;
  for (const auto& [a, b] : {std::make_pair(0, last), std::make_pair(last, 2)}) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d_%06d.sflow", a, b);
    FlowCheck k;
    CheckFlowLandsOnSurface(s, name, a, b, &k);
    EXPECT_GT(k.checked, 1000) << name;
    EXPECT_GT(k.moving, 100) << name;
    EXPECT_GT(static_cast<double>(k.agree) / k.checked, 0.95) << name;
  }
}

TEST(EvaluateExternal, SceneFlowOfTheTruthOffsetByFiveMillimetres) {
  const Sequence& s = Drawer();
  testing::TempDir dir;
  std::filesystem::create_directories(dir / "scene_flow");
  for (int i : {0, 5, 10}) {
    SceneFlow f = ReadSceneFlow(s.gt.folder + "/scene_flow/" + FlowName(i));
    for (int v = 0; v < f.height; ++v)
      for (int u = 0; u < f.width; ++u)
        if (f.Valid(u, v)) f.Set(u, v, f.At(u, v) + Eigen::Vector3f(0.003f, 0, 0.004f));
    WriteSceneFlow(dir / "scene_flow" + "/" + FlowName(i), f);
  }
  const std::string pair = "000000_" + FlowName(s.gt.frames - 1);  // the truth has this pair (the fixture asks for it)
  WriteSceneFlow(dir / "scene_flow" + "/" + pair, ReadSceneFlow(s.gt.folder + "/scene_flow/" + pair));
  const Json m = EvaluateExternal(s.seq, dir.path());
  EXPECT_EQ(m["scene_flow"]["frames"].get<int>(), 4);
  EXPECT_NEAR(m["scene_flow"]["epe_mm"]["median"].get<double>(), 5.0, 1e-3);
  EXPECT_EQ(m["scene_flow"]["pixels_missing"].get<long long>(), 0);
  EXPECT_EQ(m["scene_flow"]["fraction_below_20mm"].get<double>(), 1.0);
  // A flow of another size is refused, naming its file; a frame the truth lacks is not scored.
  SceneFlow small;
  small.Resize(4, 3);
  WriteSceneFlow(dir / "scene_flow" + "/" + FlowName(99999), small);
  EXPECT_TRUE(EvaluateExternal(s.seq, dir.path())["not_scored"].contains("scene_flow." + FlowName(99999)));
  WriteSceneFlow(dir / "scene_flow" + "/" + FlowName(1), small);
  try {
    EvaluateExternal(s.seq, dir.path());
    ADD_FAILURE() << "accepted a scene flow of the wrong size";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(FlowName(1)), std::string::npos) << e.what();
  }
  WriteTextFile(dir / "scene_flow" + "/" + FlowName(1), "abc");
  EXPECT_THROW(EvaluateExternal(s.seq, dir.path()), std::runtime_error);
}

TEST(EvaluateExternal, TheTruthAsTumPosesScoresZero) {
  const Sequence& s = Drawer();
  testing::TempDir dir;
  const std::vector<StampedPose> camera = ReadTumTrajectory(PartTum(s.gt, MovedPart(s.gt)));
  std::vector<StampedPose> world = camera;
  for (StampedPose& p : world) p.pose = s.gt.T_world_cam * p.pose;
  for (const auto& [name, poses, frame] : {std::make_tuple("cam", camera, "camera"), std::make_tuple("world", world, "world")}) {
    const Json m = EvaluateExternal(s.seq, PosesFolder(dir, name, poses, frame, "absolute"));
    const Json& p = m["poses"][s.gt.interactions[0].object];
    EXPECT_EQ(p["frames_scored"].get<int>(), s.gt.frames - 1) << name;
    EXPECT_LT(p["rotation_error_deg"]["max"].get<double>(), 1e-3) << name;
    EXPECT_LT(p["translation_error_mm"]["max"].get<double>(), 1e-2) << name;
    EXPECT_EQ(m["scored"], Json::array({"poses"}));
    EXPECT_TRUE(m["not_scored"].contains("tracks"));
    EXPECT_TRUE(m["not_scored"].contains("contacts"));
  }
}

TEST(EvaluateExternal, PoseErrorsAreTakenAtTheObjectNotTheCamera) {
  const Sequence& s = Drawer();
  const GtPart& part = MovedPart(s.gt);
  testing::TempDir dir;
  // Relative motions since frame 0, each turned 2 degrees more about the part's own origin: 2 deg
  // and no translation at the object; the camera origin, about 1 m away, moves by the lever.
  const Eigen::Vector3d origin = (s.gt.T_world_cam.inverse() * part.T_world_part[0]).translation();
  Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
  turn.linear() = Eigen::AngleAxisd(2.0 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  turn.translation() = origin - turn.linear() * origin;
  std::vector<StampedPose> poses;
  for (int f = 0; f < s.gt.frames; ++f)
    poses.push_back({s.gt.timestamps[f], f == 0 ? Eigen::Isometry3d::Identity() : s.gt.PartMotionCam(part, 0, f) * turn});
  const Json m = EvaluateExternal(s.seq, PosesFolder(dir, "rel", poses, "camera", "relative"));
  const Json& p = m["poses"][s.gt.interactions[0].object];
  EXPECT_NEAR(p["rotation_error_deg"]["median"].get<double>(), 2.0, 1e-3);
  EXPECT_LT(p["translation_error_mm"]["max"].get<double>(), 1e-2);
  EXPECT_GT(p["translation_error_camera_origin_mm"]["median"].get<double>(), 10.0);
}

TEST(EvaluateExternal, DenseTracksOfTheTruthOffsetByFiveMillimetres) {
  const Sequence& s = Drawer();
  testing::TempDir dir;
  const std::string folder = dir / "tracks";
  std::filesystem::create_directories(folder);
  const Camera& cam = s.gt.camera;
  std::vector<Eigen::Vector2i> pixels;
  std::vector<int32_t> pix;
  for (int v = 0; v < cam.height; v += 3)
    for (int u = 0; u < cam.width; u += 3) {
      pixels.emplace_back(u, v);
      pix.push_back(u);
      pix.push_back(v);
    }
  const ModelPointTruth truth = ComputeModelPointTruth(s.gt, pixels, s.seq, 0);
  const size_t n = pixels.size(), frames = static_cast<size_t>(s.gt.frames);
  std::vector<float> tracks(frames * n * 3, std::numeric_limits<float>::quiet_NaN());
  size_t valid = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!truth.valid(i)) continue;
    ++valid;
    for (size_t f = 0; f < frames; ++f) {
      const Eigen::Vector3d p = TruePointCam(s.gt, truth, i, static_cast<int>(f)) + Eigen::Vector3d(0, 0, 0.005);
      for (int c = 0; c < 3; ++c) tracks[(f * n + i) * 3 + c] = static_cast<float>(p[c]);
    }
  }
  WriteNpyInt32(folder + "/tracks_pixels.npy", pix, {n, 2});
  WriteNpyFloat32(folder + "/tracks.npy", tracks, {frames, n, 3});
  WriteJsonFile(folder + "/tracks.json", Json{{"reference_frame", 0}, {"first_frame", 0}});
  const Json m = EvaluateExternal(s.seq, folder);
  const Json& t = m["tracks"];
  EXPECT_EQ(t["estimates_scored"].get<long long>(), static_cast<long long>(valid * frames));
  EXPECT_EQ(t["points_without_truth"].get<int>(), static_cast<int>(n - valid));
  EXPECT_NEAR(t["epe_mm"]["median"].get<double>(), 5.0, 0.01);
  EXPECT_NEAR(t["epe_mm"]["max"].get<double>(), 5.0, 0.01);
  EXPECT_EQ(t["fraction_below_20mm"].get<double>(), 1.0);
  // A track of the wrong length is refused, naming the file.
  WriteNpyFloat32(folder + "/tracks.npy", std::vector<float>(3 * (n - 1), 0.f), {1, n - 1, 3});
  try {
    EvaluateExternal(s.seq, folder);
    ADD_FAILURE() << "accepted tracks of the wrong shape";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("tracks.npy"), std::string::npos) << e.what();
  }
}

TEST(EvaluateExternal, ContactIntervalsAreMatchedAndTimed) {
  const Sequence& s = Drawer();
  testing::TempDir dir;
  const GtInteraction& it = s.gt.interactions.at(0);
  ASSERT_GE(it.offset_frame - it.onset_frame, 4);
  WriteJsonFile(dir / "contacts.json",
                Json{{"interactions", {{{"onset_frame", it.onset_frame + 2}, {"offset_frame", it.offset_frame - 1}},
                                       {{"onset_frame", 0}, {"offset_frame", 0}}}}});
  const Json m = EvaluateExternal(s.seq, dir.path());
  const Json& c = m["contacts"];
  EXPECT_EQ(c["detected_interactions"].get<int>(), 1);
  EXPECT_EQ(c["false_interactions"].get<int>(), it.onset_frame > 0 ? 1 : 0);
  EXPECT_EQ(c["interactions"][0]["onset_error_frames"].get<int>(), 2);
  EXPECT_EQ(c["interactions"][0]["offset_error_frames"].get<int>(), -1);
  EXPECT_FALSE(FormatExternalMetrics(m).empty());
}

TEST(EvaluateExternal, BadFoldersAreRefusedNamingTheFile) {
  const Sequence& s = Drawer();
  testing::TempDir dir;
  EXPECT_FALSE(HasExternalResults(dir.path()));
  EXPECT_THROW(EvaluateExternal(s.seq, dir.path()), std::runtime_error);
  WriteJsonFile(dir / "poses.json", Json{{"frame", "cam"}, {"motion", "absolute"}, {"objects", {{"drawer", "x.txt"}}}});
  try {
    EvaluateExternal(s.seq, dir.path());
    ADD_FAILURE() << "accepted frame \"cam\"";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("poses.json"), std::string::npos) << e.what();
  }
  // An object the ground truth does not have is named as not scored; a pose at a timestamp of no
  // frame is an error naming its file.
  WriteTextFile(dir / "x.txt", "0.0 0 0 0 0 0 0 1\n0.1 0 0 0 0 0 0 1\n");
  WriteJsonFile(dir / "poses.json", Json{{"frame", "camera"}, {"motion", "absolute"}, {"objects", {{"teapot", "x.txt"}}}});
  EXPECT_TRUE(EvaluateExternal(s.seq, dir.path())["not_scored"].contains("poses.teapot"));
  WriteTextFile(dir / "x.txt", "0.0 0 0 0 0 0 0 1\n0.05 0 0 0 0 0 0 1\n");
  WriteJsonFile(dir / "poses.json", Json{{"frame", "camera"}, {"motion", "absolute"}, {"objects", {{s.gt.interactions[0].object, "x.txt"}}}});
  try {
    EvaluateExternal(s.seq, dir.path());
    ADD_FAILURE() << "accepted a timestamp between frames";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("x.txt"), std::string::npos) << e.what();
  }
}

TEST(EvaluateExternal, CmxEvalScoresAForeignFolder) {
  const Sequence& s = Drawer();
  testing::TempDir dir;
  const std::string folder = PosesFolder(dir, "cli", ReadTumTrajectory(PartTum(s.gt, MovedPart(s.gt))), "camera", "absolute");
  const std::string cmd = std::string(CMX_BINARY) + " -q eval " + s.seq + " " + folder + " > " + (dir / "out.txt");
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const Json m = ReadJsonFile(folder + "/metrics.json");
  EXPECT_EQ(m["scored"], Json::array({"poses"}));
  EXPECT_NE(ReadTextFile(dir / "out.txt").find("poses"), std::string::npos);
}

}  // namespace
}  // namespace cmx
