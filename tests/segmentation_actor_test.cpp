// Actor segmentation: proximity components of a constructed frame-0 model and the automatic
// choice of the actor (the component that moves first; skin colour without trajectories; a
// manual seed pixel overrides).
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <functional>

#include "core/camera.h"
#include "core/proximity.h"
#include "segmentation/actor_segmentation.h"

namespace cmx {
namespace {

struct Scene {
  PointCloud model;
  std::vector<int> part;  // 0 wall, 1 object, 2 actor, 3 speck, 4 finger (cut off from the actor)
  PointTrajectories traj;
};

void AddGrid(Scene* s, int part, Eigen::Vector3f origin, int nx, int ny, float step, Eigen::Vector3f rgb) {
  const Camera cam;
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x) {
      const Eigen::Vector3f p = origin + Eigen::Vector3f(x * step, y * step, 0);
      s->model.points.push_back(p);
      s->model.normals.push_back(Eigen::Vector3f(0, 0, -1));
      s->model.colors.push_back(rgb);
      const Eigen::Vector2f px = cam.Project(p);
      s->model.pixels.push_back(Eigen::Vector2i(static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y()))));
      s->part.push_back(part);
    }
}

// A wall, an object 0.2 m in front of it, an actor 0.2 m in front of that (all 1 cm sampling),
// and a 6-point speck. The actor moves from frame 1, the object (more, but later) from frame 5,
// the speck jumps at frame 1.
Scene MakeScene(int frames = 10) {
  Scene s;
  const Eigen::Vector3f grey(0.45f, 0.5f, 0.6f), blue(0.1f, 0.2f, 0.8f), skin(0.88f, 0.67f, 0.55f);
  AddGrid(&s, 0, {-0.3f, -0.2f, 1.5f}, 60, 40, 0.01f, grey);
  AddGrid(&s, 1, {-0.05f, -0.05f, 1.3f}, 10, 10, 0.01f, blue);
  AddGrid(&s, 2, {0.1f, 0.0f, 1.1f}, 15, 6, 0.01f, skin);
  AddGrid(&s, 3, {-0.25f, 0.15f, 1.0f}, 3, 2, 0.01f, skin);
  AddGrid(&s, 4, {0.27f, 0.0f, 1.1f}, 3, 2, 0.01f, skin);  // 3 cm beyond the actor's end
  const int n = static_cast<int>(s.model.size());
  s.traj = PointTrajectories(frames, n);
  for (int t = 0; t < frames; ++t)
    for (int i = 0; i < n; ++i) {
      Eigen::Vector3f p = s.model.points[i];
      if (s.part[i] == 2 || s.part[i] == 4) p.x() -= 0.015f * t;
      if (s.part[i] == 1 && t >= 5) p.z() -= 0.05f * (t - 4);
      if (s.part[i] == 3 && t >= 1) p.y() += 0.1f;
      s.traj.at(t, i) = p;
    }
  return s;
}

int CountPart(const Scene& s, int part) { return static_cast<int>(std::count(s.part.begin(), s.part.end(), part)); }

TEST(ActorSegmentation, ProximityComponentsBySize) {
  const Scene s = MakeScene();
  std::vector<int> sizes;
  const std::vector<int> comp = ProximityComponents(s.model.points, 0.015, &sizes);
  EXPECT_EQ(sizes, (std::vector<int>{2400, 100, 90, 6, 6}));
  for (size_t i = 0; i < comp.size(); ++i) {
    const int expected[] = {0, 1, 2, 3, 4};
    EXPECT_EQ(comp[i], expected[s.part[i]]);
  }
  // Below the sampling distance every point is alone; far above it everything is one component.
  std::vector<int> small;
  ProximityComponents(s.model.points, 0.005, &small);
  EXPECT_EQ(small.size(), s.model.size());
  std::vector<int> big;
  ProximityComponents(s.model.points, 0.5, &big);
  EXPECT_EQ(big.size(), 1u);
}

TEST(ActorSegmentation, GrowRegionEqualsTheComponent) {
  const Scene s = MakeScene();
  const int seed = 2400 + 100 + 7;  // an actor point
  const std::vector<int> region = GrowRegion(s.model.points, seed, 0.015);
  ASSERT_EQ(static_cast<int>(region.size()), CountPart(s, 2));
  for (int i : region) EXPECT_EQ(s.part[i], 2);
}

TEST(ActorSegmentation, PicksTheComponentThatMovesFirst) {
  const Scene s = MakeScene();
  ActorSegmentationInput in{&s.model, &s.traj, 640, 480};
  ActorSegmentationOptions o;
  o.proximity_threshold = 0.015;
  o.rule = "motion";
  const ActorSegmentationResult r = SegmentActor(in, o);
  EXPECT_EQ(r.rule, "motion");
  // The actor and the finger cut off from it (moving with it, near it); not the speck, which
  // moved too but is small and far.
  ASSERT_EQ(static_cast<int>(r.actor_indices.size()), CountPart(s, 2) + CountPart(s, 4));
  for (size_t i = 0; i < s.part.size(); ++i) EXPECT_EQ(r.is_actor[i], s.part[i] == 2 || s.part[i] == 4 ? 1 : 0);
  EXPECT_EQ(r.component_motion_onset[r.actor_component], 1);
  EXPECT_EQ(r.merged_components, (std::vector<int>{4}));
  EXPECT_EQ(r.component_sizes[r.component[2400 + 100 + 90]], 6);
  // Without merging: only the main component.
  o.merge_frames = -1;
  EXPECT_EQ(static_cast<int>(SegmentActor(in, o).actor_indices.size()), CountPart(s, 2));
}

TEST(ActorSegmentation, MotionRuleIgnoresLaterLargerMotion) {
  // The object moves far more overall, but only after the actor: still the actor.
  Scene s = MakeScene(30);
  ActorSegmentationOptions o;
  o.proximity_threshold = 0.015;
  const ActorSegmentationResult r = SegmentActor({&s.model, &s.traj, 640, 480}, o);
  EXPECT_EQ(r.rule, "motion");
  EXPECT_EQ(r.is_actor[2400 + 100], 1);
  EXPECT_EQ(r.is_actor[2400], 0);
}

// MakeScene's parts plus a 60-point piece of a noisy surface (part 5, the model's last points),
// moved fragment_y(t) in y, as tracking on noisy depth drifts one; the actor reaches from
// frame actor_from (1.5 cm a frame), the object moves from frame object_from (5 cm a frame).
Scene SceneWithFragment(int frames, int actor_from, int object_from, const std::function<float(int)>& fragment_y) {
  Scene s = MakeScene();
  AddGrid(&s, 5, {-0.25f, -0.15f, 1.0f}, 10, 6, 0.01f, Eigen::Vector3f(0.45f, 0.5f, 0.6f));
  const int n = static_cast<int>(s.model.size());
  s.traj = PointTrajectories(frames, n);
  for (int t = 0; t < frames; ++t)
    for (int i = 0; i < n; ++i) {
      Eigen::Vector3f p = s.model.points[i];
      if ((s.part[i] == 2 || s.part[i] == 4) && t >= actor_from) p.x() -= 0.015f * (t - actor_from + 1);
      if (s.part[i] == 1 && t >= object_from) p.z() -= 0.05f * (t - object_from + 1);
      if (s.part[i] == 5) p.y() += fragment_y(t);
      s.traj.at(t, i) = p;
    }
  return s;
}

TEST(ActorSegmentation, MotionRuleLetsTheActorOvertakeADriftingFragment) {
  // The piece drifts 12 mm at frame 1 and stays there; the actor reaches from frame 3.
  const Scene s = SceneWithFragment(10, 3, 5, [](int t) { return t >= 1 ? 0.012f : 0.0f; });
  ActorSegmentationOptions o;
  o.proximity_threshold = 0.015;
  const ActorSegmentationResult r = SegmentActor({&s.model, &s.traj, 640, 480}, o);
  EXPECT_EQ(r.rule, "motion");
  EXPECT_EQ(r.is_actor[2400 + 100], 1);
  const int fragment = static_cast<int>(s.model.size()) - 1;
  EXPECT_EQ(r.is_actor[fragment], 0);
  EXPECT_EQ(r.component_motion_onset[r.component[fragment]], 1);
  EXPECT_EQ(r.component_motion_onset[r.actor_component], 3);
  // The first mover alone is the fragment.
  o.motion_window_frames = 0;
  EXPECT_EQ(SegmentActor({&s.model, &s.traj, 640, 480}, o).is_actor[fragment], 1);
}

TEST(ActorSegmentation, MotionRuleIsNotFooledByAFragmentHoveringAtTheThreshold) {
  // The piece jumps to 11 mm at frame 1 and hovers there (11, 9, 11, 9 mm), never above 1 cm
  // for long; the actor reaches from frame 5, the object moves from frame 10.
  const Scene s = SceneWithFragment(12, 5, 10, [](int t) { return t >= 1 ? (t % 2 ? 0.011f : 0.009f) : 0.0f; });
  ActorSegmentationOptions o;
  o.proximity_threshold = 0.015;
  const ActorSegmentationResult r = SegmentActor({&s.model, &s.traj, 640, 480}, o);
  const int fragment = static_cast<int>(s.model.size()) - 1;
  EXPECT_EQ(r.is_actor[2400 + 100], 1);
  EXPECT_EQ(r.is_actor[fragment], 0);
  EXPECT_EQ(r.component_motion_onset[r.component[fragment]], 1);
  EXPECT_EQ(r.component_motion_onset[r.actor_component], 5);
  EXPECT_EQ(r.is_actor[2400], 0);  // nor the object, which moves more but later
  o.motion_window_frames = 0;
  EXPECT_EQ(SegmentActor({&s.model, &s.traj, 640, 480}, o).is_actor[fragment], 1);
}

TEST(ActorSegmentation, SkinRuleWithoutTrajectories) {
  const Scene s = MakeScene();
  ActorSegmentationOptions o;
  o.proximity_threshold = 0.015;
  const ActorSegmentationResult r = SegmentActor({&s.model, nullptr, 640, 480}, o);
  EXPECT_EQ(r.rule, "skin");
  EXPECT_EQ(static_cast<int>(r.actor_indices.size()), CountPart(s, 2));  // no trajectories: no merging
  EXPECT_GE(r.component_skin_fraction[r.actor_component], 0.99);
  EXPECT_LE(r.component_skin_fraction[r.component[0]], 0.01);  // the grey wall
  EXPECT_EQ(s.part[r.seed_point], 2);
}

TEST(ActorSegmentation, NoCandidateIsAClearError) {
  Scene s = MakeScene();
  for (auto& c : s.model.colors) c = Eigen::Vector3f(0.2f, 0.3f, 0.9f);  // nothing skin-coloured
  PointTrajectories still(3, static_cast<int>(s.model.size()));
  for (int t = 0; t < 3; ++t)
    for (size_t i = 0; i < s.model.size(); ++i) still.at(t, static_cast<int>(i)) = s.model.points[i];
  ActorSegmentationOptions o;
  o.proximity_threshold = 0.015;
  try {
    SegmentActor({&s.model, &still, 640, 480}, o);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no actor candidate"), std::string::npos) << e.what();
  }
}

// The scene of PicksTheComponentThatMovesFirst seen by a camera that turns and slides (every
// point moves by 2-6 cm by the last frame): the actor is what moves against the scene; with
// only the camera moving there is none.
// A hand-held camera's motion from frame 0 to frame t (camera frame).
Eigen::Isometry3f CameraMotion(int t) {
  Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
  T.linear() = Eigen::AngleAxisf(0.004f * t, Eigen::Vector3f(0.2f, 1.0f, 0.1f).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3f(0.004f * t, -0.002f * t, 0.001f * t);
  return T;
}

TEST(ActorSegmentation, AMovingCameraIsNotTheActor) {
  Scene s = MakeScene();
  const auto camera_motion = CameraMotion;
  for (int t = 0; t < s.traj.frames; ++t)
    for (int i = 0; i < s.traj.points; ++i) s.traj.at(t, i) = camera_motion(t) * s.traj.at(t, i);
  ActorSegmentationOptions o;
  o.proximity_threshold = 0.015;
  o.rule = "motion";
  const ActorSegmentationResult r = SegmentActor({&s.model, &s.traj, 640, 480}, o);
  EXPECT_GT(r.scene_motion, 0.02);
  EXPECT_EQ(static_cast<int>(r.actor_indices.size()), CountPart(s, 2) + CountPart(s, 4));
  EXPECT_EQ(r.component_motion_onset[r.actor_component], 1);
  // Nothing but the camera moves: no actor.
  Scene still = MakeScene();
  for (auto& c : still.model.colors) c = Eigen::Vector3f(0.2f, 0.3f, 0.9f);
  for (int t = 0; t < still.traj.frames; ++t)
    for (int i = 0; i < still.traj.points; ++i) still.traj.at(t, i) = camera_motion(t) * still.model.points[i];
  EXPECT_THROW(SegmentActor({&still.model, &still.traj, 640, 480}, o), NoActorFound);
  // A static camera: no scene motion, the same result as before.
  const Scene fixed = MakeScene();
  const ActorSegmentationResult f = SegmentActor({&fixed.model, &fixed.traj, 640, 480}, o);
  EXPECT_EQ(f.scene_motion, 0.0);
  EXPECT_EQ(f.actor_indices, r.actor_indices);
}

// The scene of MakeScene under the moving camera, plus a 20 x 20 cm patch on its own that the
// tracker left behind (its trajectory stays at frame 0 while the camera moves: it slides along
// itself). Each frame's depth is the true scene splatted into the image. actor_moves = false:
// nothing moves but the camera, and the actor is skin-coloured and still.
struct MovingCameraScene {
  Scene s;
  Camera camera;
  std::vector<DepthImage> depth;
};

MovingCameraScene WithStuckPatch(bool actor_moves) {
  MovingCameraScene m;
  m.s = MakeScene();
  Scene& s = m.s;
  const size_t before = s.model.size();
  AddGrid(&s, 5, {0.4f, -0.2f, 1.4f}, 20, 20, 0.01f, Eigen::Vector3f(0.5f, 0.5f, 0.5f));
  const int n = static_cast<int>(s.model.size());
  s.traj = PointTrajectories(s.traj.frames, n);
  for (int t = 0; t < s.traj.frames; ++t) {
    DepthImage depth(m.camera.width, m.camera.height, 0.f);
    for (int i = 0; i < n; ++i) {
      Eigen::Vector3f p = s.model.points[i];
      if (actor_moves && (s.part[i] == 2 || s.part[i] == 4)) p.x() -= 0.015f * t;
      const Eigen::Vector3f truth = CameraMotion(t) * p;
      s.traj.at(t, i) = static_cast<size_t>(i) >= before ? s.model.points[i] : truth;
      const Eigen::Vector2f px = m.camera.Project(truth);
      for (int dv = -2; dv <= 2; ++dv)
        for (int du = -2; du <= 2; ++du) {
          const int u = static_cast<int>(std::lround(px.x())) + du, v = static_cast<int>(std::lround(px.y())) + dv;
          if (u < 0 || v < 0 || u >= depth.width || v >= depth.height) continue;
          float& z = *depth.at(u, v);
          if (z == 0 || truth.z() < z) z = truth.z();
        }
    }
    m.depth.push_back(std::move(depth));
  }
  return m;
}

TEST(ActorSegmentation, APatchTheCameraSlidesAlongIsNotTheActor) {
  ActorSegmentationOptions o;
  o.proximity_threshold = 0.015;
  // Nothing but the camera moves: on the trajectories alone the stuck patch moves against the
  // scene; the depth shows it lies where the scene's motion puts it. No actor, no skin fallback.
  MovingCameraScene still = WithStuckPatch(false);
  const ActorSegmentationResult blind = SegmentActor({&still.s.model, &still.s.traj, 640, 480}, o);
  EXPECT_EQ(blind.rule, "motion");
  EXPECT_EQ(static_cast<int>(blind.actor_indices.size()), CountPart(still.s, 5));
  const auto depth_of = [](const MovingCameraScene& m) { return [&m](int t) { return m.depth.at(static_cast<size_t>(t)); }; };
  EXPECT_THROW(SegmentActor({&still.s.model, &still.s.traj, 640, 480}, o, {&still.camera, depth_of(still)}), NoActorFound);
  // The actor moving against the scene: found, and the patch is named as not told apart.
  MovingCameraScene moving = WithStuckPatch(true);
  const ActorSegmentationResult r = SegmentActor({&moving.s.model, &moving.s.traj, 640, 480}, o, {&moving.camera, depth_of(moving)});
  EXPECT_EQ(r.rule, "motion");
  EXPECT_EQ(static_cast<int>(r.actor_indices.size()), CountPart(moving.s, 2) + CountPart(moving.s, 4));
  for (int i : r.actor_indices) ASSERT_TRUE(moving.s.part[i] == 2 || moving.s.part[i] == 4);
}

// The scene of MakeScene under the moving camera with nothing but the camera moving, plus a
// far wall patch 3.5 m away whose depth reads 2 cm too far from frame 1 on (the resolution of
// a triangulating sensor there is several centimetres) and whose tracked points lie on that
// depth, slid 3 cm along it: on the trajectories it moves against the scene.
TEST(ActorSegmentation, AFarPatchOffByLessThanTheDepthsResolutionIsNotTheActor) {
  MovingCameraScene m;
  m.s = MakeScene();
  Scene& s = m.s;
  for (int t = 0; t < s.traj.frames; ++t)
    for (int i = 0; i < s.traj.points; ++i) s.traj.at(t, i) = CameraMotion(t) * s.model.points[i];
  const size_t before = s.model.size();
  AddGrid(&s, 5, {0.9f, -0.6f, 3.5f}, 25, 30, 0.04f, Eigen::Vector3f(0.5f, 0.5f, 0.5f));  // beside the rest
  const int n = static_cast<int>(s.model.size());
  PointTrajectories traj(s.traj.frames, n);
  for (int t = 0; t < traj.frames; ++t) {
    DepthImage depth(m.camera.width, m.camera.height, 0.f);
    for (int i = 0; i < n; ++i) {
      const bool far = static_cast<size_t>(i) >= before;
      const Eigen::Vector3f truth = CameraMotion(t) * s.model.points[i];
      const Eigen::Vector3f read = far && t > 0 ? Eigen::Vector3f(truth * (1 + 0.02f / truth.z())) : truth;
      traj.at(t, i) = far ? Eigen::Vector3f(read + Eigen::Vector3f(0.03f * t / (traj.frames - 1), 0, 0)) : truth;
      const Eigen::Vector2f px = m.camera.Project(read);
      const int r = far ? 4 : 2;
      for (int dv = -r; dv <= r; ++dv)
        for (int du = -r; du <= r; ++du) {
          const int u = static_cast<int>(std::lround(px.x())) + du, v = static_cast<int>(std::lround(px.y())) + dv;
          if (u < 0 || v < 0 || u >= depth.width || v >= depth.height) continue;
          float& z = *depth.at(u, v);
          if (z == 0 || read.z() < z) z = read.z();
        }
    }
    m.depth.push_back(std::move(depth));
  }
  s.traj = std::move(traj);
  for (auto& c : s.model.colors) c = Eigen::Vector3f(0.2f, 0.3f, 0.9f);  // no skin to fall back on
  ActorSegmentationOptions o;
  o.proximity_threshold = 0.05;
  o.rule = "motion";
  const auto depth_of = [&m](int t) { return m.depth.at(static_cast<size_t>(t)); };
  const ActorSegmentationResult blind = SegmentActor({&s.model, &s.traj, 640, 480}, o);
  EXPECT_EQ(static_cast<int>(blind.actor_indices.size()), CountPart(s, 5));  // on the trajectories alone
  EXPECT_THROW(SegmentActor({&s.model, &s.traj, 640, 480}, o, {&m.camera, depth_of}), NoActorFound);
}

TEST(ActorSegmentation, SeedPixelOverrides) {
  const Scene s = MakeScene();
  ActorSegmentationOptions o;
  o.proximity_threshold = 0.015;
  const Eigen::Vector2i px = s.model.pixels[2400 + 55];  // on the object
  o.seed_pixel = {px.x(), px.y()};
  const ActorSegmentationResult r = SegmentActor({&s.model, &s.traj, 640, 480}, o);
  EXPECT_EQ(r.rule, "seed_pixel");
  EXPECT_EQ(static_cast<int>(r.actor_indices.size()), CountPart(s, 1));
  EXPECT_EQ(s.part[r.seed_point], 1);

  o.seed_pixel = {700, 10};
  EXPECT_THROW(SegmentActor({&s.model, &s.traj, 640, 480}, o), std::invalid_argument);
  o.seed_pixel = {5, 5};  // on the image, but no model point near it
  EXPECT_THROW(SegmentActor({&s.model, &s.traj, 640, 480}, o), std::runtime_error);
  o.seed_pixel = {1, 2, 3};
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
