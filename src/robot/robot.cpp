#include "robot/robot.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "core/check.h"
#include "core/fs.h"
#include "core/json_read.h"

namespace cmx {

using OJson = nlohmann::ordered_json;

void RobotOptions::Check() const {
  CheckOneOf("robot.handle_rule", handle_rule, {"auto", "plane", "near_contact"});
  CheckPositiveUpTo("robot.plane_distance_threshold", plane_distance_threshold, 1.0);
  CheckRange("robot.plane_iterations", plane_iterations, 1, 1000000);
  CheckRange("robot.plane_max_points", plane_max_points, 100, 100000000);
  CheckRange("robot.planar_min_inlier_fraction", planar_min_inlier_fraction, 0.0, 1.0);
  CheckPositiveUpTo("robot.off_plane_min_distance", off_plane_min_distance, 10.0);
  CheckRange("robot.off_plane_max_distance", off_plane_max_distance, off_plane_min_distance, 10.0);
  CheckPositiveUpTo("robot.cluster_tolerance", cluster_tolerance, 1.0);
  CheckRange("robot.min_handle_points", min_handle_points, 3, 1000000);
  CheckPositiveUpTo("robot.contact_radius", contact_radius, 10.0);
  CheckPositiveUpTo("robot.near_contact_radius", near_contact_radius, 10.0);
  CheckPositiveUpTo("robot.cylinder_distance_threshold", cylinder_distance_threshold, 1.0);
  CheckRange("robot.noise_factor", noise_factor, 0.0, 100.0);
  CheckRange("robot.cylinder_normal_weight", cylinder_normal_weight, 0.0, 1.0);
  CheckRange("robot.cylinder_iterations", cylinder_iterations, 1, 1000000);
  CheckPositiveUpTo("robot.cylinder_min_radius", cylinder_min_radius, 10.0);
  CheckRange("robot.cylinder_max_radius", cylinder_max_radius, cylinder_min_radius, 10.0);
  CheckRange("robot.cylinder_min_inlier_fraction", cylinder_min_inlier_fraction, 0.0, 1.0);
  CheckRange("robot.length_percentile", length_percentile, 0.0, 49.0);
  CheckRange("robot.min_frames", min_frames, 3, 1000000);
  CheckRange("robot.trim_frames", trim_frames, 0, 1000000);
  CheckRange("robot.outlier_sigma", outlier_sigma, 1.0, 100.0);
  CheckPositiveUpTo("robot.position_tolerance", position_tolerance, 10.0);
  CheckPositiveUpTo("robot.rotation_tolerance_deg", rotation_tolerance_deg, 180.0);
  CheckRange("robot.prismatic_max_rotation_deg", prismatic_max_rotation_deg, 0.0, 180.0);
  CheckRange("robot.min_motion", min_motion, 0.0, 10.0);
  CheckRange("robot.range_smoothing", range_smoothing, 1, 1001);
  CheckRange("robot.approach_distance", approach_distance, 0.0, 10.0);
  CheckPositiveUpTo("robot.dense_radius", dense_radius, 1.0);
}

namespace {

OJson Vec(const Eigen::Vector3d& v) { return OJson::array({v.x(), v.y(), v.z()}); }

OJson PoseJson(const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  return OJson{{"position", Vec(T.translation())}, {"orientation_xyzw", OJson::array({q.x(), q.y(), q.z(), q.w()})}};
}

Eigen::Vector3d ReadVec(const OJson& j, const std::string& what) {
  if (!j.is_array() || j.size() != 3) throw std::runtime_error(what + ": expected an array of 3 numbers");
  return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
}

std::string Name(const char* stem, int k, const char* ext) { return std::string(stem) + "_" + std::to_string(k) + ext; }

// Grasp frame from the contact point when there is no handle: z along the line of sight,
// x along the joint axis when there is one.
Eigen::Isometry3d ContactFrame(const Eigen::Vector3d& contact, const ArticulationModel& m) {
  Eigen::Vector3d z = contact.norm() > 1e-9 ? contact.normalized() : Eigen::Vector3d::UnitZ();
  Eigen::Vector3d x = m.axis.norm() > 0.5 ? m.axis : Eigen::Vector3d::UnitX();
  x -= z * z.dot(x);
  if (x.norm() < 1e-6) x = z.unitOrthogonal();
  x.normalize();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = z.cross(x);
  T.linear().col(2) = z;
  T.translation() = contact;
  return T;
}

}  // namespace

PointCloud SelectNear(const PointCloud& dense, const PointCloud& segment, double radius, const Eigen::Vector3d& centre,
                      double centre_radius) {
  const auto cell_of = [&](const Eigen::Vector3f& p) {
    return Eigen::Vector3i(static_cast<int>(std::floor(p.x() / radius)), static_cast<int>(std::floor(p.y() / radius)),
                           static_cast<int>(std::floor(p.z() / radius)));
  };
  const auto key = [](const Eigen::Vector3i& c) {
    return (static_cast<uint64_t>(static_cast<uint32_t>(c.x()) & 0x1FFFFF) << 42) |
           (static_cast<uint64_t>(static_cast<uint32_t>(c.y()) & 0x1FFFFF) << 21) |
           static_cast<uint64_t>(static_cast<uint32_t>(c.z()) & 0x1FFFFF);
  };
  std::unordered_map<uint64_t, std::vector<int>> grid;
  for (size_t i = 0; i < segment.size(); ++i) grid[key(cell_of(segment.points[i]))].push_back(static_cast<int>(i));
  const float r2 = static_cast<float>(radius * radius);
  PointCloud out;
  for (size_t i = 0; i < dense.size(); ++i) {
    const Eigen::Vector3f& p = dense.points[i];
    const Eigen::Vector3i c = cell_of(p);
    bool near = centre_radius > 0 && (p.cast<double>() - centre).norm() <= centre_radius;
    for (int dx = -1; dx <= 1 && !near; ++dx) {
      for (int dy = -1; dy <= 1 && !near; ++dy) {
        for (int dz = -1; dz <= 1 && !near; ++dz) {
          const auto it = grid.find(key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == grid.end()) continue;
          for (int j : it->second) {
            if ((segment.points[j] - p).squaredNorm() <= r2) {
              near = true;
              break;
            }
          }
        }
      }
    }
    if (near) out.push_back_from(dense, i);
  }
  return out;
}

RobotResult AnalyzeInteraction(const RobotInput& input, const RobotOptions& options) {
  options.Check();
  if (input.motions.size() != input.timestamps.size()) {
    std::ostringstream s;
    s << "robot: " << input.motions.size() << " poses but " << input.timestamps.size() << " timestamps";
    throw std::invalid_argument(s.str());
  }
  if (input.segment.points.size() != input.segment.normals.size()) {
    throw std::invalid_argument("robot: the object segment needs a normal per point");
  }
  RobotResult r;
  r.onset_frame = input.onset_frame;
  r.offset_frame = input.offset_frame;
  r.timestamps = input.timestamps;
  r.contact_point = input.contact_point;
  r.articulation = FitArticulation(input.motions, input.contact_point, options);
  if (input.dense.points.size() != input.dense.normals.size()) {
    throw std::invalid_argument("robot: the dense cloud needs a normal per point");
  }
  try {
    if (!input.dense.empty()) {
      // Around the segment, and around the grasp: the segment can miss the handle (its points
      // leave the motion inliers when the hand covers them).
      const PointCloud near =
          SelectNear(input.dense, input.segment, options.dense_radius, input.contact_point, options.near_contact_radius);
      r.grasp = DetectHandle(near.points, near.normals, input.contact_point, options);
      r.grasp_from_dense = true;
      if (r.grasp.rule == "plane_outliers") ExtendAlongAxis(input.dense.points, options, &r.grasp);
    } else {
      r.grasp = DetectHandle(input.segment.points, input.segment.normals, input.contact_point, options);
    }
    r.has_grasp = true;
  } catch (const std::runtime_error& e) {
    if (options.require_handle) throw;
    r.grasp_error = e.what();
  }
  const Eigen::Isometry3d T_cam_grasp = r.has_grasp ? r.grasp.T_cam_grasp : ContactFrame(input.contact_point, r.articulation);
  const bool joint = r.articulation.type != "free";
  for (size_t t = 0; t < input.motions.size(); ++t) {
    r.grasp_observed.push_back({input.timestamps[t], input.motions[t] * T_cam_grasp});
    const Eigen::Isometry3d M = joint ? JointMotion(r.articulation, r.articulation.values_smoothed[t]) : input.motions[t];
    r.grasp_model.push_back({input.timestamps[t], M * T_cam_grasp});
  }
  return r;
}

OJson WaypointsJson(const std::vector<StampedPose>& poses) {
  OJson list = OJson::array();
  for (const StampedPose& p : poses) {
    OJson w = PoseJson(p.pose);
    w["t"] = p.timestamp;
    list.push_back(w);
  }
  return list;
}

OJson RobotResultToJson(int k, const RobotResult& r) {
  const ArticulationModel& m = r.articulation;
  OJson j;
  j["interaction"] = k;
  j["onset_frame"] = r.onset_frame;
  j["offset_frame"] = r.offset_frame;
  j["onset_time"] = r.timestamps.empty() ? 0.0 : r.timestamps.front();
  j["offset_time"] = r.timestamps.empty() ? 0.0 : r.timestamps.back();
  j["contact_point"] = Vec(r.contact_point);
  if (r.has_grasp) {
    const GraspPrimitive& g = r.grasp;
    j["grasp"] = OJson{{"rule", g.rule},
                       {"shape", "cylinder"},
                       {"center", Vec(g.cylinder.point)},
                       {"axis", Vec(g.cylinder.axis)},
                       {"radius", g.cylinder.radius},
                       {"length", g.cylinder.length},
                       {"pose", PoseJson(g.T_cam_grasp)},
                       {"approach", Vec(g.approach)},
                       {"rms_residual", g.cylinder.rms},
                       {"refined", g.cylinder.refined},
                       {"inliers", g.cylinder.inliers.size()},
                       {"candidates", g.handle_candidates},
                       {"segment_points", g.segment_points},
                       {"plane", g.rule == "plane_outliers" ? OJson::array({g.plane[0], g.plane[1], g.plane[2], g.plane[3]}) : OJson()},
                       {"plane_inlier_fraction", g.plane_inlier_fraction},
                       {"plane_noise_sigma", g.plane_noise_sigma},
                       {"cylinder_seed", g.cylinder.seed},
                       {"cylinder_threshold", g.cylinder.threshold},
                       {"from_dense_cloud", r.grasp_from_dense}};
  } else {
    j["grasp"] = nullptr;
    j["grasp_error"] = r.grasp_error;
  }
  const bool revolute = m.type == "revolute";
  OJson a{{"type", m.type}};
  if (m.type != "free") {
    a["axis"] = Vec(m.axis);
    if (revolute) a["point"] = Vec(m.point);
    a["range"] = OJson::array({m.range_lo, m.range_hi});
    a["unit"] = revolute ? "rad" : "m";
    if (revolute) a["range_deg"] = OJson::array({m.range_lo * 180 / M_PI, m.range_hi * 180 / M_PI});
    a["values"] = m.values;
    a["values_smoothed"] = m.values_smoothed;
    a["inlier"] = m.inlier;
    a["position_residual"] = m.position_residual;
    a["rotation_residual_deg"] = m.rotation_residual_deg;
  }
  a["rms_position"] = m.rms_position;
  a["rms_rotation_deg"] = m.rms_rotation_deg;
  a["confidence"] = m.confidence;
  a["reason"] = m.reason;
  a["noise_position"] = m.noise_position;
  a["noise_rotation_deg"] = m.noise_rotation_deg;
  a["position_tolerance"] = m.position_tolerance;
  a["rotation_tolerance_deg"] = m.rotation_tolerance_deg;
  a["max_rotation_deg"] = m.max_rotation_deg;
  a["max_displacement"] = m.max_displacement;
  const auto fit = [](const JointFitSummary& f) {
    return OJson{{"valid", f.valid}, {"rms_position", f.rms_position}, {"rms_rotation_deg", f.rms_rotation_deg},
                 {"score", f.score}, {"inlier_frames", f.inlier_frames}};
  };
  a["candidates"] = OJson{{"revolute", fit(m.revolute)}, {"prismatic", fit(m.prismatic)}};
  j["articulation"] = a;
  j["grasp_frame_source"] = r.has_grasp ? "handle" : "contact_point";
  j["files"] = OJson{{"grasp_trajectory", Name("grasp", k, ".txt")},
                     {"grasp_model_trajectory", Name("grasp", k, "_model.txt")},
                     {"waypoints", Name("waypoints", k, ".json")},
                     {"action_graph", Name("action_graph", k, ".json")}};
  return j;
}

OJson ActionGraphJson(int k, const RobotResult& r, const RobotOptions& options) {
  const ArticulationModel& m = r.articulation;
  const double t0 = r.timestamps.empty() ? 0.0 : r.timestamps.front();
  const double t1 = r.timestamps.empty() ? 0.0 : r.timestamps.back();
  const Eigen::Isometry3d grasp_pose = r.grasp_model.empty() ? Eigen::Isometry3d::Identity() : r.grasp_model.front().pose;
  const Eigen::Isometry3d release_pose = r.grasp_model.empty() ? Eigen::Isometry3d::Identity() : r.grasp_model.back().pose;
  // Pre-grasp / retreat: backed off along the gripper's approach axis (z of the grasp frame).
  const auto backed_off = [&](const Eigen::Isometry3d& T) {
    Eigen::Isometry3d B = T;
    B.translation() -= options.approach_distance * T.linear().col(2);
    return B;
  };
  OJson nodes = OJson::array();
  nodes.push_back(OJson{{"id", "approach"}, {"action", "approach"}, {"time", t0},
                        {"target", PoseJson(backed_off(grasp_pose))}, {"approach_distance", options.approach_distance}});
  OJson grasp{{"id", "grasp"}, {"action", "grasp"}, {"frame", r.onset_frame}, {"time", t0}, {"pose", PoseJson(grasp_pose)}};
  if (r.has_grasp) {
    grasp["primitive"] = OJson{{"shape", "cylinder"}, {"rule", r.grasp.rule}, {"center", Vec(r.grasp.cylinder.point)},
                               {"axis", Vec(r.grasp.cylinder.axis)}, {"radius", r.grasp.cylinder.radius},
                               {"length", r.grasp.cylinder.length}};
  } else {
    grasp["primitive"] = nullptr;
    grasp["at_contact_point"] = Vec(r.contact_point);
  }
  nodes.push_back(grasp);
  OJson joint{{"type", m.type}};
  if (m.type != "free") {
    joint["axis"] = Vec(m.axis);
    if (m.type == "revolute") joint["point"] = Vec(m.point);
    joint["range"] = OJson::array({m.range_lo, m.range_hi});
    joint["unit"] = m.type == "revolute" ? "rad" : "m";
  }
  joint["confidence"] = m.confidence;
  nodes.push_back(OJson{{"id", "move"}, {"action", "move"}, {"start_time", t0}, {"end_time", t1}, {"duration", t1 - t0},
                        {"joint", joint}, {"trajectory", Name("grasp", k, "_model.txt")},
                        {"observed_trajectory", Name("grasp", k, ".txt")}, {"waypoints", Name("waypoints", k, ".json")}});
  nodes.push_back(OJson{{"id", "release"}, {"action", "release"}, {"frame", r.offset_frame}, {"time", t1},
                        {"pose", PoseJson(release_pose)}});
  nodes.push_back(OJson{{"id", "retreat"}, {"action", "retreat"}, {"time", t1}, {"target", PoseJson(backed_off(release_pose))}});
  OJson edges = OJson::array();
  edges.push_back(OJson{{"from", "approach"}, {"to", "grasp"}, {"condition", "at_pregrasp"}});
  edges.push_back(OJson{{"from", "grasp"}, {"to", "move"}, {"condition", "contact"}});
  edges.push_back(OJson{{"from", "move"}, {"to", "release"}, {"condition", "joint_range_reached"}});
  edges.push_back(OJson{{"from", "release"}, {"to", "retreat"}, {"condition", "no_contact"}});
  return OJson{{"interaction", k}, {"frame", "camera"}, {"nodes", nodes}, {"edges", edges}};
}

OJson WriteRobotOutputs(const std::string& dir, int k, const RobotResult& result, const RobotOptions& options) {
  WriteTumTrajectory(dir + "/" + Name("grasp", k, ".txt"), result.grasp_observed);
  WriteTumTrajectory(dir + "/" + Name("grasp", k, "_model.txt"), result.grasp_model);
  WriteJsonFile(dir + "/" + Name("waypoints", k, ".json"),
                OJson{{"frame", "camera"},
                      {"source", result.articulation.type == "free" ? "observed" : "articulation_model"},
                      {"grasp_frame_source", result.has_grasp ? "handle" : "contact_point"},
                      {"waypoints", WaypointsJson(result.grasp_model)},
                      {"observed", WaypointsJson(result.grasp_observed)}});
  WriteJsonFile(dir + "/" + Name("action_graph", k, ".json"), ActionGraphJson(k, result, options));
  return RobotResultToJson(k, result);
}

void WriteRobotOutputs(const std::string& dir, const std::vector<RobotResult>& results, const RobotOptions& options) {
  OJson list = OJson::array();
  for (size_t i = 0; i < results.size(); ++i) list.push_back(WriteRobotOutputs(dir, static_cast<int>(i) + 1, results[i], options));
  OJson params;
  RobotOptions copy = options;  // ForEachField hands out mutable references
  copy.ForEachField([&](const char* key, const auto& v, const char*) { params[key] = v; });
  WriteJsonFile(dir + "/robot.json", OJson{{"frame", "camera"}, {"parameters", params}, {"interactions", list}});
}

std::vector<RobotSummary> ReadRobotJson(const std::string& path) {
  const OJson j = ReadJsonFile(path);
  std::vector<RobotSummary> out;
  try {
    size_t k = 0;
    for (const OJson& e : j.at("interactions")) {
      RobotSummary s;
      // Range-checked: get<int>() would silently truncate 4294967299 to 3.
      const std::string where = "interactions[" + std::to_string(k++) + "]";
      s.onset_frame = static_cast<int>(JsonInteger(e.at("onset_frame"), 0, kMaxFrameCount, path, where + ".onset_frame"));
      s.offset_frame = static_cast<int>(JsonInteger(e.at("offset_frame"), 0, kMaxFrameCount, path, where + ".offset_frame"));
      const OJson& g = e.at("grasp");
      s.has_grasp = !g.is_null();
      if (s.has_grasp) {
        s.rule = g.at("rule").get<std::string>();
        s.handle_center = ReadVec(g.at("center"), path + ": grasp.center");
        s.handle_axis = ReadVec(g.at("axis"), path + ": grasp.axis");
        s.handle_radius = g.at("radius").get<double>();
        s.handle_length = g.at("length").get<double>();
      }
      const OJson& a = e.at("articulation");
      s.joint_type = a.at("type").get<std::string>();
      if (s.joint_type != "free") {
        s.joint_axis = ReadVec(a.at("axis"), path + ": articulation.axis");
        if (a.contains("point")) s.joint_point = ReadVec(a.at("point"), path + ": articulation.point");
        s.range_lo = a.at("range").at(0).get<double>();
        s.range_hi = a.at("range").at(1).get<double>();
      }
      s.confidence = a.at("confidence").get<double>();
      out.push_back(s);
    }
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(path + ": malformed robot.json: " + e.what());
  }
  return out;
}

}  // namespace cmx
