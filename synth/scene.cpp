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

namespace cmx::synth {
namespace {

using Eigen::Isometry3d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::Vector3f;
constexpr double kPi = 3.14159265358979323846;
constexpr double kMinStartClearance = 0.05;  // the actor's frame-0 distance to everything [m]

double MinJerk(double tau) {
  tau = std::clamp(tau, 0.0, 1.0);
  return tau * tau * tau * (10 - 15 * tau + 6 * tau * tau);
}

Isometry3d Translation(const Vector3d& t) {
  Isometry3d T = Isometry3d::Identity();
  T.translation() = t;
  return T;
}
Isometry3d RotationAbout(const Vector3d& pivot, const Vector3d& axis, double angle) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  T.translation() = pivot - T.linear() * pivot;
  return T;
}
Isometry3d FromAxes(const Vector3d& x, const Vector3d& y, const Vector3d& z, const Vector3d& origin) {
  Isometry3d T = Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = origin;
  return T;
}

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

constexpr float kPalmHalfLength = 0.045f, kPalmHalfWidth = 0.04f, kPalmHalfThick = 0.0125f;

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

// ---------------------------------------------------------------- parsed pieces

struct ActorSpec {
  Vector3d shoulder, start, end;
  double speed, start_delay, grasp_pause, release_pause, approach_distance, grasp_gap;
  double upper_len, fore_len, upper_r, fore_r;
  Vector3d elbow_pole;
};

struct Builder {
  SceneModel model;
  std::map<std::string, Material> materials;
  std::vector<Isometry3d> rest;  // world-from-part at rest, per part
  std::string file;

  int AddPart(const std::string& name, const std::string& role, const std::string& object, TriMesh mesh,
              const std::string& material, const Isometry3d& T_world_part) {
    for (const auto& p : model.parts)
      if (p.name == name) throw std::invalid_argument(file + ": two parts are named '" + name + "'");
    Part p;
    p.id = static_cast<int>(model.parts.size()) + 1;
    p.name = name;
    p.role = role;
    p.object = object;
    p.mesh = std::move(mesh);
    auto it = materials.find(material);
    if (it == materials.end()) throw std::invalid_argument(file + ": unknown material '" + material + "' (part " + name + ")");
    p.material = it->second;
    p.material.seed = HashKey(model.seed, HashString(name.c_str()));
    model.parts.push_back(std::move(p));
    rest.push_back(T_world_part);
    return static_cast<int>(model.parts.size()) - 1;
  }
};

// What an object builder hands to the animation.
struct ObjectSetup {
  std::string object;
  std::vector<int> moved;    // part indices
  std::vector<int> handles;  // part indices
  Isometry3d T_world_hand_grasp = Isometry3d::Identity();  // palm frame at the grasp, object at rest
  double duration = 1;       // of the whole object motion [s]
  std::function<Isometry3d(double)> delta;  // world motion of the moved parts at time tau [s] in [0, duration]
  JointTruth joint;
};

// Palm frame grasping a bar: `n` the palm normal (palm -> bar), `fingers` the finger direction.
Isometry3d GraspPose(const Vector3d& bar_center, const Vector3d& n, const Vector3d& fingers, double bar_radius,
                     double gap) {
  const Vector3d z = n.normalized();
  const Vector3d x = (fingers - fingers.dot(z) * z).normalized();
  const Vector3d y = z.cross(x);
  return FromAxes(x, y, z, bar_center - z * (kPalmHalfThick + gap + bar_radius));
}

// A bar handle along the part frame's x axis at the origin, with two standoffs towards +y.
TriMesh MakeBarHandle(double length, double radius, double standoff) {
  TriMesh m;
  const float L = static_cast<float>(length), r = static_cast<float>(radius), s = static_cast<float>(standoff);
  m.Append(MakeRod(Vector3f(-L / 2, 0, 0), Vector3f(L / 2, 0, 0), r, 20, true));
  for (float x : {-0.36f * L, 0.36f * L}) m.Append(MakeRod(Vector3f(x, 0, 0), Vector3f(x, s + 0.002f, 0), 0.7f * r, 12, false));
  return m;
}

// ---------------------------------------------------------------- scene types

ObjectSetup BuildDrawer(Builder& b, Fields f, const ActorSpec& actor) {
  const Vector2d pos = f.Vec2("cabinet_position", Vector2d(0, 0));
  Vector3d pull = f.Vec3("pull_direction", Vector3d(0, -1, 0));
  if (std::abs(pull.z()) > 1e-9 || pull.norm() < 1e-9) throw f.Error("pull_direction", "must be a non-zero horizontal vector [x, y, 0]");
  pull.normalize();
  const Vector3d size = f.PositiveVec3("cabinet_size", Vector3d(0.6, 0.5, 0.8));  // width, depth, height
  const double drawer_h = f.Positive("drawer_height", 0.2);
  const double drawer_top = f.Positive("drawer_top", 0.76);
  const double travel = f.Positive("travel", 0.28);
  const double duration = f.Positive("motion_duration", 1.2, 60);
  const double handle_len = f.Positive("handle_length", 0.14), handle_r = f.Positive("handle_radius", 0.01);
  const double standoff = f.Positive("handle_standoff", 0.04);
  const std::string mat_cab = f.Str("cabinet_material", "cabinet"), mat_dr = f.Str("drawer_material", "drawer");
  f.Finish();
  const double W = size.x(), D = size.y(), H = size.z(), t = 0.018;
  if (W < 0.2 || D < 0.2 || H < 0.3) throw f.Error("cabinet_size", "must be at least [0.2, 0.2, 0.3] m");
  if (drawer_top > H - t || drawer_top - drawer_h < t + 0.05) throw f.Error("drawer_top", "puts the drawer slot outside the cabinet (needs drawer_height + 0.068 <= drawer_top <= cabinet height - 0.018)");
  const double drawer_depth = D - t - 0.03;
  if (travel > drawer_depth - 0.05)
    throw f.Error("travel", "is beyond the drawer's limit (drawer depth " + Fields::Fmt(drawer_depth) + " m; travel must be <= " + Fields::Fmt(drawer_depth - 0.05) + ")");
  if (handle_len > W - 0.06) throw f.Error("handle_length", "is wider than the drawer front");

  // Cabinet frame: front face y = 0 facing -y (the pull direction), x across, z up, floor at 0.
  const Vector3d ly = -pull, lz(0, 0, 1), lx = ly.cross(lz);
  const Isometry3d T_world_cab = FromAxes(lx, ly, lz, Vector3d(pos.x(), pos.y(), 0));
  using V = Vector3f;
  const float w = W / 2, d = D, h = H, tt = t;
  TriMesh carcass;
  carcass.Append(MakeBoxMinMax(V(-w, 0, 0), V(-w + tt, d, h)));           // left side
  carcass.Append(MakeBoxMinMax(V(w - tt, 0, 0), V(w, d, h)));             // right side
  carcass.Append(MakeBoxMinMax(V(-w, 0, h - tt), V(w, d, h)));            // top
  carcass.Append(MakeBoxMinMax(V(-w, 0, 0), V(w, d, 0.06f)));             // plinth / bottom
  carcass.Append(MakeBoxMinMax(V(-w, d - tt, 0), V(w, d, h)));            // back
  const float slot_lo = static_cast<float>(drawer_top - drawer_h);
  carcass.Append(MakeBoxMinMax(V(-w, 0, slot_lo - tt), V(w, d, slot_lo)));  // divider under the drawer
  b.AddPart("cabinet", "static", "", std::move(carcass), mat_cab, T_world_cab);

  // Static lower door/front filling the rest of the carcass front, with its own knob.
  TriMesh lower = MakeBoxMinMax(V(-w + 0.003f, -0.02f, 0.062f), V(w - 0.003f, 0, slot_lo - tt - 0.003f));
  lower.Append(MakeRod(V(w - 0.08f, -0.02f, slot_lo - tt - 0.08f), V(w - 0.08f, -0.045f, slot_lo - tt - 0.08f), 0.012f, 12, true));
  b.AddPart("cabinet_lower_door", "static", "", std::move(lower), mat_dr, T_world_cab);

  // Drawer (part frame = cabinet frame at rest): overlay front plus an open box behind it.
  const float in_w = w - tt - 0.004f, top = static_cast<float>(drawer_top), dd = static_cast<float>(drawer_depth);
  TriMesh drawer = MakeBoxMinMax(V(-w + 0.003f, -0.02f, slot_lo + 0.003f), V(w - 0.003f, 0, top - 0.003f));
  const float box_top = top - 0.03f, bt = 0.012f;
  drawer.Append(MakeBoxMinMax(V(-in_w, 0, slot_lo + 0.005f), V(in_w, dd, slot_lo + 0.005f + bt)));  // bottom
  drawer.Append(MakeBoxMinMax(V(-in_w, 0, slot_lo + 0.005f), V(-in_w + bt, dd, box_top)));          // sides
  drawer.Append(MakeBoxMinMax(V(in_w - bt, 0, slot_lo + 0.005f), V(in_w, dd, box_top)));
  drawer.Append(MakeBoxMinMax(V(-in_w, dd - bt, slot_lo + 0.005f), V(in_w, dd, box_top)));          // back
  const int drawer_part = b.AddPart("drawer_box", "object", "drawer", std::move(drawer), mat_dr, T_world_cab);

  // Handle: bar along x, centred on the front, `standoff` in front of it.
  const double zc = drawer_top - drawer_h / 2;
  const Isometry3d T_cab_handle = Translation(Vector3d(0, -0.02 - standoff, zc));
  const int handle_part = b.AddPart("drawer_handle", "object", "drawer", MakeBarHandle(handle_len, handle_r, standoff),
                                    "handle", T_world_cab * T_cab_handle);

  ObjectSetup o;
  o.object = "drawer";
  o.moved = {drawer_part, handle_part};
  o.handles = {handle_part};
  const Vector3d bar_world = T_world_cab * T_cab_handle.translation();
  o.T_world_hand_grasp = GraspPose(bar_world, ly, -lz, handle_r, actor.grasp_gap);
  o.duration = duration;
  o.delta = [=](double tau) { return Translation(pull * travel * MinJerk(tau / duration)); };
  o.joint.type = "prismatic";
  o.joint.axis = pull;
  o.joint.pivot = bar_world;
  o.joint.lo = 0;
  o.joint.hi = travel;
  return o;
}

ObjectSetup BuildDoor(Builder& b, Fields f, const ActorSpec& actor) {
  const Vector2d pos = f.Vec2("door_position", Vector2d(0, 0));  // opening centre (x) and wall front face (y)
  const double width = f.Positive("door_width", 0.8), height = f.Positive("door_height", 2.0);
  const double thick = f.Positive("door_thickness", 0.04);
  const std::string hinge = f.OneOf("hinge_side", "left", {"left", "right"});
  const double angle_deg = f.Num("open_angle_deg", 45);
  const double duration = f.Positive("motion_duration", 2.0, 60);
  const double handle_h = f.Positive("handle_height", 1.0), handle_len = f.Positive("handle_length", 0.12);
  const double handle_r = f.Positive("handle_radius", 0.011), standoff = f.Positive("handle_standoff", 0.05);
  const double inset = f.NumIn("handle_inset", 0.07, 0, 10);
  const Vector3d wall = f.PositiveVec3("wall_size", Vector3d(3.0, 0.12, 2.4));  // width, thickness, height
  const double room_depth = f.Positive("room_depth", 1.5);
  const std::string mat_door = f.Str("door_material", "door"), mat_wall = f.Str("wall_material", "wall");
  f.Finish();
  if (!(angle_deg > 0 && angle_deg <= 150)) throw f.Error("open_angle_deg", "must be in (0, 150] degrees: beyond that the door hits the wall (got " + Fields::Fmt(angle_deg) + ")");
  if (width < 0.3 || width > wall.x() - 0.2) throw f.Error("door_width", "must be in [0.3, wall width - 0.2] m");
  if (height > wall.z() - 0.05) throw f.Error("door_height", "must be below the wall height - 0.05 m");
  if (handle_h < 0.1 || handle_h > height - 0.1) throw f.Error("handle_height", "must be on the door (0.1 m from its ends)");
  if (inset + handle_len > width - 0.05) throw f.Error("handle_inset", "puts the handle off the door");

  const double x0 = pos.x() - width / 2, x1 = pos.x() + width / 2, yf = pos.y();
  const float wx0 = static_cast<float>(pos.x() - wall.x() / 2), wx1 = static_cast<float>(pos.x() + wall.x() / 2);
  using V = Vector3f;
  const float fy = static_cast<float>(yf), ft = static_cast<float>(yf + wall.y()), wh = static_cast<float>(wall.z());
  TriMesh w;
  w.Append(MakeBoxMinMax(V(wx0, fy, 0), V(static_cast<float>(x0), ft, wh)));
  w.Append(MakeBoxMinMax(V(static_cast<float>(x1), fy, 0), V(wx1, ft, wh)));
  w.Append(MakeBoxMinMax(V(static_cast<float>(x0), fy, static_cast<float>(height)), V(static_cast<float>(x1), ft, wh)));
  b.AddPart("wall", "static", "", std::move(w), mat_wall, Isometry3d::Identity());
  // The room behind the opening (seen through it once the door opens).
  b.AddPart("back_wall", "static", "", MakeBoxMinMax(V(wx0, ft + static_cast<float>(room_depth), 0), V(wx1, ft + static_cast<float>(room_depth) + 0.1f, wh)),
            "wall2", Isometry3d::Identity());

  // Door frame: origin on the hinge axis at the floor, axes = world axes at rest. The panel
  // spans towards +x (left hinge) or -x (right hinge); y from the wall's front face inwards.
  const bool left = hinge == "left";
  const double sgn = left ? 1 : -1;
  const Vector3d pivot(left ? x0 : x1, yf, 0);
  const Isometry3d T_world_door = Translation(pivot);
  const float pw = static_cast<float>(width - 0.006), pt = static_cast<float>(thick);
  TriMesh panel = left ? MakeBoxMinMax(V(0.003f, 0, 0.005f), V(0.003f + pw, pt, static_cast<float>(height - 0.005)))
                       : MakeBoxMinMax(V(-0.003f - pw, 0, 0.005f), V(-0.003f, pt, static_cast<float>(height - 0.005)));
  const int door_part = b.AddPart("door_panel", "object", "door", std::move(panel), mat_door, T_world_door);
  const double hx = sgn * (width - inset - handle_len / 2);
  const Isometry3d T_door_handle = Translation(Vector3d(hx, -standoff, handle_h));
  const int handle_part = b.AddPart("door_handle", "object", "door", MakeBarHandle(handle_len, handle_r, standoff), "handle",
                                    T_world_door * T_door_handle);

  ObjectSetup o;
  o.object = "door";
  o.moved = {door_part, handle_part};
  o.handles = {handle_part};
  const Vector3d bar_world = (T_world_door * T_door_handle).translation();
  o.T_world_hand_grasp = GraspPose(bar_world, Vector3d(0, 1, 0), Vector3d(0, 0, -1), handle_r, actor.grasp_gap);
  o.duration = duration;
  // Opening towards the camera side (-y): about -z for a left hinge, +z for a right one.
  const Vector3d axis(0, 0, left ? -1.0 : 1.0);
  const double angle = angle_deg * kPi / 180;
  o.delta = [=](double tau) { return RotationAbout(pivot, axis, angle * MinJerk(tau / duration)); };
  o.joint.type = "revolute";
  o.joint.axis = axis;
  o.joint.pivot = pivot;
  o.joint.lo = 0;
  o.joint.hi = angle;
  return o;
}

std::vector<Eigen::Vector2f> PitcherProfile(double height, double radius) {
  // (radius, z) from the base to the lip: base, belly, neck, lip (smooth cosine blends).
  const double keys[][2] = {{0.0, 0.86}, {0.35, 1.0}, {0.80, 0.74}, {1.0, 0.84}};
  std::vector<Eigen::Vector2f> p;
  const int n = 24;
  for (int i = 0; i <= n; ++i) {
    const double zt = static_cast<double>(i) / n;
    int k = 0;
    while (k < 2 && zt > keys[k + 1][0]) ++k;
    const double a = (zt - keys[k][0]) / (keys[k + 1][0] - keys[k][0]);
    const double blend = 0.5 - 0.5 * std::cos(kPi * a);
    const double r = keys[k][1] + (keys[k + 1][1] - keys[k][1]) * blend;
    p.emplace_back(static_cast<float>(radius * r), static_cast<float>(height * zt));
  }
  return p;
}

ObjectSetup BuildPitcher(Builder& b, Fields f, const ActorSpec& actor) {
  const Vector2d table_pos = f.Vec2("table_position", Vector2d(0, 0));
  const Vector3d table = f.PositiveVec3("table_size", Vector3d(1.2, 0.7, 0.75));  // width (x), depth (y), height
  const Vector2d pos = f.Vec2("pitcher_position", Vector2d(0, 0));
  const double yaw_deg = f.Num("pitcher_yaw_deg", 0);
  const double height = f.Positive("pitcher_height", 0.22), radius = f.Positive("pitcher_radius", 0.07);
  const double clearance = f.Positive("handle_clearance", 0.035), handle_r = f.Positive("handle_radius", 0.011);
  const double lift = f.NumIn("lift_height", 0.12, 0, 1);
  const double turn_deg = f.Num("turn_angle_deg", 180);
  const Vector2d place = f.Vec2("place_offset", Vector2d(0, 0));
  const double t_lift = f.Positive("lift_duration", 0.6, 60), t_turn = f.Positive("turn_duration", 1.8, 60);
  const double t_lower = f.Positive("lower_duration", 0.6, 60);
  const std::string mat_table = f.Str("table_material", "table"), mat_pitcher = f.Str("pitcher_material", "pitcher");
  f.Finish();
  if (!(std::abs(turn_deg) <= 180)) throw f.Error("turn_angle_deg", "must be in [-180, 180] degrees (got " + Fields::Fmt(turn_deg) + ")");
  if (height < 0.05 || radius < 0.02) throw f.Error("pitcher_height", "and pitcher_radius must be at least 0.05 / 0.02 m");
  const double hx = table.x() / 2, hy = table.y() / 2, H = table.z();
  if (std::abs(pos.x() - table_pos.x()) > hx - radius || std::abs(pos.y() - table_pos.y()) > hy - radius)
    throw f.Error("pitcher_position", "is not on the table top");

  using V = Vector3f;
  const Isometry3d T_world_table = Translation(Vector3d(table_pos.x(), table_pos.y(), 0));
  TriMesh tm = MakeBoxMinMax(V(-hx, -hy, H - 0.03f), V(hx, hy, H));
  for (float sx : {-1.f, 1.f})
    for (float sy : {-1.f, 1.f}) {
      const float cx = sx * static_cast<float>(hx - 0.06), cy = sy * static_cast<float>(hy - 0.06);
      tm.Append(MakeBoxMinMax(V(cx - 0.025f, cy - 0.025f, 0), V(cx + 0.025f, cy + 0.025f, H - 0.03f)));
    }
  b.AddPart("table", "static", "", std::move(tm), mat_table, T_world_table);

  // Pitcher frame: axis = z, base at z = 0, handle towards +x.
  Isometry3d T_world_pitcher = Translation(Vector3d(pos.x(), pos.y(), H));
  T_world_pitcher.linear() = Eigen::AngleAxisd(yaw_deg * kPi / 180, Vector3d::UnitZ()).toRotationMatrix();
  const auto profile = PitcherProfile(height, radius);
  const int body_part = b.AddPart("pitcher_body", "object", "pitcher", MakeRevolution(profile, 48), mat_pitcher, T_world_pitcher);
  const double bar_x = radius + clearance + handle_r;
  const double z0 = 0.30 * height, z1 = 0.75 * height;
  auto r_at = [&](double z) {
    const int i = std::clamp(static_cast<int>(std::lround(z / height * 24)), 0, 24);
    return static_cast<double>(profile[i].x());
  };
  TriMesh handle = MakeRod(V(static_cast<float>(bar_x), 0, static_cast<float>(z0)), V(static_cast<float>(bar_x), 0, static_cast<float>(z1)),
                           static_cast<float>(handle_r), 16, true);
  for (double z : {z0, z1})
    handle.Append(MakeRod(V(static_cast<float>(r_at(z) - 0.006), 0, static_cast<float>(z)), V(static_cast<float>(bar_x), 0, static_cast<float>(z)),
                          static_cast<float>(0.85 * handle_r), 12, true));
  const int handle_part = b.AddPart("pitcher_handle", "object", "pitcher", std::move(handle), mat_pitcher, T_world_pitcher);

  // Grasp: palm outside the bar facing the body (-x), fingers along -y, bar along the palm's y.
  const Eigen::Matrix3d R = T_world_pitcher.linear();
  const Vector3d bar_center = T_world_pitcher * Vector3d(bar_x, 0, 0.5 * (z0 + z1));
  ObjectSetup o;
  o.object = "pitcher";
  o.moved = {body_part, handle_part};
  o.handles = {handle_part};
  o.T_world_hand_grasp = GraspPose(bar_center, -R.col(0), -R.col(1), handle_r, actor.grasp_gap);
  // Turning over: about the forearm direction (horizontal, along the fingers) through the
  // handle, so the hand mostly rotates in place (pronation) while the body swings over.
  const Vector3d axis = turn_deg >= 0 ? Vector3d(-R.col(1)) : Vector3d(R.col(1));
  const double angle = std::abs(turn_deg) * kPi / 180;
  std::vector<Vector3d> verts;
  for (int p : {body_part, handle_part})
    for (const auto& v : b.model.parts[p].mesh.vertices) verts.push_back(T_world_pitcher * v.cast<double>());
  auto min_z = [&](const Isometry3d& T) {
    double m = std::numeric_limits<double>::infinity();
    for (const auto& v : verts) m = std::min(m, (T * v).z());
    return m;
  };
  double lowest = min_z(Isometry3d::Identity());
  for (int i = 1; i <= 60; ++i) lowest = std::min(lowest, min_z(RotationAbout(bar_center, axis, angle * i / 60.0)));
  const double lift_used = std::max(lift, H + 0.03 - lowest);  // clear the table while turning
  const Isometry3d turned = RotationAbout(bar_center, axis, angle);
  const double drop = H - min_z(turned);  // rests on the table after the turn
  // The final placement must stay on the table top.
  for (const auto& v : verts) {
    const Vector3d q = turned * v + Vector3d(place.x(), place.y(), drop);
    if (std::abs(q.x() - table_pos.x()) > hx || std::abs(q.y() - table_pos.y()) > hy)
      throw f.Error("place_offset", "puts the pitcher (partly) off the table after the turn");
  }
  o.duration = t_lift + t_turn + t_lower;
  o.delta = [=](double tau) {
    if (tau < t_lift) return Translation(Vector3d(0, 0, lift_used * MinJerk(tau / t_lift)));
    if (tau < t_lift + t_turn)
      return Isometry3d(Translation(Vector3d(0, 0, lift_used)) * RotationAbout(bar_center, axis, angle * MinJerk((tau - t_lift) / t_turn)));
    const double s = MinJerk((tau - t_lift - t_turn) / t_lower);
    return Isometry3d(Translation(Vector3d(place.x() * s, place.y() * s, lift_used + (drop - lift_used) * s)) * turned);
  };
  o.joint.type = "free";
  o.joint.axis = axis;
  o.joint.pivot = bar_center;
  o.joint.lo = 0;
  o.joint.hi = angle;
  return o;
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
