// Scene files: the standard scenes are well-formed and within the motion budget; bad files are
// clear errors naming the file and the field; overrides; mesh distances.
#include <gtest/gtest.h>

#include <fstream>
#include <map>

#include "support/temp_dir.h"
#include "synth/synth.h"

namespace cmx::synth {
namespace {

std::string ScenePath(const std::string& name) { return std::string(CMX_SOURCE_DIR) + "/scenes/" + name + ".json"; }

// The error message of building `scene` (empty when it builds).
std::string BuildError(const Json& scene) {
  try {
    BuildScene(scene, "test.json");
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

Json Drawer() { return LoadSceneFile(ScenePath("drawer_open")); }

// The standard scenes' models, built once for this file.
const SceneModel& Standard(const std::string& name) {
  static std::map<std::string, SceneModel> cache;
  auto it = cache.find(name);
  if (it == cache.end()) it = cache.emplace(name, BuildScene(LoadSceneFile(ScenePath(name)), name)).first;
  return it->second;
}

TEST(SynthScene, StandardScenesAreWithinTheMotionBudget) {
  for (const std::string name : {"drawer_open", "door_open", "pitcher_flip"}) {
    const SceneModel& m = Standard(name);
    EXPECT_EQ(m.camera.width, 640) << name;
    EXPECT_EQ(m.camera.height, 480) << name;
    EXPECT_EQ(m.camera.fx, 525) << name;
    EXPECT_EQ(m.camera.cx, 319.5) << name;
    EXPECT_EQ(m.camera.depth_scale, 5000) << name;
    EXPECT_EQ(m.fps, 30) << name;
    const double seconds = m.frames / m.fps;
    EXPECT_GE(seconds, 3.0) << name;
    EXPECT_LE(seconds, 5.0) << name;
    // Moderate motion between frames and a clean start (what tracking and contact rely on).
    EXPECT_LE(m.max_step_m, 0.03) << name;
    EXPECT_GT(m.max_step_m, 0.005) << name;
    EXPECT_GE(m.start_clearance_m, 0.05) << name;
    ASSERT_EQ(m.interactions.size(), 1u) << name;
    const auto& it = m.interactions[0];
    EXPECT_GT(it.onset_frame, 10) << name;
    EXPECT_LT(it.offset_frame, m.frames - 5) << name;  // released and withdrawn in view
    EXPECT_GE(it.offset_frame - it.onset_frame, 30) << name;
    EXPECT_EQ(it.moved_part_ids.size(), 2u) << name;
  }
}

TEST(SynthScene, JointRangesOfTheStandardScenes) {
  const SceneModel& d = Standard("drawer_open");
  EXPECT_EQ(d.interactions[0].joint.type, "prismatic");
  EXPECT_GE(d.interactions[0].joint.hi, 0.2);
  EXPECT_LE(d.interactions[0].joint.hi, 0.35);
  const SceneModel& door = Standard("door_open");
  EXPECT_EQ(door.interactions[0].joint.type, "revolute");
  EXPECT_GE(door.interactions[0].joint.hi, 30 * M_PI / 180);
  EXPECT_LE(door.interactions[0].joint.hi, 60 * M_PI / 180);
  const SceneModel& p = Standard("pitcher_flip");
  EXPECT_EQ(p.interactions[0].joint.type, "free");
  EXPECT_GE(p.interactions[0].joint.hi, 90 * M_PI / 180);
  EXPECT_LE(p.interactions[0].joint.hi, M_PI + 1e-9);
  // The pitcher ends up turned by that angle, resting on the table.
  const int body = p.FindPart("pitcher_body");
  const Eigen::Isometry3d D = p.T_world_part.back()[body] * p.T_world_part.front()[body].inverse();
  EXPECT_NEAR(Eigen::AngleAxisd(D.linear()).angle(), p.interactions[0].joint.hi, 1e-6);
}

TEST(SynthScene, UnknownFieldIsAnErrorNamingFileAndField) {
  Json s = Drawer();
  s["object"]["travell"] = 0.3;
  const std::string e = BuildError(s);
  EXPECT_NE(e.find("test.json"), std::string::npos) << e;
  EXPECT_NE(e.find("object.travell"), std::string::npos) << e;
}

TEST(SynthScene, WrongTypeIsAnError) {
  Json s = Drawer();
  s["frames"] = "many";
  EXPECT_NE(BuildError(s).find("'frames' must be an integer"), std::string::npos) << BuildError(s);
  s = Drawer();
  s["camera"]["position"] = Json::array({1, 2});
  EXPECT_NE(BuildError(s).find("camera.position"), std::string::npos) << BuildError(s);
}

TEST(SynthScene, ImpossibleValuesAreErrors) {
  Json s = Drawer();
  s["object"]["cabinet_size"] = Json::array({0.6, -0.5, 0.8});
  EXPECT_NE(BuildError(s).find("object.cabinet_size"), std::string::npos) << BuildError(s);
  s = Drawer();
  s["object"]["travel"] = 0.6;  // deeper than the drawer
  EXPECT_NE(BuildError(s).find("object.travel"), std::string::npos) << BuildError(s);
  s = Drawer();
  s["camera"]["position"] = Json::array({0.0, 0.2, 0.4});  // inside the cabinet
  EXPECT_NE(BuildError(s).find("camera.position"), std::string::npos) << BuildError(s);
  s = Drawer();
  s["actor"]["start"] = Json::array({0.0, -0.06, 0.66});  // on the handle
  EXPECT_NE(BuildError(s).find("actor.start"), std::string::npos) << BuildError(s);
  s = Drawer();
  s["actor"]["shoulder"] = Json::array({2.0, -2.0, 2.0});  // too far to reach
  EXPECT_NE(BuildError(s).find("actor.shoulder"), std::string::npos) << BuildError(s);
  Json door = LoadSceneFile(ScenePath("door_open"));
  door["object"]["open_angle_deg"] = 170;
  EXPECT_NE(BuildError(door).find("object.open_angle_deg"), std::string::npos) << BuildError(door);
  door = LoadSceneFile(ScenePath("door_open"));
  door["object"]["hinge_side"] = "middle";
  EXPECT_NE(BuildError(door).find("object.hinge_side"), std::string::npos) << BuildError(door);
  s = Drawer();
  s["noise"] = "gaussian";
  EXPECT_NE(BuildError(s).find("'noise' must be one of none | kinect"), std::string::npos) << BuildError(s);
}

TEST(SynthScene, DuplicateKeyIsAnError) {
  cmx::testing::TempDir dir;
  std::ofstream(dir / "dup.json") << R"({"type": "drawer_open", "seed": 1, "frames": 10, "seed": 2})";
  try {
    LoadSceneFile(dir / "dup.json");
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("'seed' appears more than once"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("dup.json"), std::string::npos) << e.what();
  }
}

TEST(SynthScene, OverridesEditTheSceneAndImageScaleScalesIntrinsics) {
  Json s = Drawer();
  ApplySceneOverride(s, "seed=3");
  ApplySceneOverride(s, "noise=kinect");
  ApplySceneOverride(s, "frames=40");
  ApplySceneOverride(s, "image_scale=0.25");
  ApplySceneOverride(s, "camera.position=0.3,-1.2,1.0");
  ApplySceneOverride(s, "clutter.1.material=green");
  EXPECT_EQ(s["seed"], 3);
  EXPECT_EQ(s["noise"], "kinect");
  EXPECT_EQ(s["camera"]["position"], Json::array({0.3, -1.2, 1.0}));
  EXPECT_EQ(s["clutter"][1]["material"], "green");
  const SceneModel m = BuildScene(s, "s");
  EXPECT_EQ(m.frames, 40);
  EXPECT_EQ(m.seed, 3u);
  EXPECT_EQ(m.camera.width, 160);
  EXPECT_EQ(m.camera.height, 120);
  EXPECT_DOUBLE_EQ(m.camera.fx, 131.25);
  EXPECT_DOUBLE_EQ(m.camera.cx, 79.5);
  EXPECT_DOUBLE_EQ(m.camera.cy, 59.5);
  // A value of the wrong type is caught by the validation, naming the field.
  Json bad = s;
  ApplySceneOverride(bad, "frames=abc");
  EXPECT_NE(BuildError(bad).find("'frames'"), std::string::npos) << BuildError(bad);
  EXPECT_THROW(ApplySceneOverride(s, "clutter.9.material=green"), std::invalid_argument);
  EXPECT_THROW(ApplySceneOverride(s, "novalue"), std::invalid_argument);
}

TEST(SynthMesh, BoxToBoxAndRodDistances) {
  const TriMesh box = MakeBox(Eigen::Vector3f(1, 1, 1));
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(1.3, 0.2, 0);
  EXPECT_NEAR(MinDistance(box, Eigen::Isometry3d::Identity(), box, T).distance, 0.3, 1e-9);
  // Edge-edge: rotated 45 degrees about z, the nearest feature is an edge.
  T.linear() = Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(2.0, 0, 0);
  EXPECT_NEAR(MinDistance(box, Eigen::Isometry3d::Identity(), box, T).distance, 2.0 - 0.5 - std::sqrt(0.5), 1e-9);
  // Crossed rods (segments at right angles, 0.1 apart between axes).
  const TriMesh rod = MakeRod(Eigen::Vector3f(-1, 0, 0), Eigen::Vector3f(1, 0, 0), 0.02f, 32, true);
  Eigen::Isometry3d R = Eigen::Isometry3d::Identity();
  R.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  R.translation() = Eigen::Vector3d(0, 0, 0.1);
  EXPECT_NEAR(MinDistance(rod, Eigen::Isometry3d::Identity(), rod, R).distance, 0.06, 0.001);
  // Beyond the cutoff: a lower bound, flagged.
  T.translation() = Eigen::Vector3d(5, 0, 0);
  const MeshDistance far = MinDistance(box, Eigen::Isometry3d::Identity(), box, T, 1.0);
  EXPECT_FALSE(far.exact);
  EXPECT_LE(far.distance, 5.0 - 1.0);
  EXPECT_GT(far.distance, 1.0);
}

// A palm (box) flat against a bar 4 mm away: every point of the palm's face over the bar is
// equally close, so the closest pair can be anywhere along it; the patch centre is the middle
// of the overlap, and follows the palm when it slides along the bar.
TEST(SynthMesh, ContactPatchCentreIsTheMiddleOfAFlatGrip) {
  const TriMesh palm = MakeBox(Eigen::Vector3f(0.09f, 0.08f, 0.025f));  // face at z = 0.0125
  const float r = 0.01f;
  const TriMesh bar = MakeRod(Eigen::Vector3f(0, -0.1f, 0), Eigen::Vector3f(0, 0.1f, 0), r, 20, true);
  Eigen::Isometry3d T_bar = Eigen::Isometry3d::Identity();
  T_bar.translation() = Eigen::Vector3d(0.01, 0, 0.0125 + 0.004 + r);
  for (const double slide : {0.0, 0.02}) {
    Eigen::Isometry3d T_palm = Eigen::Isometry3d::Identity();
    T_palm.translation() = Eigen::Vector3d(0, slide, 0);
    const MeshDistance d = MinDistance(palm, T_palm, bar, T_bar);
    ASSERT_NEAR(d.distance, 0.004, 2e-4);  // the rod's facets: slightly under the round bar
    Eigen::Vector3d c;
    ASSERT_TRUE(ContactPatchCentre(palm, T_palm, bar, T_bar, d.distance + 0.005, 0.002, &c));
    std::printf("slide %.0f mm: closest pair midpoint y %.1f mm, patch centre (%.1f, %.1f, %.1f) mm\n", 1e3 * slide,
                1e3 * 0.5 * (d.point_a.y() + d.point_b.y()), 1e3 * c.x(), 1e3 * c.y(), 1e3 * c.z());
    EXPECT_NEAR(c.y(), slide, 0.001);  // the middle of the palm's 8 cm across the bar
    EXPECT_NEAR(c.x(), 0.01, 0.002);   // under the bar's axis
    EXPECT_GT(c.z(), 0.0125);          // between the palm's face and the bar
    EXPECT_LT(c.z(), 0.0125 + 0.004);
  }
  // Nothing within the limit: no patch.
  Eigen::Vector3d c;
  EXPECT_FALSE(ContactPatchCentre(palm, Eigen::Isometry3d::Identity(), bar, T_bar, 0.002, 0.002, &c));
}

}  // namespace
}  // namespace cmx::synth
