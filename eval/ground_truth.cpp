#include "eval/ground_truth.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "core/fs.h"
#include "core/image_io.h"
#include "core/json_read.h"
#include "core/options.h"

namespace cmx {
namespace {

[[noreturn]] void Fail(const std::string& file, const std::string& what) {
  throw std::runtime_error(file + ": " + what);
}

const Json& Need(const Json& j, const char* key, const std::string& file, const std::string& where = "") {
  if (!j.is_object() || !j.contains(key)) Fail(file, "missing key \"" + std::string(key) + "\"" + (where.empty() ? "" : " in " + where));
  return j.at(key);
}

double NumberAt(const Json& j, const char* key, const std::string& file, const std::string& where = "") {
  const Json& v = Need(j, key, file, where);
  if (!v.is_number()) Fail(file, "\"" + std::string(key) + "\"" + (where.empty() ? "" : " in " + where) + " must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) Fail(file, "\"" + std::string(key) + "\" is not finite");
  return d;
}

// Range-checked: get<int>() would silently truncate 4294967456 to 160.
int IntAt(const Json& j, const char* key, const std::string& file, const std::string& where = "",
          int64_t lo = std::numeric_limits<int>::min(), int64_t hi = std::numeric_limits<int>::max()) {
  const Json& v = Need(j, key, file, where);
  return static_cast<int>(JsonInteger(v, lo, hi, file, where.empty() ? key : where + "." + key));
}

Eigen::Vector3d Vec3(const Json& v, const std::string& file, const std::string& what) {
  if (!v.is_array() || v.size() != 3) Fail(file, what + " must be an array of 3 numbers");
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) {
    if (!v[i].is_number()) Fail(file, what + " must be an array of 3 numbers");
    out[i] = v[i].get<double>();
  }
  return out;
}

// 16 numbers, row-major; the rotation block is re-orthonormalised so that small rounding in the
// file does not show up as a rotation error.
Eigen::Isometry3d Pose16(const Json& v, const std::string& file, const std::string& what) {
  if (!v.is_array() || v.size() != 16) Fail(file, what + " must be an array of 16 numbers (row-major 4x4)");
  Eigen::Matrix4d M;
  for (int i = 0; i < 16; ++i) {
    if (!v[i].is_number()) Fail(file, what + " must be an array of 16 numbers (row-major 4x4)");
    M(i / 4, i % 4) = v[i].get<double>();
  }
  if (!M.allFinite()) Fail(file, what + " holds non-finite values");
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-3 || R.determinant() < 0)
    Fail(file, what + " is not a rigid transform (rotation block not orthonormal)");
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = svd.matrixU() * svd.matrixV().transpose();
  T.translation() = M.topRightCorner<3, 1>();
  return T;
}

std::string Frame6(int frame) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d", frame);
  return buf;
}

}  // namespace

const GtPart* GroundTruth::FindPart(int id) const {
  for (const GtPart& p : parts)
    if (p.id == id) return &p;
  return nullptr;
}

Eigen::Isometry3d GroundTruth::PartMotionCam(const GtPart& part, int frame_a, int frame_b) const {
  const Eigen::Isometry3d& A = part.T_world_part.at(static_cast<size_t>(frame_a));
  const Eigen::Isometry3d& B = part.T_world_part.at(static_cast<size_t>(frame_b));
  return T_world_cam.inverse() * B * A.inverse() * T_world_cam;
}

std::string GtLabelPath(const std::string& seq_dir, int frame) { return seq_dir + "/groundtruth/labels/" + Frame6(frame) + ".png"; }
std::string GtDepthPath(const std::string& seq_dir, int frame) { return seq_dir + "/groundtruth/depth/" + Frame6(frame) + ".exr"; }

GroundTruth LoadGroundTruth(const std::string& seq_dir) {
  GroundTruth gt;
  gt.folder = seq_dir + "/groundtruth";
  if (!IsDirectory(gt.folder))
    throw std::runtime_error(seq_dir + ": no groundtruth/ folder (eval needs a sequence made by cmx synth; captured sequences have no ground truth)");

  // parts.json
  const std::string parts_file = gt.folder + "/parts.json";
  if (!PathExists(parts_file)) Fail(parts_file, "missing");
  const Json pj = ReadJsonFile(parts_file);
  if (pj.contains("scene") && pj["scene"].is_string()) gt.scene = pj["scene"].get<std::string>();
  gt.frames = IntAt(pj, "frames", parts_file, "", 1, kMaxFrameCount);
  if (pj.contains("fps")) gt.fps = NumberAt(pj, "fps", parts_file);
  const Json& ts = Need(pj, "timestamps", parts_file);
  if (!ts.is_array() || static_cast<int>(ts.size()) != gt.frames)
    Fail(parts_file, "\"timestamps\" must hold one number per frame (" + std::to_string(gt.frames) + ")");
  for (const Json& t : ts) {
    if (!t.is_number()) Fail(parts_file, "\"timestamps\" must hold numbers");
    gt.timestamps.push_back(JsonNumber(t, parts_file, "timestamps[]"));
  }
  const Json& parts = Need(pj, "parts", parts_file);
  if (!parts.is_array()) Fail(parts_file, "\"parts\" must be an array");
  for (size_t k = 0; k < parts.size(); ++k) {
    const Json& p = parts[k];
    const std::string where = "parts[" + std::to_string(k) + "]";
    GtPart part;
    part.id = IntAt(p, "id", parts_file, where);
    if (part.id <= 0 || part.id > 65535) Fail(parts_file, where + ": id must be in [1, 65535] (0 means nothing hit)");
    if (gt.FindPart(part.id)) Fail(parts_file, where + ": duplicate part id " + std::to_string(part.id));
    part.name = JsonStringOr(p, "name", "", parts_file, where);
    part.role = JsonString(Need(p, "role", parts_file, where), parts_file, where + ".role");
    if (part.role != "actor" && part.role != "object" && part.role != "static")
      Fail(parts_file, where + ": role must be actor | object | static (got \"" + part.role + "\")");
    part.object = JsonStringOr(p, "object", "", parts_file, where);
    const Json& poses = Need(p, "T_world_part", parts_file, where);
    if (!poses.is_array() || static_cast<int>(poses.size()) != gt.frames)
      Fail(parts_file, where + ": T_world_part must hold one pose per frame (" + std::to_string(gt.frames) + ")");
    for (size_t f = 0; f < poses.size(); ++f)
      part.T_world_part.push_back(Pose16(poses[f], parts_file, where + ".T_world_part[" + std::to_string(f) + "]"));
    gt.parts.push_back(std::move(part));
  }

  // camera.json (the sequence's camera fields plus T_world_cam)
  const std::string cam_file = gt.folder + "/camera.json";
  if (!PathExists(cam_file)) Fail(cam_file, "missing");
  const Json cj = ReadJsonFile(cam_file);
  gt.camera.width = IntAt(cj, "width", cam_file, "", 1, kMaxImageSide);
  gt.camera.height = IntAt(cj, "height", cam_file, "", 1, kMaxImageSide);
  gt.camera.fx = NumberAt(cj, "fx", cam_file);
  gt.camera.fy = NumberAt(cj, "fy", cam_file);
  gt.camera.cx = NumberAt(cj, "cx", cam_file);
  gt.camera.cy = NumberAt(cj, "cy", cam_file);
  if (cj.contains("depth_scale")) gt.camera.depth_scale = NumberAt(cj, "depth_scale", cam_file);
  if (gt.camera.width <= 0 || gt.camera.height <= 0 || !(gt.camera.fx > 0) || !(gt.camera.fy > 0))
    Fail(cam_file, "width, height, fx, fy must be > 0");
  gt.T_world_cam = Pose16(Need(cj, "T_world_cam", cam_file), cam_file, "T_world_cam");

  // interactions.json
  const std::string int_file = gt.folder + "/interactions.json";
  if (!PathExists(int_file)) Fail(int_file, "missing");
  const Json ij = ReadJsonFile(int_file);
  if (ij.contains("contact_threshold")) gt.contact_threshold = NumberAt(ij, "contact_threshold", int_file);
  const Json& ints = Need(ij, "interactions", int_file);
  if (!ints.is_array()) Fail(int_file, "\"interactions\" must be an array");
  for (size_t k = 0; k < ints.size(); ++k) {
    const Json& in = ints[k];
    const std::string where = "interactions[" + std::to_string(k) + "]";
    GtInteraction it;
    it.object = JsonStringOr(in, "object", "", int_file, where);
    const Json& moved = Need(in, "moved_part_ids", int_file, where);
    if (!moved.is_array() || moved.empty()) Fail(int_file, where + ": moved_part_ids must be a non-empty array of part ids");
    for (const Json& id : moved) {
      // Range-checked before narrowing: get<int>() would turn 4294967297 into part 1.
      const bool id16 = id.is_number_unsigned() ? id.get<uint64_t>() <= 65535
                                                : id.is_number_integer() && id.get<int64_t>() >= 0 && id.get<int64_t>() <= 65535;
      if (!id16 || !gt.FindPart(id.get<int>()))
        Fail(int_file, where + ": moved part id " + id.dump() + " is not in parts.json");
      it.moved_part_ids.push_back(id.get<int>());
    }
    it.onset_frame = IntAt(in, "onset_frame", int_file, where);
    it.offset_frame = IntAt(in, "offset_frame", int_file, where);
    if (it.onset_frame < 0 || it.offset_frame < it.onset_frame || it.offset_frame >= gt.frames)
      Fail(int_file, where + ": need 0 <= onset_frame <= offset_frame < frames (got " + std::to_string(it.onset_frame) +
                         ", " + std::to_string(it.offset_frame) + ")");
    if (in.contains("contact_points_world")) {
      const Json& cp = in.at("contact_points_world");
      if (!cp.is_array() || static_cast<int>(cp.size()) != it.offset_frame - it.onset_frame + 1)
        Fail(int_file, where + ": contact_points_world must hold one point per frame in contact (" +
                           std::to_string(it.offset_frame - it.onset_frame + 1) + ")");
      for (const Json& p : cp) it.contact_points_world.push_back(Vec3(p, int_file, where + ".contact_points_world[]"));
    }
    if (in.contains("joint")) {
      const Json& jt = in.at("joint");
      it.joint.type = JsonStringOr(jt, "type", "", int_file, where + ".joint");
      if (jt.contains("axis")) it.joint.axis = Vec3(jt.at("axis"), int_file, where + ".joint.axis");
      if (jt.contains("pivot")) it.joint.pivot = Vec3(jt.at("pivot"), int_file, where + ".joint.pivot");
      if (jt.contains("range") && jt.at("range").is_array() && jt.at("range").size() == 2) {
        it.joint.range_lo = JsonNumber(jt.at("range")[0], int_file, where + ".joint.range[0]");
        it.joint.range_hi = JsonNumber(jt.at("range")[1], int_file, where + ".joint.range[1]");
      }
    }
    gt.interactions.push_back(std::move(it));
  }
  return gt;
}

ModelPointTruth ComputeModelPointTruth(const GroundTruth& gt, const std::vector<Eigen::Vector2i>& pixels,
                                       const LabelImage& labels, const DepthImage& depth, int reference_frame) {
  if (reference_frame < 0 || reference_frame >= gt.frames)
    throw std::runtime_error("reference frame " + std::to_string(reference_frame) + " outside the ground truth's " +
                             std::to_string(gt.frames) + " frames");
  if (labels.width != depth.width || labels.height != depth.height)
    throw std::runtime_error("ground-truth labels and depth of frame " + std::to_string(reference_frame) + " differ in size");
  if (labels.width != gt.camera.width || labels.height != gt.camera.height)
    throw std::runtime_error("ground-truth images of frame " + std::to_string(reference_frame) + " are " +
                             std::to_string(labels.width) + "x" + std::to_string(labels.height) + ", camera.json says " +
                             std::to_string(gt.camera.width) + "x" + std::to_string(gt.camera.height));
  // Part id -> index (ids are at most 16 bit).
  std::vector<int> index_of_id(65536, -1);
  for (size_t k = 0; k < gt.parts.size(); ++k) index_of_id[static_cast<size_t>(gt.parts[k].id)] = static_cast<int>(k);

  ModelPointTruth t;
  t.reference_frame = reference_frame;
  t.part_index.assign(pixels.size(), -1);
  t.p_world.assign(pixels.size(), Eigen::Vector3d::Zero());
  for (size_t i = 0; i < pixels.size(); ++i) {
    const int u = pixels[i].x(), v = pixels[i].y();
    if (u < 0 || v < 0 || u >= labels.width || v >= labels.height) continue;
    const float z = *depth.at(u, v);
    const uint16_t id = *labels.at(u, v);
    if (!(z > 0) || !std::isfinite(z) || id == 0 || index_of_id[id] < 0) continue;
    const Eigen::Vector3d p_cam = gt.camera.BackProject(static_cast<float>(u), static_cast<float>(v), z).cast<double>();
    t.p_world[i] = gt.T_world_cam * p_cam;
    t.part_index[i] = index_of_id[id];
  }
  return t;
}

ModelPointTruth ComputeModelPointTruth(const GroundTruth& gt, const std::vector<Eigen::Vector2i>& pixels,
                                       const std::string& seq_dir, int reference_frame) {
  const std::string lp = GtLabelPath(seq_dir, reference_frame), dp = GtDepthPath(seq_dir, reference_frame);
  if (!PathExists(lp)) Fail(lp, "missing (ground-truth labels of the run's reference frame)");
  if (!PathExists(dp)) Fail(dp, "missing (ground-truth depth of the run's reference frame)");
  // The size is checked from the headers, before any pixel buffer is allocated.
  const std::string cam_file = gt.folder + "/camera.json";
  // Labels first, then depth (as function arguments their order would be unspecified).
  const LabelImage labels = ReadUint16Png(lp, {gt.camera.width, gt.camera.height, "ground-truth label image", cam_file});
  const DepthImage depth = ReadFloatExr(dp, {gt.camera.width, gt.camera.height, "ground-truth depth image", cam_file});
  return ComputeModelPointTruth(gt, pixels, labels, depth, reference_frame);
}

ModelPointTruth ComputeModelPointTruth(const GroundTruth& gt, const std::vector<Eigen::Vector2i>& pixels,
                                       const std::vector<int>& pixel_frames, const std::string& seq_dir,
                                       int reference_frame) {
  if (pixel_frames.empty()) return ComputeModelPointTruth(gt, pixels, seq_dir, reference_frame);
  if (pixel_frames.size() != pixels.size())
    throw std::invalid_argument("ComputeModelPointTruth: one pixel frame per pixel expected");
  ModelPointTruth t;
  t.reference_frame = reference_frame;
  t.part_index.assign(pixels.size(), -1);
  t.p_world.assign(pixels.size(), Eigen::Vector3d::Zero());
  std::vector<int> frames = pixel_frames;
  std::sort(frames.begin(), frames.end());
  frames.erase(std::unique(frames.begin(), frames.end()), frames.end());
  for (int f : frames) {
    std::vector<size_t> at;
    std::vector<Eigen::Vector2i> px;
    for (size_t i = 0; i < pixels.size(); ++i)
      if (pixel_frames[i] == f) at.push_back(i), px.push_back(pixels[i]);
    const ModelPointTruth tf = ComputeModelPointTruth(gt, px, seq_dir, f);
    for (size_t k = 0; k < at.size(); ++k) {
      if (!tf.valid(k)) continue;
      const GtPart& part = gt.parts.at(static_cast<size_t>(tf.part_index[k]));
      t.part_index[at[k]] = tf.part_index[k];
      t.p_world[at[k]] = part.T_world_part.at(static_cast<size_t>(reference_frame)) *
                         (part.T_world_part.at(static_cast<size_t>(f)).inverse() * tf.p_world[k]);
    }
  }
  return t;
}

Eigen::Vector3d TruePointCam(const GroundTruth& gt, const ModelPointTruth& truth, size_t i, int frame) {
  const GtPart& part = gt.parts.at(static_cast<size_t>(truth.part_index.at(i)));
  const Eigen::Isometry3d& R = part.T_world_part.at(static_cast<size_t>(truth.reference_frame));
  const Eigen::Isometry3d& F = part.T_world_part.at(static_cast<size_t>(frame));
  return gt.T_world_cam.inverse() * (F * (R.inverse() * truth.p_world[i]));
}

int FrameOfTimestamp(const std::vector<double>& timestamps, double t, double tol) {
  const auto it = std::lower_bound(timestamps.begin(), timestamps.end(), t);
  int best = -1;
  double best_d = tol;
  for (auto c : {it, it == timestamps.begin() ? it : it - 1}) {
    if (c == timestamps.end()) continue;
    const double d = std::abs(*c - t);
    if (d <= best_d) {
      best_d = d;
      best = static_cast<int>(c - timestamps.begin());
    }
  }
  return best;
}

std::vector<std::pair<int, Eigen::Isometry3d>> PosesByFrame(const std::vector<StampedPose>& poses, const std::string& path,
                                                            const std::vector<double>& timestamps, double tol) {
  std::vector<std::pair<int, Eigen::Isometry3d>> out;
  for (const StampedPose& sp : poses) {
    const int f = FrameOfTimestamp(timestamps, sp.timestamp, tol);
    if (f < 0) {
      std::ostringstream s;
      s << "timestamp " << std::fixed << std::setprecision(6) << sp.timestamp
        << " is not a frame of the sequence (a result of another sequence?)";
      throw std::runtime_error(path + ": " + s.str());
    }
    out.emplace_back(f, sp.pose);
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  return out;
}

}  // namespace cmx
