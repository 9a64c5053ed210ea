#include "render/figures.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "core/check.h"
#include "core/fs.h"
#include "core/image_io.h"
#include "core/json_read.h"
#include "core/log.h"
#include "core/npy.h"
#include "core/options.h"
#include "core/output_dir.h"
#include "core/ply.h"
#include "core/trajectories.h"
#include "core/trajectory_io.h"

namespace cmx {

void RenderOptions::Check() const {
  CheckRange("render.width", width, 16, 4096);
  CheckRange("render.height", height, 16, 4096);
  CheckRange("render.gutter", gutter, 0, 256);
  if (point_size != 0) CheckRange("render.point_size", point_size, 0.5, 32.0);
  CheckNonNegative("render.segmentation_view", segmentation_view);
  CheckNonNegative("render.pose_view", pose_view);
  CheckRange("render.line_width", line_width, 0.5, 16.0);
  CheckRange("render.fov_deg", fov_deg, 0.0, 170.0);
  CheckRange("render.depth_shading", depth_shading, 0.0, 1.0);
  if (views.size() % 2 != 0) throw std::invalid_argument("render.views must hold yaw,pitch pairs (got " + std::to_string(views.size()) + " numbers)");
  for (size_t i = 1; i < views.size(); i += 2) CheckRange("render.views (pitch)", views[i], -85.0, 85.0);
  if (look_at.size() % 6 != 0) throw std::invalid_argument("render.look_at must hold 6 numbers per view (got " + std::to_string(look_at.size()) + ")");
  if (views.empty() && look_at.empty()) throw std::invalid_argument("render.views or render.look_at must name at least one view");
  CheckRange("render.margin", margin, 1.0, 10.0);
  for (int f : frames) CheckNonNegative("render.frames", f);
  CheckRange("render.gap", gap, 0, 100000);
  CheckPositive("render.contact_radius", contact_radius);
  CheckRange("render.displacement_stride", displacement_stride, 1, 1000000);
  CheckPositive("render.displacement_scale", displacement_scale);
  CheckNonNegative("render.min_displacement", min_displacement);
  CheckRange("render.trajectory_poses", trajectory_poses, 1, 1000);
  CheckNonNegative("render.accumulation_frames", accumulation_frames);
  CheckNonNegative("render.axis_length", axis_length);
  CheckRange("render.overlay_stride", overlay_stride, 1, 1000000);
  CheckRange("render.overlay_point_size", overlay_point_size, 0, 32);
  CheckRange("render.overlay_alpha", overlay_alpha, 0.0, 1.0);
}

namespace {

// ---------------------------------------------------------------------------------------------
// RUN/ contents

struct Interaction {
  int number = 0;  // K (from 1)
  int onset = 0, offset = 0;  // sequence frames, inclusive
  int label = 0;  // the object's label in labels.npy (K + 1 unless result.json says)
  std::map<int, Eigen::Vector3f> contact;     // sequence frame -> contact point (camera frame)
  std::map<int, Eigen::Matrix3d> contact_axes;  // sequence frame -> local frame orientation (identity = unknown)
  std::map<int, Eigen::Isometry3d> motion;    // sequence frame -> T (p_t = T p_onset)
  std::vector<uint8_t> cluster;               // initial motion cluster mask; empty = not stored
};

struct RunData {
  std::string dir;
  Json result;
  PointCloud model;
  std::vector<uint8_t> labels;
  PointTrajectories traj;
  int first_frame = 0;
  std::vector<double> row_times;  // per tracked row
  std::vector<Interaction> interactions;

  int last_frame() const { return first_frame + traj.frames - 1; }
  int row(int frame) const { return frame - first_frame; }
};

const Json& Need(const Json& j, const char* key, const std::string& file, const std::string& where = "") {
  if (!j.is_object() || !j.contains(key))
    throw std::runtime_error(file + ": missing \"" + (where.empty() ? "" : where + ".") + key + "\"");
  return j[key];
}

// Range-checked (get<int>() would read 4294967308 as 12); the error names the file and field.
int NeedInt(const Json& j, const char* key, const std::string& file, const std::string& where = "",
            int64_t lo = std::numeric_limits<int>::min(), int64_t hi = std::numeric_limits<int>::max()) {
  const Json& v = Need(j, key, file, where);
  return static_cast<int>(JsonInteger(v, lo, hi, file, where.empty() ? key : where + "." + key));
}

std::string NeedFile(const std::string& dir, const std::string& name) {
  const std::string path = dir + "/" + name;
  if (!PathExists(path)) throw std::runtime_error(path + ": missing (the run folder must hold it; see docs/formats.md, RUN/)");
  return path;
}

// Row of the tracked frame whose time matches t (TUM files are matched by timestamp). Within
// 0.45 frame periods the nearest frame is unambiguous, and an RGB timestamp (TUM associations
// pair it with a depth image up to ~20 ms apart) still finds its frame.
int RowOfTime(const std::vector<double>& row_times, double t, const std::string& file, size_t line) {
  double tolerance = 1e-3;
  if (row_times.size() > 1) {
    std::vector<double> gaps(row_times.size() - 1);
    for (size_t i = 0; i + 1 < row_times.size(); ++i) gaps[i] = row_times[i + 1] - row_times[i];
    std::nth_element(gaps.begin(), gaps.begin() + gaps.size() / 2, gaps.end());
    tolerance = std::max(tolerance, 0.45 * gaps[gaps.size() / 2]);
  }
  const auto it = std::lower_bound(row_times.begin(), row_times.end(), t);
  int best = -1;
  double best_dt = 1e300;
  for (auto c : {it, it == row_times.begin() ? it : it - 1}) {
    if (c == row_times.end()) continue;
    const double dt = std::abs(*c - t);
    if (dt < best_dt) best_dt = dt, best = static_cast<int>(c - row_times.begin());
  }
  if (best < 0 || best_dt > tolerance) {
    std::ostringstream s;
    s << file << ": entry " << line + 1 << " has timestamp " << std::fixed << t << ", which is no tracked frame of the run";
    throw std::runtime_error(s.str());
  }
  return best;
}

std::string ReplaceK(std::string pattern, int k) {
  const std::string key = "{K}";
  for (size_t p; (p = pattern.find(key)) != std::string::npos;) pattern.replace(p, key.size(), std::to_string(k));
  return pattern;
}

// Reads RUN/ and checks it against SEQ/.
RunData ReadRun(const std::string& run_dir, const RgbdSequenceReader& seq, const std::string& seq_dir,
                const RenderOptions& options, std::vector<std::string>* notes) {
  if (!IsDirectory(run_dir)) throw std::runtime_error(run_dir + ": not a run folder (missing)");
  RunData run;
  run.dir = run_dir;
  const std::string result_path = NeedFile(run_dir, "result.json");
  run.result = ReadJsonFile(result_path);

  const std::string model_path = NeedFile(run_dir, "model.ply");
  std::vector<uint8_t> ply_labels;
  run.model = ReadPly(model_path, &ply_labels);
  const size_t n = run.model.size();
  if (n == 0) throw std::runtime_error(model_path + ": the model has no points");

  const std::string labels_path = NeedFile(run_dir, "labels.npy");
  NpyArray labels = ReadNpy(labels_path);
  if (labels.dtype != "|u1" || labels.shape.size() != 1 || labels.shape[0] != n)
    throw std::runtime_error(labels_path + ": expected uint8 [" + std::to_string(n) + "] (the model's point count)");
  run.labels = std::move(labels.u8);

  const std::string traj_path = NeedFile(run_dir, "trajectories.npy");
  {
    NpyArray t = ReadNpy(traj_path);
    if (t.dtype != "<f4" || t.shape.size() != 3 || t.shape[1] != n || t.shape[2] != 3 || t.shape[0] < 1)
      throw std::runtime_error(traj_path + ": expected float32 [frames, " + std::to_string(n) + ", 3]");
    run.traj = PointTrajectories(static_cast<int>(t.shape[0]), static_cast<int>(n));
    for (size_t i = 0; i < run.traj.positions.size(); ++i) {
      const Eigen::Vector3f p(t.f32[3 * i], t.f32[3 * i + 1], t.f32[3 * i + 2]);
      if (!p.allFinite()) throw std::runtime_error(traj_path + ": non-finite position (frame " + std::to_string(i / n) + ", point " + std::to_string(i % n) + ")");
      run.traj.positions[i] = p;
    }
  }
  const int F = run.traj.frames;

  // The sequence: same frames, same timestamps.
  const Json& sj = Need(run.result, "sequence", result_path);
  run.first_frame = sj.contains("first_frame") ? NeedInt(sj, "first_frame", result_path, "sequence", 0, kMaxFrameCount) : 0;
  const int frames = NeedInt(sj, "frames", result_path, "sequence", 1, kMaxFrameCount);
  if (sj.contains("sequence_frames") && NeedInt(sj, "sequence_frames", result_path, "sequence", 1, kMaxFrameCount) != seq.size()) {
    std::ostringstream s;
    s << seq_dir << ": has " << seq.size() << " frames but " << result_path << " says sequence.sequence_frames = "
      << sj["sequence_frames"] << " (another sequence?)";
    throw std::runtime_error(s.str());
  }
  const int64_t end = int64_t{run.first_frame} + F;  // one past the last tracked frame, in 64 bits: no overflow
  if (frames != seq.size() && !(frames == F && run.first_frame >= 0 && end <= seq.size())) {
    std::ostringstream s;
    s << seq_dir << ": has " << seq.size() << " frames but " << result_path << " says sequence.frames = " << frames
      << " (another sequence?)";
    throw std::runtime_error(s.str());
  }
  if (run.first_frame < 0 || end > seq.size()) {
    std::ostringstream s;
    s << traj_path << ": tracked frames " << run.first_frame << ".." << end - 1 << " are out of range of "
      << seq_dir << " (" << seq.size() << " frames)";
    throw std::runtime_error(s.str());
  }
  run.row_times.resize(F);
  for (int r = 0; r < F; ++r) run.row_times[r] = seq.timestamp(run.first_frame + r);
  if (sj.contains("timestamps")) {
    const Json& ts = sj["timestamps"];
    if (!ts.is_array()) throw std::runtime_error(result_path + ": sequence.timestamps must be an array");
    const int offset = static_cast<int>(ts.size()) == F ? run.first_frame : static_cast<int>(ts.size()) == seq.size() ? 0 : -1;
    if (offset < 0 && !ts.empty()) {
      std::ostringstream s;
      s << result_path << ": sequence.timestamps has " << ts.size() << " entries; " << seq_dir << " has " << seq.size()
        << " frames and the run tracked " << F << " (another sequence?)";
      throw std::runtime_error(s.str());
    }
    for (size_t i = 0; offset >= 0 && i < ts.size(); ++i) {
      const double t = JsonNumber(ts[i], result_path, "sequence.timestamps[" + std::to_string(i) + "]");
      const double ts_seq = seq.timestamp(offset + static_cast<int>(i));
      if (std::abs(t - ts_seq) > 1e-4) {
        std::ostringstream s;
        s << seq_dir << ": frame " << offset + i << " has timestamp " << std::fixed << ts_seq << " but " << result_path
          << " says " << t << " (another sequence?)";
        throw std::runtime_error(s.str());
      }
    }
  }

  // Interactions.
  const Json& ij = run.result.contains("interactions") ? run.result["interactions"] : Json::array();
  if (!ij.is_array()) throw std::runtime_error(result_path + ": \"interactions\" must be an array");
  for (size_t k = 0; k < ij.size(); ++k) {
    Interaction it;
    it.number = static_cast<int>(k) + 1;
    it.label = it.number + 1;
    const std::string where = "interactions[" + std::to_string(k) + "]";
    it.onset = NeedInt(ij[k], "onset_frame", result_path, where, 0, kMaxFrameCount);
    it.offset = NeedInt(ij[k], "offset_frame", result_path, where, 0, kMaxFrameCount);
    if (ij[k].contains("label")) it.label = NeedInt(ij[k], "label", result_path, where);
    if (it.label < 2 || it.label > 255) throw std::runtime_error(result_path + ": " + where + ".label must be in [2, 255]");
    if (it.onset > it.offset || it.onset < run.first_frame || it.offset > run.last_frame()) {
      std::ostringstream s;
      s << result_path << ": " << where << " frames " << it.onset << ".." << it.offset << " are out of range of the tracked frames "
        << run.first_frame << ".." << run.last_frame();
      throw std::runtime_error(s.str());
    }
    auto file_of = [&](const char* key, const std::string& fallback) {
      return ij[k].contains(key) && ij[k][key].is_string() ? ij[k][key].get<std::string>() : fallback;
    };
    const std::string contact_path = NeedFile(run_dir, file_of("contact_file", "contact_" + std::to_string(it.number) + ".txt"));
    const std::vector<StampedPose> contact = ReadTumTrajectory(contact_path);
    for (size_t i = 0; i < contact.size(); ++i) {
      const int f = run.first_frame + RowOfTime(run.row_times, contact[i].timestamp, contact_path, i);
      it.contact[f] = contact[i].pose.translation().cast<float>();
      it.contact_axes[f] = contact[i].pose.linear();
    }
    const std::string poses_path = NeedFile(run_dir, file_of("poses_file", "object_" + std::to_string(it.number) + "_poses.txt"));
    const std::vector<StampedPose> poses = ReadTumTrajectory(poses_path);
    for (size_t i = 0; i < poses.size(); ++i)
      it.motion[run.first_frame + RowOfTime(run.row_times, poses[i].timestamp, poses_path, i)] = poses[i].pose;

    const std::string cluster_path = run_dir + "/" + ReplaceK(options.cluster_file, it.number);
    if (!options.cluster_file.empty() && PathExists(cluster_path)) {
      NpyArray c = ReadNpy(cluster_path);
      if (c.dtype != "|u1" || c.shape.size() != 1 || c.shape[0] != n)
        throw std::runtime_error(cluster_path + ": expected a uint8 mask [" + std::to_string(n) + "]");
      it.cluster = std::move(c.u8);
    } else {
      notes->push_back(cluster_path + " absent: segmentation_" + std::to_string(it.number) +
                       ".png shows the contact area without the initial motion cluster");
    }
    run.interactions.push_back(std::move(it));
  }
  for (int f : options.frames)
    if (f < run.first_frame || f > run.last_frame())
      throw std::runtime_error("render.frames: frame " + std::to_string(f) + " is out of range of the tracked frames " +
                               std::to_string(run.first_frame) + ".." + std::to_string(run.last_frame()) + " of " + traj_path);
  return run;
}

// ---------------------------------------------------------------------------------------------
// Views

struct Framing {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> corners;
  double radius = 1;
};

// Robust bounds (1st..99th percentile per axis) of the frame-0 model, so stray points do not
// shrink the picture.
Framing FrameModel(const PointCloud& model) {
  Framing fr;
  Eigen::Vector3d lo, hi;
  std::vector<float> c(model.size());
  for (int a = 0; a < 3; ++a) {
    for (size_t i = 0; i < model.size(); ++i) c[i] = model.points[i][a];
    const size_t i_lo = c.size() / 100, i_hi = c.size() - 1 - c.size() / 100;
    std::nth_element(c.begin(), c.begin() + i_lo, c.end());
    lo[a] = c[i_lo];
    std::nth_element(c.begin(), c.begin() + i_hi, c.end());
    hi[a] = c[i_hi];
  }
  fr.center = 0.5 * (lo + hi);
  fr.radius = std::max(1e-3, 0.5 * (hi - lo).norm());
  for (int k = 0; k < 8; ++k) fr.corners.emplace_back(k & 1 ? hi.x() : lo.x(), k & 2 ? hi.y() : lo.y(), k & 4 ? hi.z() : lo.z());
  return fr;
}

std::vector<ViewCamera> MakeViews(const RenderOptions& o, const Framing& fr, const Camera& sensor) {
  const double fov = o.fov_deg > 0 ? o.fov_deg : 2.0 * std::atan(0.5 * sensor.width / sensor.fx) * 180.0 / M_PI;
  const Eigen::Vector3d up(0, -1, 0);  // the sensor's y axis points down
  std::vector<ViewCamera> views;
  if (!o.look_at.empty()) {
    for (size_t i = 0; i + 5 < o.look_at.size(); i += 6) {
      const Eigen::Vector3d eye(o.look_at[i], o.look_at[i + 1], o.look_at[i + 2]);
      const Eigen::Vector3d target(o.look_at[i + 3], o.look_at[i + 4], o.look_at[i + 5]);
      ViewCamera v = ViewCamera::LookAt(eye, target, up, o.width, o.height, fov);
      const double d = (target - eye).norm();
      v.near_m = std::max(1e-3, 0.02 * d);
      v.far_m = d + 10 * fr.radius + (fr.center - eye).norm();
      views.push_back(v);
    }
    return views;
  }
  for (size_t i = 0; i + 1 < o.views.size(); i += 2) {
    const double yaw = o.views[i] * M_PI / 180.0, pitch = o.views[i + 1] * M_PI / 180.0;
    // Direction from the centre to the eye: (0, 0, -1) (towards the sensor) turned by yaw to
    // the right and pitch upwards (-y).
    const Eigen::Vector3d dir(std::sin(yaw) * std::cos(pitch), -std::sin(pitch), -std::cos(yaw) * std::cos(pitch));
    ViewCamera v = ViewCamera::LookAt(fr.center + dir, fr.center, up, o.width, o.height, fov);
    // With the eye at centre + d dir, a corner's view coordinates are q + (0, 0, d),
    // q = R (corner - centre); it is inside the image with the margin when
    // fx |q_x| / (q_z + d) <= (W / 2) / margin, i.e. d >= fx margin |q_x| / (W / 2) - q_z.
    const Eigen::Matrix3d R = v.T_view_world.linear();
    double d = 0;
    for (const Eigen::Vector3d& c : fr.corners) {
      const Eigen::Vector3d q = R * (c - fr.center);
      d = std::max(d, v.fx * o.margin * std::abs(q.x()) / (0.5 * o.width) - q.z());
      d = std::max(d, v.fy * o.margin * std::abs(q.y()) / (0.5 * o.height) - q.z());
      d = std::max(d, -q.z() + 0.05 * fr.radius);
    }
    const Eigen::Vector3d eye = fr.center + d * dir;
    v = ViewCamera::LookAt(eye, fr.center, up, o.width, o.height, fov);
    v.near_m = std::max(1e-3, 0.02 * d);
    v.far_m = d + 10 * fr.radius;
    views.push_back(v);
  }
  return views;
}

// Sampling density of the model: a frame-0 model of N points covering the sensor image has
// about one point per W H / N pixels, i.e. a spacing of sqrt(W H / N) pixels, which is
// (spacing / fx) z metres at depth z.
struct Density {
  double pixel_spacing = 1;  // in the sensor image [px]
  double metric_spacing = 0.005;  // at the model's median depth [m]
};

Density ModelDensity(const PointCloud& model, const Camera& cam) {
  Density d;
  d.pixel_spacing = std::clamp(std::sqrt(double(cam.width) * cam.height / std::max<size_t>(1, model.size())), 1.0, 16.0);
  std::vector<float> z(model.size());
  for (size_t i = 0; i < model.size(); ++i) z[i] = model.points[i].z();
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  d.metric_spacing = d.pixel_spacing * std::max(1e-3f, z[z.size() / 2]) / cam.fx;
  return d;
}

// Point size that closes the gaps between neighbours seen from the view (at the model centre).
float AutoPointSize(const Density& d, const Framing& fr, const ViewCamera& v) {
  const double depth = std::max(1e-3, (v.T_view_world * fr.center).z());
  const double px = std::max(v.fx, v.fy) * d.metric_spacing / depth;
  return static_cast<float>(std::clamp(std::ceil(1.15 * px), 1.0, 16.0));
}

// ---------------------------------------------------------------------------------------------
// 2D helpers

Rgb8 ToRgb8(const Eigen::Vector3f& c) {
  auto q = [](float x) { return static_cast<uint8_t>(std::lround(255.0f * std::clamp(x, 0.0f, 1.0f))); };
  return {q(c.x()), q(c.y()), q(c.z())};
}

// Muted version of a point's own color: the context around highlighted points.
Rgb8 Dim(const Rgb8& c) {
  const double gray = (c[0] + c[1] + c[2]) / 3.0;
  Rgb8 out;
  for (int k = 0; k < 3; ++k) out[k] = static_cast<uint8_t>(std::lround(0.25 * c[k] + 0.45 * gray + 30));
  return out;
}

ColorImage Filled(int w, int h, Rgb8 c) {
  ColorImage img(w, h);
  for (size_t i = 0; i < img.data.size(); i += 3) img.data[i] = c[0], img.data[i + 1] = c[1], img.data[i + 2] = c[2];
  return img;
}

// Box-filtered resize into a w x h panel, aspect kept (letterboxed on `bg`).
ColorImage FitInto(const ColorImage& src, int w, int h, Rgb8 bg) {
  ColorImage out = Filled(w, h, bg);
  if (src.empty()) return out;
  const double s = std::min(static_cast<double>(w) / src.width, static_cast<double>(h) / src.height);
  const int ow = std::max(1, static_cast<int>(std::lround(src.width * s))), oh = std::max(1, static_cast<int>(std::lround(src.height * s)));
  const int x0 = (w - ow) / 2, y0 = (h - oh) / 2;
  for (int y = 0; y < oh; ++y) {
    const int sy0 = static_cast<int>(std::floor(y / s)), sy1 = std::max(sy0 + 1, std::min(src.height, static_cast<int>(std::floor((y + 1) / s))));
    for (int x = 0; x < ow; ++x) {
      const int sx0 = static_cast<int>(std::floor(x / s)), sx1 = std::max(sx0 + 1, std::min(src.width, static_cast<int>(std::floor((x + 1) / s))));
      unsigned sum[3] = {0, 0, 0}, count = 0;
      for (int sy = sy0; sy < sy1 && sy < src.height; ++sy)
        for (int sx = sx0; sx < sx1 && sx < src.width; ++sx) {
          const uint8_t* p = src.at(sx, sy);
          sum[0] += p[0], sum[1] += p[1], sum[2] += p[2], ++count;
        }
      uint8_t* d = out.at(x0 + x, y0 + y);
      for (int k = 0; k < 3; ++k) d[k] = static_cast<uint8_t>(count ? (sum[k] + count / 2) / count : 0);
    }
  }
  return out;
}

// Panels (all w x h) in a grid, row by row.
ColorImage Compose(const std::vector<ColorImage>& panels, int cols, int w, int h, int gutter) {
  const int rows = static_cast<int>((panels.size() + cols - 1) / cols);
  ColorImage fig = Filled(cols * w + (cols - 1) * gutter, rows * h + (rows - 1) * gutter, kGutterColor);
  for (size_t i = 0; i < panels.size(); ++i) {
    const int x0 = static_cast<int>(i % cols) * (w + gutter), y0 = static_cast<int>(i / cols) * (h + gutter);
    for (int y = 0; y < h; ++y) std::copy(panels[i].at(0, y), panels[i].at(0, y) + 3 * w, fig.at(x0, y0 + y));
  }
  return fig;
}

void PutPixel(ColorImage& img, int u, int v, Rgb8 c) {
  if (u < 0 || v < 0 || u >= img.width || v >= img.height) return;
  uint8_t* p = img.at(u, v);
  p[0] = c[0], p[1] = c[1], p[2] = c[2];
}

// Contact marker: a ring (radius 7 px, 2 px thick) and a cross centred on (u, v). Symmetric,
// so its pixels' centroid is the contact point's pixel.
void DrawContactMarker(ColorImage& img, double u, double v) {
  const int cu = static_cast<int>(std::lround(u)), cv = static_cast<int>(std::lround(v));
  for (int dy = -8; dy <= 8; ++dy)
    for (int dx = -8; dx <= 8; ++dx) {
      const double r = std::sqrt(double(dx * dx + dy * dy));
      const bool ring = r >= 6.0 && r <= 8.0;
      const bool cross = (dx == 0 || dy == 0) && r <= 3.0;
      if (ring || cross) PutPixel(img, cu + dx, cv + dy, kContactColor);
    }
}

// ---------------------------------------------------------------------------------------------
// Scene pieces

DrawLayer ContactMarker3d(const Eigen::Vector3f& p, float point_size) {
  return DrawLayer::Points({p}, {kContactColor}, std::min(32.0f, 3 * point_size + 5), false);
}

struct LocalFrame {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();  // columns
  double length = 0.05;
};

// Principal axes of the points (columns by decreasing variance), signs fixed so the result
// does not depend on the eigen solver: each of the first two axes has its largest component
// positive; the third completes a right-handed frame.
LocalFrame PrincipalFrame(const std::vector<Eigen::Vector3f>& pts, const Eigen::Vector3d& origin, double length) {
  LocalFrame fr;
  fr.origin = origin;
  if (pts.size() < 3) return fr;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p.cast<double>();
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) {
    const Eigen::Vector3d d = p.cast<double>() - mean;
    cov += d * d.transpose();
  }
  cov /= static_cast<double>(pts.size());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Eigen::Matrix3d axes;
  axes.col(0) = es.eigenvectors().col(2);
  axes.col(1) = es.eigenvectors().col(1);
  for (int k = 0; k < 2; ++k) {
    Eigen::Index m;
    axes.col(k).cwiseAbs().maxCoeff(&m);
    if (axes(m, k) < 0) axes.col(k) = -axes.col(k);
  }
  axes.col(2) = axes.col(0).cross(axes.col(1)).normalized();
  fr.axes = axes;
  fr.length = length > 0 ? length : std::max(0.01, std::sqrt(std::max(0.0, es.eigenvalues()(2))));
  return fr;
}

void AddFrame(RenderScene& scene, const LocalFrame& fr, const Eigen::Isometry3d& T, const RenderOptions& o) {
  static const Rgb8 kAxis[3] = {{255, 60, 60}, {60, 255, 60}, {80, 160, 255}};
  std::vector<Eigen::Vector3f> v;
  std::vector<Rgb8> c;
  const Eigen::Vector3d origin = T * fr.origin;
  for (int k = 0; k < 3; ++k) {
    v.push_back(origin.cast<float>());
    v.push_back((origin + fr.length * (T.linear() * fr.axes.col(k))).cast<float>());
    c.push_back(kAxis[k]);
    c.push_back(kAxis[k]);
  }
  scene.layers.push_back(DrawLayer::Lines(std::move(v), std::move(c), static_cast<float>(std::min(16.0, 2 * o.line_width + 1)), false));
}

// ---------------------------------------------------------------------------------------------
// Figures

struct Context {
  const RunData& run;
  const RgbdSequenceReader& seq;
  const RenderOptions& o;
  const std::vector<ViewCamera>& views;
  const Framing& framing;
  OffscreenRenderer& renderer;
  std::vector<Rgb8> model_colors;
  std::vector<float> point_size;  // per view [px]
  int overlay_splat = 3;          // [px]
  int segmentation_view = 0, pose_view = 0;
};

// Renders with a depth cue: points further from the view are darker (by up to
// render.depth_shading over the model's depth range), so flat-colored surfaces stay readable.
// Per vertex and deterministic; layers drawn on top (depth_test off) keep their exact color.
ColorImage RenderView(const Context& cx, const RenderScene& scene, int view) {
  const ViewCamera& v = cx.views.at(view);
  const double strength = cx.o.depth_shading;
  if (strength <= 0) return cx.renderer.Render(scene, v).color;
  const double dc = (v.T_view_world * cx.framing.center).z(), r = cx.framing.radius;
  const Eigen::Matrix<float, 1, 3> row = v.T_view_world.linear().row(2).cast<float>();
  const float t = static_cast<float>(v.T_view_world.translation().z());
  RenderScene shaded = scene;
  for (DrawLayer& l : shaded.layers) {
    if (l.kind != DrawLayer::Kind::kPoints || !l.depth_test) continue;
    std::vector<Rgb8> c(l.vertices.size());
    for (size_t i = 0; i < l.vertices.size(); ++i) {
      const double z = row.dot(l.vertices[i]) + t;
      const double f = 1.0 - strength * std::clamp((z - (dc - r)) / (2 * r), 0.0, 1.0);
      const Rgb8& own = l.colors.size() == 1 ? l.colors[0] : l.colors[i];
      for (int k = 0; k < 3; ++k) c[i][k] = static_cast<uint8_t>(std::lround(own[k] * f));
    }
    l.colors = std::move(c);
  }
  return cx.renderer.Render(shaded, v).color;
}

ColorImage ColorPanel(const Context& cx, int frame) {
  return FitInto(ReadColorPng(cx.seq.rgb_path(frame)), cx.o.width, cx.o.height, kPanelBackground);
}

// Contact point at a frame, from any interaction (nullptr when none is in contact).
const Eigen::Vector3f* ContactAt(const RunData& run, int frame) {
  for (const Interaction& it : run.interactions) {
    const auto c = it.contact.find(frame);
    if (c != it.contact.end()) return &c->second;
  }
  return nullptr;
}

ColorImage TrackingFigure(const Context& cx, const std::vector<int>& frames) {
  const RunData& run = cx.run;
  const int n = run.traj.points;
  std::vector<ColorImage> panels;
  for (int f : frames) {
    const int r = run.row(f);
    RenderScene scene;
    scene.background = kPanelBackground;
    std::vector<Eigen::Vector3f> pts(run.traj.positions.begin() + static_cast<size_t>(r) * n,
                                     run.traj.positions.begin() + static_cast<size_t>(r + 1) * n);
    std::vector<Rgb8> col(n);
    const Eigen::Vector3f* contact = ContactAt(run, f);
    const float r2 = static_cast<float>(cx.o.contact_radius * cx.o.contact_radius);
    for (int i = 0; i < n; ++i) {
      col[i] = run.labels[i] == 1 ? kActorColor : kBackgroundColor;
      if (contact && (pts[i] - *contact).squaredNorm() <= r2) col[i] = kContactAreaColor;
    }
    scene.layers.push_back(DrawLayer::Points(pts, std::move(col), 1.0f));
    // Warp displacements from this frame to the next.
    if (r + 1 < run.traj.frames) {
      std::vector<Eigen::Vector3f> lines;
      for (int i = 0; i < n; i += cx.o.displacement_stride) {
        const Eigen::Vector3f d = run.traj.at(r + 1, i) - pts[i];
        if (d.norm() < cx.o.min_displacement) continue;
        lines.push_back(pts[i]);
        lines.push_back(pts[i] + static_cast<float>(cx.o.displacement_scale) * d);
      }
      scene.layers.push_back(DrawLayer::Lines(std::move(lines), {kDisplacementColor}, static_cast<float>(cx.o.line_width), false));
    }
    panels.push_back(ColorPanel(cx, f));
    for (size_t v = 0; v < std::min<size_t>(2, cx.views.size()); ++v) {
      scene.layers[0].size = cx.point_size[v];
      panels.push_back(RenderView(cx, scene, v));
    }
  }
  return Compose(panels, 1 + static_cast<int>(std::min<size_t>(2, cx.views.size())), cx.o.width, cx.o.height, cx.o.gutter);
}

// Model indices (non-actor) within the contact radius of the interaction's first contact point,
// found at the onset frame and shown in the initial state.
std::vector<uint8_t> ContactArea(const Context& cx, const Interaction& it) {
  const RunData& run = cx.run;
  std::vector<uint8_t> area(run.traj.points, 0);
  if (it.contact.empty()) return area;
  const int f = it.contact.begin()->first;
  const Eigen::Vector3f c = it.contact.begin()->second;
  const float r2 = static_cast<float>(cx.o.contact_radius * cx.o.contact_radius);
  for (int i = 0; i < run.traj.points; ++i)
    area[i] = run.labels[i] != 1 && (run.traj.at(run.row(f), i) - c).squaredNorm() <= r2;
  return area;
}

ColorImage SegmentationFigure(const Context& cx, const Interaction& it) {
  const RunData& run = cx.run;
  const int n = run.traj.points;
  const uint8_t object_label = static_cast<uint8_t>(it.label);
  const std::vector<uint8_t> area = ContactArea(cx, it);
  std::vector<Eigen::Vector3f> pts;
  std::vector<int> idx;
  for (int i = 0; i < n; ++i)
    if (run.labels[i] != 1) pts.push_back(run.model.points[i]), idx.push_back(i);
  std::vector<ColorImage> panels;
  for (int panel = 0; panel < 3; ++panel) {
    std::vector<Rgb8> col(idx.size());
    for (size_t j = 0; j < idx.size(); ++j) {
      const int i = idx[j];
      const Rgb8 own = cx.model_colors[i];
      if (panel == 0) col[j] = own;
      else if (panel == 1) col[j] = area[i] ? kContactColor : (!it.cluster.empty() && it.cluster[i]) ? kSegmentColor : Dim(own);
      else col[j] = run.labels[i] == object_label ? kSegmentColor : Dim(own);
    }
    RenderScene scene;
    scene.background = kPanelBackground;
    scene.layers.push_back(DrawLayer::Points(pts, std::move(col), cx.point_size[cx.segmentation_view]));
    panels.push_back(RenderView(cx, scene, cx.segmentation_view));
  }
  return Compose(panels, 3, cx.o.width, cx.o.height, cx.o.gutter);
}

// Mean of (a sample of) the interaction's color frames, as a panel.
ColorImage Accumulation(const Context& cx, const Interaction& it) {
  std::vector<int> frames;
  const int count = it.offset - it.onset + 1;
  const int take = cx.o.accumulation_frames > 0 ? std::min(count, cx.o.accumulation_frames) : count;
  for (int k = 0; k < take; ++k) frames.push_back(it.onset + (take > 1 ? static_cast<int>(std::lround(double(k) * (count - 1) / (take - 1))) : 0));
  frames.erase(std::unique(frames.begin(), frames.end()), frames.end());
  std::vector<uint32_t> sum;
  int w = 0, h = 0;
  for (int f : frames) {
    const ColorImage c = ReadColorPng(cx.seq.rgb_path(f));
    if (sum.empty()) sum.assign(c.data.size(), 0), w = c.width, h = c.height;
    if (c.width != w || c.height != h) throw std::runtime_error(cx.seq.rgb_path(f) + ": image size differs from the sequence's first frames");
    for (size_t i = 0; i < sum.size(); ++i) sum[i] += c.data[i];
  }
  ColorImage mean(w, h);
  const uint32_t m = static_cast<uint32_t>(frames.size());
  for (size_t i = 0; i < sum.size(); ++i) mean.data[i] = static_cast<uint8_t>((sum[i] + m / 2) / m);
  return FitInto(mean, cx.o.width, cx.o.height, kPanelBackground);
}

ColorImage PoseFigure(const Context& cx, const Interaction& it, std::vector<std::string>* notes) {
  const RunData& run = cx.run;
  const int n = run.traj.points;
  const int r0 = run.row(it.onset);
  const uint8_t object_label = static_cast<uint8_t>(it.label);
  std::vector<Eigen::Vector3f> object, context;
  std::vector<Rgb8> context_colors;
  for (int i = 0; i < n; ++i) {
    if (run.labels[i] == 1) continue;
    if (run.labels[i] == object_label) object.push_back(run.traj.at(r0, i));
    else context.push_back(run.traj.at(r0, i)), context_colors.push_back(Dim(cx.model_colors[i]));
  }
  if (object.empty()) notes->push_back("pose_" + std::to_string(it.number) + ".png: the object segment (label " + std::to_string(object_label) + ") is empty");
  Eigen::Vector3d origin;
  if (!it.contact.empty()) {
    origin = (it.contact.count(it.onset) ? it.contact.at(it.onset) : it.contact.begin()->second).cast<double>();
  } else {
    origin = Eigen::Vector3d::Zero();
    for (const auto& p : object) origin += p.cast<double>();
    if (!object.empty()) origin /= static_cast<double>(object.size());
  }
  LocalFrame frame = PrincipalFrame(object, origin, cx.o.axis_length);
  // The run's own local frame (contact_K.txt orientation at the onset) when it has one.
  if (!it.contact_axes.empty()) {
    const Eigen::Matrix3d R = it.contact_axes.count(it.onset) ? it.contact_axes.at(it.onset) : it.contact_axes.begin()->second;
    if (!R.isIdentity(1e-9)) frame.axes = R;
  }
  const float ps = cx.point_size[cx.pose_view];
  auto motion_at = [&](int f) {
    const auto m = it.motion.find(f);
    return m == it.motion.end() ? Eigen::Isometry3d::Identity() : m->second;
  };
  auto base = [&]() {
    RenderScene s;
    s.background = kPanelBackground;
    s.layers.push_back(DrawLayer::Points(context, context_colors, ps));
    return s;
  };
  auto moved = [&](const Eigen::Isometry3d& T) {
    std::vector<Eigen::Vector3f> out(object.size());
    const Eigen::Isometry3f Tf = T.cast<float>();
    for (size_t i = 0; i < object.size(); ++i) out[i] = Tf * object[i];
    return out;
  };
  std::vector<ColorImage> panels;
  panels.push_back(Accumulation(cx, it));
  {  // before
    RenderScene s = base();
    s.layers.push_back(DrawLayer::Points(object, {kSegmentColor}, ps));
    AddFrame(s, frame, Eigen::Isometry3d::Identity(), cx.o);
    s.layers.push_back(ContactMarker3d(origin.cast<float>(), ps));
    panels.push_back(RenderView(cx, s, cx.pose_view));
  }
  {  // trajectory: frames at evenly spaced poses, their origins joined
    RenderScene s = base();
    s.layers.push_back(DrawLayer::Points(object, {Dim(kSegmentColor)}, ps));
    std::vector<int> with_pose;
    for (const auto& m : it.motion) with_pose.push_back(m.first);
    if (with_pose.empty()) with_pose.push_back(it.onset);
    const int k = std::min<int>(cx.o.trajectory_poses, static_cast<int>(with_pose.size()));
    std::vector<Eigen::Vector3f> path;
    for (size_t i = 0; i + 1 < with_pose.size(); ++i) {
      path.push_back((motion_at(with_pose[i]) * origin).cast<float>());
      path.push_back((motion_at(with_pose[i + 1]) * origin).cast<float>());
    }
    s.layers.push_back(DrawLayer::Lines(std::move(path), {kContactColor}, static_cast<float>(cx.o.line_width), false));
    for (int j = 0; j < k; ++j) {
      const size_t at = k > 1 ? static_cast<size_t>(std::lround(double(j) * (with_pose.size() - 1) / (k - 1))) : 0;
      AddFrame(s, frame, motion_at(with_pose[at]), cx.o);
    }
    panels.push_back(RenderView(cx, s, cx.pose_view));
  }
  {  // after
    const Eigen::Isometry3d T = it.motion.empty() ? Eigen::Isometry3d::Identity() : it.motion.rbegin()->second;
    RenderScene s = base();
    s.layers.push_back(DrawLayer::Points(moved(T), {kSegmentColor}, ps));
    AddFrame(s, frame, T, cx.o);
    s.layers.push_back(ContactMarker3d((T * origin).cast<float>(), ps));
    panels.push_back(RenderView(cx, s, cx.pose_view));
  }
  return Compose(panels, 4, cx.o.width, cx.o.height, cx.o.gutter);
}

// The color frame with the model's labels projected (z-buffered square splats) and the contact
// point marked. CPU, so frames can be made in parallel (a GL context is per thread).
ColorImage OverlayFrame(const RunData& run, const RgbdSequenceReader& seq, const RenderOptions& o, int splat, int frame) {
  ColorImage img = ReadColorPng(seq.rgb_path(frame));
  const Camera& cam = seq.camera();
  if (img.width != cam.width || img.height != cam.height)
    throw std::runtime_error(seq.rgb_path(frame) + ": image is " + std::to_string(img.width) + " x " + std::to_string(img.height) +
                             ", camera.json says " + std::to_string(cam.width) + " x " + std::to_string(cam.height));
  const int r = run.row(frame), W = img.width, H = img.height;
  std::vector<float> zbuf(static_cast<size_t>(W) * H, std::numeric_limits<float>::infinity());
  std::vector<int> owner(static_cast<size_t>(W) * H, -1);
  const int half = splat / 2, lo = -half, hi = splat - 1 - half;
  for (int i = 0; i < run.traj.points; ++i) {
    if (run.labels[i] == 0) continue;  // background stays the color image
    const Eigen::Vector3f& p = run.traj.at(r, i);
    if (!(p.z() > 1e-6f)) continue;
    const Eigen::Vector2f uv = cam.Project(p);
    const int cu = static_cast<int>(std::lround(uv.x())), cv = static_cast<int>(std::lround(uv.y()));
    for (int dv = lo; dv <= hi; ++dv)
      for (int du = lo; du <= hi; ++du) {
        const int u = cu + du, v = cv + dv;
        if (u < 0 || v < 0 || u >= W || v >= H) continue;
        const size_t k = static_cast<size_t>(v) * W + u;
        if (p.z() < zbuf[k]) zbuf[k] = p.z(), owner[k] = i;
      }
  }
  const double a = o.overlay_alpha;
  for (size_t k = 0; k < owner.size(); ++k) {
    if (owner[k] < 0) continue;
    const Rgb8 c = run.labels[owner[k]] == 1 ? kActorColor : kSegmentColor;
    uint8_t* px = &img.data[3 * k];
    for (int ch = 0; ch < 3; ++ch) px[ch] = static_cast<uint8_t>(std::lround((1 - a) * px[ch] + a * c[ch]));
  }
  if (const Eigen::Vector3f* c = ContactAt(run, frame)) {
    if (c->z() > 1e-6f) {
      const Eigen::Vector2f uv = cam.Project(*c);
      DrawContactMarker(img, uv.x(), uv.y());
    }
  }
  return img;
}

std::string FindOnPath(const std::string& program) {
  const char* path = std::getenv("PATH");
  if (!path) return "";
  std::stringstream ss(path);
  for (std::string dir; std::getline(ss, dir, ':');) {
    const std::string candidate = (dir.empty() ? "." : dir) + "/" + program;
    if (::access(candidate.c_str(), X_OK) == 0 && !IsDirectory(candidate)) return candidate;
  }
  return "";
}

std::string ShellQuote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

}  // namespace

RenderRunResult RenderRun(const std::string& run_dir, const std::string& seq_dir, const std::string& out_dir,
                          const RenderOptions& options, const SequenceOpenOptions& sequence_options, bool force) {
  options.Check();
  // Checked before any work; the figures may go inside RUN/ (RUN/figures is the default).
  StagedOutputDir out(out_dir, {"figures", {run_dir, seq_dir}, {run_dir}, force});
  const Stopwatch watch;
  RenderRunResult result;
  const RgbdSequenceReader seq(seq_dir, sequence_options);
  const RunData run = ReadRun(run_dir, seq, seq_dir, options, &result.notes);

  const Framing framing = FrameModel(run.model);
  const std::vector<ViewCamera> views = MakeViews(options, framing, seq.camera());
  OffscreenRenderer renderer;
  Context cx{run, seq, options, views, framing, renderer, {}, {}, 3, 0, 0};
  cx.model_colors.reserve(run.model.size());
  for (const auto& c : run.model.colors) cx.model_colors.push_back(ToRgb8(c));
  const Density density = ModelDensity(run.model, seq.camera());
  for (const ViewCamera& v : views)
    cx.point_size.push_back(options.point_size > 0 ? static_cast<float>(options.point_size) : AutoPointSize(density, framing, v));
  cx.overlay_splat = options.overlay_point_size > 0 ? options.overlay_point_size
                                                    : std::clamp(static_cast<int>(std::ceil(1.15 * density.pixel_spacing)), 1, 16);
  cx.segmentation_view = std::min<int>(options.segmentation_view, static_cast<int>(views.size()) - 1);
  cx.pose_view = std::min<int>(options.pose_view, static_cast<int>(views.size()) - 1);

  auto write = [&](const std::string& name, const ColorImage& img) {
    WriteColorPng(out.file(name), img);
    result.files.push_back(name);
  };
  const auto clamp_frame = [&](int f) { return std::clamp(f, run.first_frame, run.last_frame()); };

  // (1) tracking
  if (!options.frames.empty()) {
    write("tracking.png", TrackingFigure(cx, options.frames));
  } else if (run.interactions.empty()) {
    result.notes.push_back("no interactions in result.json: tracking.png shows the first, middle and last frames; no segmentation or pose figures");
    write("tracking.png", TrackingFigure(cx, {run.first_frame, (run.first_frame + run.last_frame()) / 2, run.last_frame()}));
  }
  for (const Interaction& it : run.interactions) {
    const std::string k = std::to_string(it.number);
    if (options.frames.empty())
      write("tracking_" + k + ".png",
            TrackingFigure(cx, {clamp_frame(it.onset - options.gap), (it.onset + it.offset) / 2, clamp_frame(it.offset + options.gap)}));
    write("segmentation_" + k + ".png", SegmentationFigure(cx, it));  // (2)
    write("pose_" + k + ".png", PoseFigure(cx, it, &result.notes));    // (3)
  }
  LogVerbose("render: figures done in " + std::to_string(watch.seconds()) + " s");

  // (4) overlay sequence, frames in parallel (each iteration independent: deterministic).
  if (options.overlay) {
    std::filesystem::create_directories(out.file("overlay"));
    std::vector<int> frames;
    for (int f = run.first_frame; f <= run.last_frame(); f += options.overlay_stride) frames.push_back(f);
    std::vector<std::string> errors(frames.size());
#pragma omp parallel for schedule(dynamic, 1)
    for (int j = 0; j < static_cast<int>(frames.size()); ++j) {
      try {
        char name[32];
        std::snprintf(name, sizeof(name), "overlay/%06d.png", frames[j]);
        WriteColorPng(out.file(name), OverlayFrame(run, seq, options, cx.overlay_splat, frames[j]));
      } catch (const std::exception& e) {
        errors[j] = e.what();
      }
    }
    for (const std::string& e : errors)
      if (!e.empty()) throw std::runtime_error(e);
    for (int f : frames) {
      char name[32];
      std::snprintf(name, sizeof(name), "overlay/%06d.png", f);
      result.files.push_back(name);
    }
    if (options.video) {
      const std::string ffmpeg = FindOnPath("ffmpeg");
      if (ffmpeg.empty()) {
        result.notes.push_back("ffmpeg is not on PATH: overlay.mp4 skipped (the PNG sequence is in overlay/; the Debian package ffmpeg adds it)");
      } else {
        const double span = run.row_times.back() - run.row_times.front();
        const double fps = run.traj.frames > 1 && span > 0 ? (run.traj.frames - 1) / span / options.overlay_stride : 30.0;
        char rate[32];
        std::snprintf(rate, sizeof(rate), "%.3f", fps);
        const std::string cmd = ShellQuote(ffmpeg) + " -nostdin -y -loglevel error -framerate " + rate + " -pattern_type glob -i " +
                                ShellQuote(out.file("overlay") + "/*.png") +
                                " -vf 'pad=ceil(iw/2)*2:ceil(ih/2)*2' -pix_fmt yuv420p " + ShellQuote(out.file("overlay.mp4"));
        if (std::system(cmd.c_str()) == 0 && PathExists(out.file("overlay.mp4"))) {
          result.files.push_back("overlay.mp4");
        } else {
          result.notes.push_back("ffmpeg failed: overlay.mp4 not written (" + cmd + ")");
          LogWarning("render: ffmpeg failed, overlay.mp4 not written");
        }
      }
    }
  }

  result.seconds = watch.seconds();
  RenderOptions copy = options;
  OptionSet set;
  set.Add("render", &copy);
  Json manifest;
  manifest["run"] = run_dir;
  manifest["sequence"] = seq_dir;
  manifest["files"] = result.files;
  manifest["notes"] = result.notes;
  manifest["parameters"] = set.ToJson();
  manifest["seconds"] = result.seconds;
  WriteJsonFile(out.file("figures.json"), manifest);
  out.Commit();
  for (const std::string& note : result.notes) LogInfo("render: " + note);
  return result;
}

}  // namespace cmx
