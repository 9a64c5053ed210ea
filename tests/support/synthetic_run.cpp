#include "support/synthetic_run.h"

#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <utility>

#include "core/fs.h"
#include "core/run_folder.h"
#include "core/sequence.h"
#include "core/trajectory_io.h"

namespace cmx {

namespace {

constexpr double kWallZ = 2.0;
constexpr double kObjectZ = 1.8, kObjectX = -0.15, kObjectY = 0.05, kObjectHalfW = 0.25, kObjectHalfH = 0.15;
constexpr double kSlide = 0.2;  // drawer travel [m]
constexpr double kHandRadius = 0.06;

struct Hit {
  double t = std::numeric_limits<double>::infinity();
  int label = 0;  // 0 wall, 1 hand, 2 object
  Eigen::Vector3f p, n, color;
};

Eigen::Vector3f WallColor(const Eigen::Vector3f& p) {
  const int cx = static_cast<int>(std::floor(p.x() / 0.1)), cy = static_cast<int>(std::floor(p.y() / 0.1));
  return (cx + cy) % 2 == 0 ? Eigen::Vector3f(0.62f, 0.62f, 0.60f) : Eigen::Vector3f(0.45f, 0.46f, 0.48f);
}

Hit Cast(const Eigen::Vector3d& d, double object_z, const Eigen::Vector3d& hand) {
  Hit h;
  h.t = kWallZ;
  h.p = (kWallZ * d).cast<float>();
  h.n = Eigen::Vector3f(0, 0, -1);
  h.color = WallColor(h.p);
  const Eigen::Vector3d po = object_z * d;
  if (std::abs(po.x() - kObjectX) <= kObjectHalfW && std::abs(po.y() - kObjectY) <= kObjectHalfH && object_z < h.t) {
    h.t = object_z;
    h.label = 2;
    h.p = po.cast<float>();
    h.n = Eigen::Vector3f(0, 0, -1);
    const bool stripe = std::fmod(std::abs(po.y() - kObjectY + 1.0), 0.06) < 0.01;
    h.color = stripe ? Eigen::Vector3f(0.35f, 0.22f, 0.12f) : Eigen::Vector3f(0.55f, 0.36f, 0.2f);
  }
  // |t d - c|^2 = r^2: t^2 |d|^2 - 2 t d.c + |c|^2 - r^2 = 0, nearest root.
  const double a = d.squaredNorm(), b = -2 * d.dot(hand), c = hand.squaredNorm() - kHandRadius * kHandRadius;
  const double disc = b * b - 4 * a * c;
  if (disc >= 0) {
    const double t = (-b - std::sqrt(disc)) / (2 * a);
    if (t > 0 && t < h.t) {
      h.t = t;
      h.label = 1;
      h.p = (t * d).cast<float>();
      h.n = ((t * d - hand) / kHandRadius).cast<float>();
      h.color = Eigen::Vector3f(0.9f, 0.7f, 0.58f);
    }
  }
  return h;
}

}  // namespace

SyntheticRun WriteSyntheticRun(const std::string& run_dir, const std::string& seq_dir, const SyntheticRunSpec& spec) {
  if (spec.frames < 2 || spec.onset < 0 || spec.onset >= spec.offset || spec.offset >= spec.frames || spec.pixel_stride < 1)
    throw std::invalid_argument("WriteSyntheticRun: need 0 <= onset < offset < frames and pixel_stride >= 1");
  SyntheticRun out;
  Camera cam;
  cam.width = spec.width;
  cam.height = spec.height;
  cam.fx = cam.fy = 525.0 * spec.width / 640.0;
  cam.cx = 0.5 * (spec.width - 1);
  cam.cy = 0.5 * (spec.height - 1);
  out.camera = cam;
  out.frames = spec.frames;
  out.onset = spec.onset;
  out.offset = spec.offset;
  out.hand_radius = kHandRadius;
  const float nan = std::numeric_limits<float>::quiet_NaN();

  // Analytic motion: the drawer slides by s(i) towards the camera during the contact; the hand
  // approaches, holds the drawer front at the contact point, and leaves.
  std::vector<double> slide(spec.frames), object_z(spec.frames);
  for (int i = 0; i < spec.frames; ++i) {
    slide[i] = i <= spec.onset ? 0.0 : i >= spec.offset ? kSlide : kSlide * (i - spec.onset) / double(spec.offset - spec.onset);
    object_z[i] = kObjectZ - slide[i];
  }
  out.contact_point.assign(spec.frames, Eigen::Vector3f(nan, nan, nan));
  out.hand_center.resize(spec.frames);
  auto contact_at = [&](int i) { return Eigen::Vector3d(kObjectX + 0.15, kObjectY, object_z[i]); };
  const Eigen::Vector3d start(0.45, -0.1, 1.4), end(0.45, 0.2, 1.3), hold(0, 0, -kHandRadius);
  for (int i = 0; i < spec.frames; ++i) {
    Eigen::Vector3d h;
    if (i < spec.onset) h = start + (contact_at(spec.onset) + hold - start) * (double(i) / spec.onset);
    else if (i <= spec.offset) h = contact_at(i) + hold, out.contact_point[i] = contact_at(i).cast<float>();
    else h = contact_at(spec.offset) + hold + (end - contact_at(spec.offset) - hold) * (double(i - spec.offset) / (spec.frames - 1 - spec.offset));
    out.hand_center[i] = h.cast<float>();
  }
  out.object_center0 = Eigen::Vector3f(kObjectX, kObjectY, kObjectZ);

  // SEQ/
  std::vector<double> times(spec.frames);
  {
    std::filesystem::remove_all(seq_dir);
    RgbdSequenceWriter writer(seq_dir, cam);
    for (int i = 0; i < spec.frames; ++i) {
      times[i] = 1000.0 + i / 30.0;
      RgbdFrame f;
      f.index = i;
      f.timestamp = times[i];
      f.depth = DepthImage(cam.width, cam.height);
      f.color = ColorImage(cam.width, cam.height);
      for (int v = 0; v < cam.height; ++v)
        for (int u = 0; u < cam.width; ++u) {
          const Eigen::Vector3d d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
          const Hit h = Cast(d, object_z[i], out.hand_center[i].cast<double>());
          *f.depth.at(u, v) = static_cast<float>(h.t);
          for (int k = 0; k < 3; ++k) f.color.at(u, v)[k] = static_cast<uint8_t>(std::lround(255 * h.color[k]));
        }
      writer.Write(f);
    }
    writer.Finish();
  }

  // RUN/: the frame-0 model and its exact motion.
  std::filesystem::remove_all(run_dir);
  std::filesystem::create_directories(run_dir);
  PointCloud model;
  std::vector<uint8_t> labels;
  for (int v = spec.pixel_stride / 2; v < cam.height; v += spec.pixel_stride)
    for (int u = spec.pixel_stride / 2; u < cam.width; u += spec.pixel_stride) {
      const Eigen::Vector3d d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      const Hit h = Cast(d, object_z[0], out.hand_center[0].cast<double>());
      model.points.push_back(h.p);
      model.normals.push_back(h.n);
      model.colors.push_back(h.color);
      model.pixels.emplace_back(u, v);
      labels.push_back(static_cast<uint8_t>(h.label));
    }
  const size_t n = model.size();
  out.model_points = static_cast<int>(n);
  RunFolder run;
  run.trajectories = PointTrajectories(spec.frames, static_cast<int>(n));
  for (int i = 0; i < spec.frames; ++i)
    for (size_t j = 0; j < n; ++j) {
      Eigen::Vector3f p = model.points[j];
      if (labels[j] == 1) p += out.hand_center[i] - out.hand_center[0];
      if (labels[j] == 2) p.z() -= static_cast<float>(slide[i]);
      run.trajectories.at(i, static_cast<int>(j)) = p;
    }
  RunInteraction it;
  it.number = 1;
  for (int i = spec.onset; i <= spec.offset; ++i) {
    StampedPose c;
    c.timestamp = times[i];
    c.pose.translation() = out.contact_point[i].cast<double>();
    it.contact.push_back(c);
    StampedPose p;
    p.timestamp = times[i];
    p.pose.translation() = Eigen::Vector3d(0, 0, -(slide[i] - slide[spec.onset]));
    it.poses.push_back(p);
  }
  if (spec.write_cluster) {
    // The initial cluster: object points near the contact point (a subset of the segment).
    it.cluster.assign(n, 0);
    for (size_t j = 0; j < n; ++j)
      it.cluster[j] = labels[j] == 2 && (model.points[j] - Eigen::Vector3f(kObjectX + 0.15f, kObjectY, kObjectZ)).norm() < 0.15f;
  }
  size_t segment = 0;
  for (uint8_t l : labels) segment += l == 2;
  Json result;
  result["parameters"] = Json::object();
  result["seed"] = 0;
  result["threads"] = 1;
  result["version"] = "synthetic";
  result["commit"] = "synthetic";
  result["sequence"] = {{"folder", seq_dir}, {"frames", spec.frames}, {"first_frame", 0}, {"timestamps", times}};
  result["model_points"] = n;
  result["stage_seconds"] = Json::object();
  result["interactions"] = Json::array({Json{{"onset_frame", spec.onset},
                                             {"offset_frame", spec.offset},
                                             {"onset_time", times[spec.onset]},
                                             {"offset_time", times[spec.offset]},
                                             {"segment_size", segment},
                                             {"contact_file", run_file::Contact(1)},
                                             {"poses_file", run_file::ObjectPoses(1)}}});
  run.result = result;
  run.model = std::move(model);
  run.labels = std::move(labels);
  run.interactions.push_back(std::move(it));
  WriteRunFolderFiles(run_dir, run);
  return out;
}

}  // namespace cmx
