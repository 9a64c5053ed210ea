// Ground truth of the generator against its own images: labels, exact depth, poses, contact.
// Reduced drawer and door scenes (160x120, 10 fps: the same motion in a third of the frames).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "core/fs.h"
#include "core/image_io.h"
#include "core/sequence.h"
#include "support/temp_dir.h"
#include "synth/synth.h"

namespace cmx::synth {
namespace {

Eigen::Isometry3d PoseFromJson(const Json& a) {
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = a.at(4 * r + c).get<double>();
  Eigen::Isometry3d T;
  T.matrix() = M;
  return T;
}

std::string Scene(const std::string& name) { return std::string(CMX_SOURCE_DIR) + "/scenes/" + name + ".json"; }

struct Synthesized {
  cmx::testing::TempDir dir;
  std::string seq;
  Json scene;
  SynthSummary summary;
};

// One reduced sequence per scene, shared by the tests of this file.
Synthesized& Get(const std::string& name) {
  static std::map<std::string, std::unique_ptr<Synthesized>> cache;
  auto& s = cache[name];
  if (!s) {
    s = std::make_unique<Synthesized>();
    s->seq = s->dir / "seq";
    s->scene = LoadSceneFile(Scene(name));
    ApplySceneOverride(s->scene, "image_scale=0.25");
    ApplySceneOverride(s->scene, "fps=10");
    ApplySceneOverride(s->scene, "frames=" + std::to_string(s->scene["frames"].get<int>() / 3));
    s->summary = SynthesizeScene(s->scene, s->seq, 2, name);
  }
  return *s;
}

class GroundTruth : public ::testing::TestWithParam<std::string> {};

TEST_P(GroundTruth, PartVerticesLandOnTheirLabels) {
  Synthesized& s = Get(GetParam());
  const Json parts = ReadJsonFile(s.seq + "/groundtruth/parts.json");
  const Json cam = ReadJsonFile(s.seq + "/groundtruth/camera.json");
  const Camera camera = ReadCameraJson(s.seq + "/camera.json");
  const Eigen::Isometry3d T_cam_world = PoseFromJson(cam["T_world_cam"]).inverse();
  const SceneModel model = BuildScene(ReadJsonFile(s.seq + "/groundtruth/scene.json"), "scene.json");
  const int frames = parts["frames"].get<int>();
  long checked = 0, agree = 0;
  for (int f : {0, frames / 2, frames - 1}) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d", f);
    const LabelImage labels = ReadUint16Png(s.seq + "/groundtruth/labels/" + name + ".png");
    const DepthImage depth = ReadFloatExr(s.seq + "/groundtruth/depth/" + name + ".exr");
    for (const Json& p : parts["parts"]) {
      const int id = p["id"].get<int>();
      const Eigen::Isometry3d T = T_cam_world * PoseFromJson(p["T_world_part"][f]);
      const TriMesh& mesh = model.parts.at(id - 1).mesh;
      for (size_t i = 0; i < mesh.vertices.size(); ++i) {
        const Eigen::Vector3d x = T * mesh.vertices[i].cast<double>();
        if (x.z() <= 0.05) continue;
        const Eigen::Vector2f px = camera.Project(x.cast<float>());
        const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
        if (u < 0 || v < 0 || u >= camera.width || v >= camera.height) continue;
        // Visible = the exact depth at that pixel is the vertex's depth (not occluded).
        const float z = depth.at(u, v)[0];
        if (!(std::abs(z - x.z()) < 0.002)) continue;
        ++checked;
        if (labels.at(u, v)[0] == id) ++agree;
      }
    }
  }
  ASSERT_GT(checked, 500);
  std::printf("%ld of %ld visible vertices on their own label\n", agree, checked);
  // Vertices sit on edges and corners: a few land on the neighbouring part at the same depth.
  EXPECT_GT(static_cast<double>(agree) / checked, 0.93) << agree << " of " << checked;
}

TEST_P(GroundTruth, NoiseFreeDepthPngEqualsExrDepth) {
  Synthesized& s = Get(GetParam());
  const RgbdSequenceReader seq(s.seq);
  const double scale = seq.camera().depth_scale;
  for (int f : {0, seq.size() - 1}) {
    const RgbdFrame frame = seq.ReadFrame(f);
    char name[32];
    std::snprintf(name, sizeof name, "%06d", f);
    const DepthImage exr = ReadFloatExr(s.seq + "/groundtruth/depth/" + name + ".exr");
    ASSERT_EQ(exr.data.size(), frame.depth.data.size());
    long hits = 0;
    for (size_t i = 0; i < exr.data.size(); ++i) {
      ASSERT_NEAR(frame.depth.data[i], exr.data[i], 0.5 / scale + 1e-6) << "pixel " << i;
      hits += exr.data[i] > 0;
    }
    EXPECT_GT(hits, static_cast<long>(exr.data.size() * 9 / 10));
  }
}

TEST_P(GroundTruth, ContactExactlyWithinOnsetAndOffset) {
  Synthesized& s = Get(GetParam());
  const Json parts = ReadJsonFile(s.seq + "/groundtruth/parts.json");
  const Json inter = ReadJsonFile(s.seq + "/groundtruth/interactions.json");
  const SceneModel model = BuildScene(ReadJsonFile(s.seq + "/groundtruth/scene.json"), "scene.json");
  ASSERT_EQ(inter["interactions"].size(), 1u);
  const Json& it = inter["interactions"][0];
  const double threshold = inter["contact_threshold"].get<double>();
  const int onset = it["onset_frame"].get<int>(), offset = it["offset_frame"].get<int>();
  const int frames = parts["frames"].get<int>();
  ASSERT_GT(onset, 0);
  ASSERT_LT(offset, frames - 1);  // released inside the sequence
  ASSERT_GT(offset, onset);
  EXPECT_EQ(it["contact_points_world"].size(), static_cast<size_t>(offset - onset + 1));
  const int hand = it["hand_part_id"].get<int>();
  for (int f = 0; f < frames; ++f) {
    double d = 1e9;
    for (const Json& h : it["handle_part_ids"]) {
      const int id = h.get<int>();
      d = std::min(d, MinDistance(model.parts[hand - 1].mesh, PoseFromJson(parts["parts"][hand - 1]["T_world_part"][f]),
                                  model.parts[id - 1].mesh, PoseFromJson(parts["parts"][id - 1]["T_world_part"][f]))
                          .distance);
    }
    EXPECT_EQ(d < threshold, f >= onset && f <= offset) << "frame " << f << " distance " << d;
  }
}

TEST_P(GroundTruth, StaticPartsKeepTheirPosesAndObjectsMoveOnlyInContact) {
  Synthesized& s = Get(GetParam());
  const Json parts = ReadJsonFile(s.seq + "/groundtruth/parts.json");
  const Json inter = ReadJsonFile(s.seq + "/groundtruth/interactions.json");
  const Json& it = inter["interactions"][0];
  const int onset = it["onset_frame"].get<int>(), offset = it["offset_frame"].get<int>();
  const int frames = parts["frames"].get<int>();
  int statics = 0, objects = 0;
  for (const Json& p : parts["parts"]) {
    const std::string role = p["role"].get<std::string>();
    const Json& poses = p["T_world_part"];
    ASSERT_EQ(poses.size(), static_cast<size_t>(frames));
    if (role == "static") {
      ++statics;
      for (int f = 1; f < frames; ++f) EXPECT_EQ(poses[f], poses[0]) << p["name"] << " frame " << f;
    }
    if (role == "object") {
      ++objects;
      for (int f = 1; f <= onset; ++f) EXPECT_EQ(poses[f], poses[0]) << p["name"] << " moves before contact, frame " << f;
      for (int f = offset; f < frames; ++f) EXPECT_EQ(poses[f], poses[offset]) << p["name"] << " moves after release, frame " << f;
      EXPECT_FALSE(PoseFromJson(poses[offset]).isApprox(PoseFromJson(poses[0]), 1e-3)) << p["name"] << " never moves";
    }
  }
  EXPECT_GE(statics, 3);
  EXPECT_EQ(objects, 2);
}

INSTANTIATE_TEST_SUITE_P(Scenes, GroundTruth, ::testing::Values("drawer_open", "door_open"));

}  // namespace
}  // namespace cmx::synth
