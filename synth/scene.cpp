// Scene file -> SceneModel: validation, procedural meshes, articulation, actor animation, truth.
//
// Kinematics (all times in seconds, poses world-from-part):
//   hand (palm frame H): at `actor.start` until start_delay; then a quadratic Bezier path
//   start -> pre-grasp (approach_distance behind the grasp along the palm normal) -> grasp, timed
//   by a minimum-jerk profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 (bell-shaped speed, zero
//   velocity and acceleration at both ends); rigidly attached to the handle while the object moves
//   (H(t) = Delta(t) H_grasp); then the mirrored path back to `actor.end`.
//   arm: shoulder fixed; the wrist (palm's proximal edge) by two-link IK, the elbow in the plane
//   spanned by the shoulder-wrist line and `actor.elbow_pole`.
//   object: Delta(t), the motion of its moved parts (prismatic, revolute about the hinge, or the
//   pitcher's lift-turn-lower), each phase minimum-jerk.
#include "synth/scene.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <stdexcept>

#include "core/log.h"
#include "synth/json_fields.h"
#include "synth/random.h"
#include "synth/scene_objects.h"

namespace cmx::synth {
namespace {

using namespace detail;  // NOLINT: the builder's own internals (synth/scene_objects.h)
constexpr double kMinStartClearance = 0.05;  // the actor's frame-0 distance to everything [m]

// ---------------------------------------------------------------- materials

Material MakeMaterial(const std::string& texture, Vector3f c1, Vector3f c2, float scale, int axis = 0) {
  Material m;
  m.texture = texture;
  m.color = c1;
  m.color2 = c2;
  m.scale = scale;
  m.axis = axis;
  return m;
}

std::map<std::string, Material> DefaultMaterials() {
  std::map<std::string, Material> m;
  using V = Vector3f;
  m["floor"] = MakeMaterial("checker", V(0.55f, 0.50f, 0.44f), V(0.33f, 0.30f, 0.28f), 0.25f);
  m["wall"] = MakeMaterial("noise", V(0.86f, 0.84f, 0.78f), V(0.70f, 0.68f, 0.62f), 0.06f);
  m["wall2"] = MakeMaterial("stripes", V(0.62f, 0.74f, 0.70f), V(0.52f, 0.64f, 0.60f), 0.10f, 0);
  m["table"] = MakeMaterial("stripes", V(0.62f, 0.44f, 0.26f), V(0.50f, 0.34f, 0.19f), 0.012f, 1);
  m["cabinet"] = MakeMaterial("noise", V(0.88f, 0.88f, 0.85f), V(0.76f, 0.76f, 0.72f), 0.03f);
  m["drawer"] = MakeMaterial("stripes", V(0.66f, 0.47f, 0.28f), V(0.55f, 0.37f, 0.20f), 0.015f, 2);
  m["door"] = MakeMaterial("stripes", V(0.56f, 0.35f, 0.20f), V(0.45f, 0.27f, 0.14f), 0.02f, 0);
  m["handle"] = MakeMaterial("noise", V(0.78f, 0.78f, 0.82f), V(0.62f, 0.62f, 0.66f), 0.01f);
  m["pitcher"] = MakeMaterial("stripes", V(0.20f, 0.42f, 0.80f), V(0.92f, 0.92f, 0.96f), 0.025f, 2);
  m["skin"] = MakeMaterial("noise", V(0.88f, 0.66f, 0.53f), V(0.78f, 0.56f, 0.44f), 0.015f);
  m["sleeve"] = MakeMaterial("stripes", V(0.16f, 0.30f, 0.56f), V(0.10f, 0.20f, 0.40f), 0.012f, 2);
  m["red"] = MakeMaterial("noise", V(0.80f, 0.16f, 0.12f), V(0.62f, 0.10f, 0.08f), 0.02f);
  m["green"] = MakeMaterial("checker", V(0.20f, 0.62f, 0.25f), V(0.85f, 0.85f, 0.80f), 0.03f);
  m["yellow"] = MakeMaterial("noise", V(0.92f, 0.80f, 0.20f), V(0.80f, 0.62f, 0.12f), 0.02f);
  m["cardboard"] = MakeMaterial("noise", V(0.70f, 0.56f, 0.38f), V(0.60f, 0.46f, 0.30f), 0.04f);
  m["dark"] = MakeMaterial("noise", V(0.22f, 0.22f, 0.25f), V(0.15f, 0.15f, 0.17f), 0.02f);
  return m;
}

Vector3f ReadColor(Fields& f, const std::string& key, const Vector3f& def) {
  const Vector3d c = f.Vec3(key, def.cast<double>());
  if (c.minCoeff() < 0 || c.maxCoeff() > 1) throw f.Error(key, "must have components in [0, 1]");
  return c.cast<float>();
}

// ---------------------------------------------------------------- actor meshes

// Palm frame: origin at the palm centre, x along the fingers, y across the palm, z out of the
// palm's inner face (towards what it grasps). Fingers are slightly curled towards +z.
TriMesh MakeHandMesh() {
  TriMesh hand = MakeBox(Vector3f(2 * kPalmHalfLength, 2 * kPalmHalfWidth, 2 * kPalmHalfThick));
  const int seg = 10;
  const float c = std::cos(0.9f), s = std::sin(0.9f);
  for (float y : {-0.03f, -0.01f, 0.01f, 0.03f}) {
    const float len = 0.042f - 0.006f * std::abs(y) / 0.01f * 0.5f;
    const Vector3f a(0.040f, y, 0), b(0.040f + len, y, 0);
    hand.Append(MakeRod(a, b, 0.0085f, seg, true));
    hand.Append(MakeRod(b, b + Vector3f(0.026f * c, 0, 0.026f * s), 0.008f, seg, true));
  }
  hand.Append(MakeRod(Vector3f(-0.012f, 0.046f, -0.003f), Vector3f(0.030f, 0.060f, -0.002f), 0.0095f, seg, true));
  return hand;
}

// ---------------------------------------------------------------- animation

Vector3d Bezier(const Vector3d& a, const Vector3d& b, const Vector3d& c, double s) {
  return (1 - s) * (1 - s) * a + 2 * s * (1 - s) * b + s * s * c;
}
double BezierLength(const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  double len = 0;
  Vector3d prev = a;
  for (int i = 1; i <= 200; ++i) {
    const Vector3d p = Bezier(a, b, c, i / 200.0);
    len += (p - prev).norm();
    prev = p;
  }
  return len;
}

struct ArmPoses {
  Isometry3d upper, fore;
};

}  // namespace

// ---------------------------------------------------------------- Material

Eigen::Vector3f Material::Albedo(const Eigen::Vector3f& p) const {
  // Dispatch on the first letter (plain, checker, stripes, noise): this runs once per pixel.
  const char kind = texture.empty() ? 'p' : texture[0];
  if (kind == 'p') return color;
  const Eigen::Vector3f q = p / scale;
  if (kind == 'c') {
    const long k = static_cast<long>(std::floor(q.x())) + static_cast<long>(std::floor(q.y())) + static_cast<long>(std::floor(q.z()));
    return (k & 1) ? color2 : color;
  }
  if (kind == 's') return (static_cast<long>(std::floor(q[axis])) & 1) ? color2 : color;
  // Value noise: lattice values from a fixed 32^3 table (shifted per material seed and octave),
  // trilinear with smoothstep weights, two octaves at a non-integer ratio (hides the period).
  static const std::vector<float> table = [] {
    std::vector<float> t(32 * 32 * 32);
    for (size_t i = 0; i < t.size(); ++i) t[i] = static_cast<float>(Uniform01(Mix64(0x7ab1e5eedull + i)));
    return t;
  }();
  auto value_noise = [&](const Eigen::Vector3f& x, uint64_t octave) {
    const uint64_t shift = Mix64(seed + octave);
    const int ox = static_cast<int>(shift & 31), oy = static_cast<int>((shift >> 8) & 31), oz = static_cast<int>((shift >> 16) & 31);
    const float fx = std::floor(x.x()), fy = std::floor(x.y()), fz = std::floor(x.z());
    const float tx = x.x() - fx, ty = x.y() - fy, tz = x.z() - fz;
    const float sx = tx * tx * (3 - 2 * tx), sy = ty * ty * (3 - 2 * ty), sz = tz * tz * (3 - 2 * tz);
    const int ix = static_cast<int>(fx) + ox, iy = static_cast<int>(fy) + oy, iz = static_cast<int>(fz) + oz;
    auto lattice = [&](int dx, int dy, int dz) {
      return table[((ix + dx) & 31) + 32 * ((iy + dy) & 31) + 1024 * ((iz + dz) & 31)];
    };
    float v = 0;
    for (int c = 0; c < 8; ++c) {
      const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
      v += lattice(dx, dy, dz) * (dx ? sx : 1 - sx) * (dy ? sy : 1 - sy) * (dz ? sz : 1 - sz);
    }
    return v;
  };
  const float t = 0.65f * value_noise(q, 0) + 0.35f * value_noise(2.03f * q, 1);
  return color + (color2 - color) * t;
}

int SceneModel::FindPart(const std::string& n) const {
  for (size_t i = 0; i < parts.size(); ++i)
    if (parts[i].name == n) return static_cast<int>(i);
  return -1;
}

// ---------------------------------------------------------------- BuildScene

SceneModel BuildScene(const Json& scene, const std::string& source, bool fields_only) {
  const Stopwatch build_clock;
  Fields top(scene, "", source);
  Builder b;
  b.file = source;
  SceneModel& m = b.model;
  m.source = source;
  m.effective = scene;
  m.type = top.OneOf("type", "", {"pitcher_flip", "drawer_open", "door_open"});
  m.name = top.Str("name", m.type);
  top.Str("description", "");
  m.seed = static_cast<uint64_t>(top.Int("seed", 0, 0, std::numeric_limits<int>::max()));
  m.frames = static_cast<int>(top.Int("frames", 120, 1, 100000));
  m.fps = top.Positive("fps", 30, 1000);
  m.noise = top.OneOf("noise", "none", {"none", "kinect"});
  m.contact_threshold = top.NumIn("contact_threshold", 0.01, 0.001, 0.1);
  const double image_scale = top.NumIn("image_scale", 1.0, 0.01, 8);

  {  // camera
    Fields c = top.Sub("camera");
    Camera& cam = m.camera;
    cam.width = static_cast<int>(c.Int("width", 640, 8, 16384));
    cam.height = static_cast<int>(c.Int("height", 480, 8, 16384));
    cam.fx = c.Positive("fx", 525);
    cam.fy = c.Positive("fy", 525);
    cam.cx = c.Num("cx", 319.5);
    cam.cy = c.Num("cy", 239.5);
    cam.depth_scale = c.Positive("depth_scale", 5000);
    const Vector3d position = c.Vec3("position", Vector3d(0, -1.5, 1.2));
    const Vector3d look_at = c.Vec3("look_at", Vector3d(0, 0, 0.8));
    const Vector3d up = c.Vec3("up", Vector3d(0, 0, 1));
    c.Finish();
    if (!(cam.cx >= 0 && cam.cx <= cam.width - 1)) throw c.Error("cx", "must lie in the image [0, width - 1] (got " + Fields::Fmt(cam.cx) + "); to change the resolution use image_scale");
    if (!(cam.cy >= 0 && cam.cy <= cam.height - 1)) throw c.Error("cy", "must lie in the image [0, height - 1] (got " + Fields::Fmt(cam.cy) + "); to change the resolution use image_scale");
    if (image_scale != 1.0) {
      // Pixel centres at integer coordinates: u' + 0.5 = s (u + 0.5).
      const int w = static_cast<int>(std::lround(cam.width * image_scale)), h = static_cast<int>(std::lround(cam.height * image_scale));
      if (w < 8 || h < 8) throw top.Error("image_scale", "makes the image smaller than 8x8 pixels");
      const double sx = static_cast<double>(w) / cam.width, sy = static_cast<double>(h) / cam.height;
      cam.fx *= sx;
      cam.fy *= sy;
      cam.cx = (cam.cx + 0.5) * sx - 0.5;
      cam.cy = (cam.cy + 0.5) * sy - 0.5;
      cam.width = w;
      cam.height = h;
    }
    const Vector3d z = look_at - position;
    if (z.norm() < 1e-6) throw c.Error("look_at", "must differ from camera.position");
    const Vector3d zc = z.normalized();
    const Vector3d xc = zc.cross(up);
    if (xc.norm() < 1e-6) throw c.Error("up", "must not be parallel to the viewing direction");
    const Vector3d xn = xc.normalized();
    m.T_world_cam = FromAxes(xn, zc.cross(xn), zc, position);
  }
  {  // light
    Fields l = top.Sub("light");
    const Vector3d dir = l.Vec3("direction", Vector3d(0.3, -0.5, 1.0));
    m.ambient = static_cast<float>(l.NumIn("ambient", 0.35, 0, 1));
    l.Finish();
    if (dir.norm() < 1e-9) throw l.Error("direction", "must be non-zero");
    m.light_dir = dir.normalized().cast<float>();
  }
  b.materials = DefaultMaterials();
  if (top.Has("materials")) {
    const Json& mj = *top.Raw("materials");
    if (!mj.is_object()) throw top.Error("materials", "must be an object {name: material}");
    for (auto it = mj.begin(); it != mj.end(); ++it) {
      Fields f(it.value(), "materials." + it.key(), source);
      Material base = b.materials.count(it.key()) ? b.materials[it.key()] : Material{};
      base.texture = f.OneOf("texture", base.texture, {"plain", "checker", "stripes", "noise"});
      base.color = ReadColor(f, "color", base.color);
      base.color2 = ReadColor(f, "color2", base.color2);
      base.scale = static_cast<float>(f.Positive("scale", base.scale, 100));
      base.axis = static_cast<int>(f.Int("axis", base.axis, 0, 2));
      f.Finish();
      b.materials[it.key()] = base;
    }
  }

  ActorSpec a;
  {
    Fields f = top.Sub("actor");
    a.shoulder = f.Vec3("shoulder", Vector3d(0.45, -0.6, 1.2));
    a.start = f.Vec3("start", Vector3d(0.35, -0.4, 0.9));
    a.end = f.Has("end") ? f.Vec3("end", a.start) : a.start;
    a.speed = f.Positive("speed", 0.3, 5);
    a.start_delay = f.NumIn("start_delay", 0.2, 0, 60);
    a.grasp_pause = f.NumIn("grasp_pause", 0.15, 0, 60);
    a.release_pause = f.NumIn("release_pause", 0.15, 0, 60);
    a.approach_distance = f.NumIn("approach_distance", 0.08, 0.02, 1);
    a.grasp_gap = f.NumIn("grasp_gap", 0.004, 0, 0.05);
    a.upper_len = f.NumIn("upper_arm_length", 0.31, 0.1, 1);
    a.fore_len = f.NumIn("forearm_length", 0.27, 0.1, 1);
    a.upper_r = f.NumIn("upper_arm_radius", 0.045, 0.01, 0.2);
    a.fore_r = f.NumIn("forearm_radius", 0.034, 0.01, 0.2);
    a.elbow_pole = f.Vec3("elbow_pole", Vector3d(0.3, 0, -1));
    f.Finish();
    if (a.elbow_pole.norm() < 1e-9) throw f.Error("elbow_pole", "must be non-zero");
    if (a.grasp_gap >= m.contact_threshold)
      throw f.Error("grasp_gap", "must be below contact_threshold (" + Fields::Fmt(m.contact_threshold) + "), or the grasp is no contact");
  }

  // Static scenery: the floor, then the clutter list.
  b.AddPart("floor", "static", "", MakeBoxMinMax(Vector3f(-4, -4, -0.05f), Vector3f(4, 4, 0)), "floor", Isometry3d::Identity());

  ObjectSetup obj;
  if (m.type == "drawer_open") obj = BuildDrawer(b, top.Sub("object"), a);
  if (m.type == "door_open") obj = BuildDoor(b, top.Sub("object"), a);
  if (m.type == "pitcher_flip") obj = BuildPitcher(b, top.Sub("object"), a);

  if (top.Has("clutter")) {
    const Json& cj = *top.Raw("clutter");
    if (!cj.is_array()) throw top.Error("clutter", "must be an array of objects");
    for (size_t i = 0; i < cj.size(); ++i) {
      Fields f(cj[i], "clutter[" + std::to_string(i) + "]", source);
      const std::string name = f.Str("name", "clutter_" + std::to_string(i));
      const std::string shape = f.OneOf("shape", "box", {"box", "cylinder"});
      const Vector3d size = f.PositiveVec3("size", Vector3d(0.1, 0.1, 0.1));  // box: x, y, z; cylinder: radius, radius, height
      const Vector3d p = f.Vec3("position", Vector3d(0, 0, 0));                // bottom centre
      const double yaw = f.Num("yaw_deg", 0);
      const std::string mat = f.Str("material", "cardboard");
      f.Finish();
      if (!b.materials.count(mat)) throw f.Error("material", "names no material (\"" + mat + "\"); define it under \"materials\"");
      TriMesh mesh = shape == "box" ? MakeBoxMinMax(Vector3f(-size.x() / 2, -size.y() / 2, 0), Vector3f(size.x() / 2, size.y() / 2, size.z()))
                                    : MakeCylinder(static_cast<float>(size.x()), static_cast<float>(size.x()), static_cast<float>(size.z()), 32);
      Isometry3d T = Translation(p);
      T.linear() = Eigen::AngleAxisd(yaw * kPi / 180, Vector3d::UnitZ()).toRotationMatrix();
      b.AddPart(name, "static", "", std::move(mesh), mat, T);
    }
  }

  // The actor.
  const int upper_part = b.AddPart("upper_arm", "actor", "actor",
                                   MakeRod(Vector3f::Zero(), Vector3f(0, 0, static_cast<float>(a.upper_len)), static_cast<float>(a.upper_r), 24, true),
                                   "sleeve", Isometry3d::Identity());
  TriMesh fore = MakeCylinder(static_cast<float>(a.fore_r), static_cast<float>(0.8 * a.fore_r), static_cast<float>(a.fore_len), 24, false);
  fore.Append(MakeSphere(static_cast<float>(a.fore_r), 24));
  fore.Append(MakeSphere(static_cast<float>(0.8 * a.fore_r), 16), Eigen::Isometry3f(Eigen::Translation3f(0, 0, static_cast<float>(a.fore_len))));
  const int fore_part = b.AddPart("forearm", "actor", "actor", std::move(fore), "skin", Isometry3d::Identity());
  const int hand_part = b.AddPart("hand", "actor", "actor", MakeHandMesh(), "skin", Isometry3d::Identity());
  top.Finish();
  if (fields_only) return m;

  // ---- timeline
  const Isometry3d G0 = obj.T_world_hand_grasp;
  const Isometry3d G1 = obj.delta(obj.duration) * G0;
  const Vector3d pre0 = G0.translation() - G0.linear().col(2) * a.approach_distance;
  const Vector3d pre1 = G1.translation() - G1.linear().col(2) * a.approach_distance;
  const double t_start = a.start_delay;
  const double t_grasp = t_start + BezierLength(a.start, pre0, G0.translation()) / a.speed;
  const double t_move = t_grasp + a.grasp_pause;
  const double t_moved = t_move + obj.duration;
  const double t_release = t_moved + a.release_pause;
  // Withdraw: straight back along the palm normal to the pre-grasp point, then on to the end.
  const double t_back = t_release + a.approach_distance / a.speed;
  const double t_end = t_back + (a.end - pre1).norm() / a.speed;
  if (t_end > (m.frames - 1) / m.fps + 1e-9)
    LogVerbose(source + ": the actor's timeline (" + std::to_string(t_end) + " s) is longer than the sequence; it is cut");

  auto hand_at = [&](double t) -> Isometry3d {
    Isometry3d H = G0;
    if (t <= t_start) {
      H.translation() = a.start;
    } else if (t < t_grasp) {
      H.translation() = Bezier(a.start, pre0, G0.translation(), MinJerk((t - t_start) / (t_grasp - t_start)));
    } else if (t <= t_release) {
      H = obj.delta(std::clamp(t - t_move, 0.0, obj.duration)) * G0;
    } else if (t <= t_back) {
      H = G1;
      H.translation() = G1.translation() + (pre1 - G1.translation()) * MinJerk((t - t_release) / (t_back - t_release));
    } else {
      H = G1;
      H.translation() = pre1 + (a.end - pre1) * MinJerk((t - t_back) / std::max(1e-9, t_end - t_back));
    }
    return H;
  };
  auto object_at = [&](double t) { return obj.delta(std::clamp(t - t_move, 0.0, obj.duration)); };

  // Two-link IK from the fixed shoulder to the wrist (the palm's proximal edge).
  auto arm_at = [&](const Isometry3d& H, double t) -> ArmPoses {
    const Vector3d W = H.translation() - H.linear().col(0) * (kPalmHalfLength + 0.008);
    const Vector3d S = a.shoulder;
    const double d = (W - S).norm(), L1 = a.upper_len, L2 = a.fore_len;
    if (d > L1 + L2 - 1e-3 || d < std::abs(L1 - L2) + 1e-3)
      throw std::invalid_argument(source + ": field 'actor.shoulder' cannot reach the hand at t = " + Fields::Fmt(t) +
                                  " s (shoulder-wrist distance " + Fields::Fmt(d) + " m, arm reaches " + Fields::Fmt(std::abs(L1 - L2)) +
                                  " to " + Fields::Fmt(L1 + L2) + " m): move the shoulder or change the arm lengths");
    const Vector3d u = (W - S) / d;
    const double cos_a = std::clamp((L1 * L1 + d * d - L2 * L2) / (2 * L1 * d), -1.0, 1.0);
    Vector3d p = a.elbow_pole - a.elbow_pole.dot(u) * u;
    if (p.norm() < 1e-6) p = u.unitOrthogonal();
    p.normalize();
    const Vector3d E = S + L1 * (cos_a * u + std::sqrt(1 - cos_a * cos_a) * p);
    // Segment frames: z along the segment, x = the arm plane's normal (smooth while the arm is
    // bent; its roll follows the elbow).
    Vector3d plane_n = u.cross(p);
    if (plane_n.norm() < 1e-9) plane_n = u.unitOrthogonal();
    plane_n.normalize();
    auto frame = [&](const Vector3d& from, const Vector3d& to) {
      const Vector3d z = (to - from).normalized();
      const Vector3d x = (plane_n - plane_n.dot(z) * z).normalized();
      return FromAxes(x, z.cross(x), z, from);
    };
    return {frame(S, E), frame(E, W)};
  };

  // ---- poses per frame
  m.timestamps.resize(m.frames);
  m.T_world_part.assign(m.frames, std::vector<Isometry3d>(m.parts.size()));
  for (int i = 0; i < m.frames; ++i) {
    const double t = i / m.fps;
    m.timestamps[i] = t;
    auto& P = m.T_world_part[i];
    for (size_t k = 0; k < m.parts.size(); ++k) P[k] = b.rest[k];
    const Isometry3d D = object_at(t);
    for (int k : obj.moved) P[k] = D * b.rest[k];
    const Isometry3d H = hand_at(t);
    const ArmPoses arm = arm_at(H, t);
    P[upper_part] = arm.upper;
    P[fore_part] = arm.fore;
    P[hand_part] = H;
  }

  LogVerbose(source + ": poses " + Fields::Fmt(build_clock.seconds()) + " s");
  // ---- checks on the animated scene
  // The camera inside a part (its box in the part frame, a little margin).
  std::vector<Eigen::AlignedBox3f> bounds;
  for (const auto& p : m.parts) bounds.push_back(p.mesh.Bounds());
  for (int i = 0; i < m.frames; ++i)
    for (size_t k = 0; k < m.parts.size(); ++k) {
      const Eigen::AlignedBox3f& box = bounds[k];
      const Vector3f c = (m.T_world_part[i][k].inverse() * m.T_world_cam.translation()).cast<float>();
      if ((c.array() > box.min().array() - 0.02f).all() && (c.array() < box.max().array() + 0.02f).all())
        throw std::invalid_argument(source + ": field 'camera.position' is inside part '" + m.parts[k].name + "' at frame " + std::to_string(i));
    }
  // The actor starts out of contact.
  m.start_clearance_m = std::numeric_limits<double>::infinity();
  for (int ak : {upper_part, fore_part, hand_part})
    for (size_t k = 0; k < m.parts.size(); ++k) {
      if (m.parts[k].role == "actor") continue;
      const MeshDistance md = MinDistance(m.parts[ak].mesh, m.T_world_part[0][ak], m.parts[k].mesh, m.T_world_part[0][k], 0.5);
      if (md.distance < kMinStartClearance)
        throw std::invalid_argument(source + ": field 'actor.start' puts the " + m.parts[ak].name + " " + Fields::Fmt(md.distance) +
                                    " m from '" + m.parts[k].name + "' at frame 0 (it must start >= " + Fields::Fmt(kMinStartClearance) +
                                    " m from every surface)");
      m.start_clearance_m = std::min(m.start_clearance_m, md.distance);
    }
  // Largest per-frame displacement of any vertex (the trackers' motion budget).
  for (int i = 0; i + 1 < m.frames; ++i)
    for (size_t k = 0; k < m.parts.size(); ++k) {
      const Isometry3d Dk = m.T_world_part[i + 1][k] * m.T_world_part[i][k].inverse();
      if (Dk.isApprox(Isometry3d::Identity(), 1e-12)) continue;
      for (const auto& v : m.parts[k].mesh.vertices) {
        const Vector3d p = m.T_world_part[i][k] * v.cast<double>();
        m.max_step_m = std::max(m.max_step_m, (Dk * p - p).norm());
      }
    }

  LogVerbose(source + ": checks " + Fields::Fmt(build_clock.seconds()) + " s");
  // ---- interaction truth: hand-handle distance per frame, onset/offset, contact points
  InteractionTruth it;
  it.object = obj.object;
  for (int k : obj.moved) it.moved_part_ids.push_back(m.parts[k].id);
  for (int k : obj.handles) it.handle_part_ids.push_back(m.parts[k].id);
  it.hand_part_id = m.parts[hand_part].id;
  it.joint = obj.joint;
  it.hand_distance.assign(m.frames, 0);
  it.contact_points.assign(m.frames, Vector3d::Zero());
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < m.frames; ++i) {
    MeshDistance best;
    best.distance = std::numeric_limits<double>::infinity();
    int best_k = -1;
    for (int k : obj.handles) {
      // Exact below 5 cm (all that onset/offset need), a lower bound beyond.
      const MeshDistance md = MinDistance(m.parts[hand_part].mesh, m.T_world_part[i][hand_part], m.parts[k].mesh, m.T_world_part[i][k], 0.05);
      if (md.distance < best.distance) {
        best = md;
        best_k = k;
      }
    }
    it.hand_distance[i] = best.distance;
    it.contact_points[i] = 0.5 * (best.point_a + best.point_b);
    // In contact, the centre of the patch of hand within 5 mm of the closest distance: the palm
    // lies flat along the bar, so the closest pair alone jumps along the grip (up to 10 cm
    // between frames on the door).
    Vector3d centre;
    if (best.distance < m.contact_threshold &&
        ContactPatchCentre(m.parts[hand_part].mesh, m.T_world_part[i][hand_part], m.parts[best_k].mesh,
                           m.T_world_part[i][best_k], best.distance + 0.005, 0.002, &centre))
      it.contact_points[i] = centre;
  }
  for (int i = 0; i < m.frames; ++i)
    if (it.hand_distance[i] < m.contact_threshold) {
      if (it.onset_frame < 0) it.onset_frame = i;
      it.offset_frame = i;
    }
  if (it.onset_frame >= 0) {
    for (int i = it.onset_frame; i <= it.offset_frame; ++i)
      if (!(it.hand_distance[i] < m.contact_threshold))
        throw std::invalid_argument(source + ": the hand leaves the handle between onset and offset (frame " + std::to_string(i) +
                                    "): the contact interval is not contiguous");
    m.interactions.push_back(std::move(it));
  } else {
    LogWarning(source + ": the hand never reaches the handle within " + std::to_string(m.frames) + " frames (no interaction)");
  }
  LogVerbose(source + ": contact truth " + Fields::Fmt(build_clock.seconds()) + " s");
  return m;
}

}  // namespace cmx::synth
