// The objects of the scene types: parts, meshes, articulation and grasp of the drawer, the door
// and the pitcher (synth/scene_objects.h).
#include "synth/scene_objects.h"

#include <cmath>

namespace cmx::synth::detail {
namespace {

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

}  // namespace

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

}  // namespace cmx::synth::detail
