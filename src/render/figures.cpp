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
#include "core/log.h"
#include "core/options.h"
#include "core/output_dir.h"
#include "core/run_folder.h"
#include "core/trajectories.h"
#include "core/trajectory_io.h"
#include "render/panels.h"
#include "render/run_data.h"
#include "render/views.h"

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

constexpr Rgb8 kAxis[3] = {{255, 60, 60}, {60, 255, 60}, {80, 160, 255}};  // x, y, z of a local frame

void AddFrame(RenderScene& scene, const LocalFrame& fr, const Eigen::Isometry3d& T, const RenderOptions& o) {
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
  Density density;                // of the model's samples (point sizes of framed views)
};

// Renders with a depth cue: points further from the view are darker (by up to
// render.depth_shading over the model's depth range), so flat-colored surfaces stay readable.
// Per vertex and deterministic; layers drawn on top (depth_test off) keep their exact color.
ColorImage RenderFramed(const Context& cx, const RenderScene& scene, const ViewCamera& v, const Framing& framing) {
  const double strength = cx.o.depth_shading;
  if (strength <= 0) return cx.renderer.Render(scene, v).color;
  const double dc = (v.T_view_world * framing.center).z(), r = framing.radius;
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

ColorImage RenderView(const Context& cx, const RenderScene& scene, int view) { return RenderFramed(cx, scene, cx.views.at(view), cx.framing); }

ColorImage ColorPanel(const Context& cx, int frame) {
  return FitInto(ReadColorPng(cx.seq.rgb_path(frame)), cx.o.width, cx.o.height, kPanelBackground);
}

// Contact point at a frame, from any interaction (nullptr when none is in contact).
const Eigen::Vector3f* ContactAt(const RunData& run, int frame) {
  for (const RunDataInteraction& it : run.interactions) {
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
    Caption(panels.back(), "frame " + std::to_string(f) + ": colour");
    for (size_t v = 0; v < std::min<size_t>(2, cx.views.size()); ++v) {
      scene.layers[0].size = cx.point_size[v];
      panels.push_back(RenderView(cx, scene, v));
      Caption(panels.back(), "frame " + std::to_string(f) + ": tracked model, view " + std::to_string(v + 1));
    }
  }
  char scale[32];
  std::snprintf(scale, sizeof scale, "%g", cx.o.displacement_scale);
  return WithLegend(Compose(panels, 1 + static_cast<int>(std::min<size_t>(2, cx.views.size())), cx.o.width, cx.o.height, cx.o.gutter),
                    {{kActorColor, "actor"},
                     {kBackgroundColor, "background"},
                     {kContactAreaColor, "contact area"},
                     {kDisplacementColor, std::string("motion to the next frame (x") + scale + ")"}});
}

// Model indices (non-actor) within the contact radius of the interaction's first contact point,
// found at the onset frame and shown in the initial state.
std::vector<uint8_t> ContactArea(const Context& cx, const RunDataInteraction& it) {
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

ColorImage SegmentationFigure(const Context& cx, const RunDataInteraction& it) {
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
    static const char* kTitles[] = {"model (frame ", "contact area and moving cluster", "object segment"};
    Caption(panels.back(), panel == 0 ? kTitles[0] + std::to_string(run.first_frame) + ")" : kTitles[panel]);
  }
  return WithLegend(Compose(panels, 3, cx.o.width, cx.o.height, cx.o.gutter),
                    {{kContactColor, "contact area"}, {kSegmentColor, "moving cluster / object segment"}});
}

// Mean of (a sample of) the interaction's color frames, as a panel.
ColorImage Accumulation(const Context& cx, const RunDataInteraction& it) {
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

ColorImage PoseFigure(const Context& cx, const RunDataInteraction& it, std::vector<std::string>* notes) {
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
  auto motion_at = [&](int f) {
    const auto m = it.motion.find(f);
    return m == it.motion.end() ? Eigen::Isometry3d::Identity() : m->second;
  };
  // The view is framed on the object over its motion (render.views; fixed render.look_at views stay).
  ViewCamera view = cx.views.at(cx.pose_view);
  Framing framing = cx.framing;
  float ps = cx.point_size[cx.pose_view];
  if (!object.empty() && cx.o.look_at.empty()) {
    PointCloud swept;
    const Eigen::Isometry3f T_end = (it.motion.empty() ? Eigen::Isometry3d::Identity() : it.motion.rbegin()->second).cast<float>();
    for (const Eigen::Vector3f& p : object) swept.points.push_back(p), swept.points.push_back(T_end * p);
    framing = FrameModel(swept);
    framing.radius = std::max(framing.radius, 2 * cx.o.axis_length);  // the axes fit too
    view = MakeViews(cx.o, framing, cx.seq.camera()).at(static_cast<size_t>(cx.pose_view));
    ps = cx.o.point_size > 0 ? static_cast<float>(cx.o.point_size) : AutoPointSize(cx.density, framing, view);
  }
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
  Caption(panels.back(), "mean colour, frames " + std::to_string(it.onset) + "-" + std::to_string(it.offset));
  {  // before
    RenderScene s = base();
    s.layers.push_back(DrawLayer::Points(object, {kSegmentColor}, ps));
    AddFrame(s, frame, Eigen::Isometry3d::Identity(), cx.o);
    s.layers.push_back(ContactMarker3d(origin.cast<float>(), ps));
    panels.push_back(RenderFramed(cx, s, view, framing));
    Caption(panels.back(), "before: frame " + std::to_string(it.onset));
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
    panels.push_back(RenderFramed(cx, s, view, framing));
    Caption(panels.back(), "trajectory: " + std::to_string(k) + " of " + std::to_string(with_pose.size()) + " poses");
  }
  {  // after
    const Eigen::Isometry3d T = it.motion.empty() ? Eigen::Isometry3d::Identity() : it.motion.rbegin()->second;
    RenderScene s = base();
    s.layers.push_back(DrawLayer::Points(moved(T), {kSegmentColor}, ps));
    AddFrame(s, frame, T, cx.o);
    s.layers.push_back(ContactMarker3d((T * origin).cast<float>(), ps));
    panels.push_back(RenderFramed(cx, s, view, framing));
    Caption(panels.back(), "after: frame " + std::to_string(it.motion.empty() ? it.onset : it.motion.rbegin()->first));
  }
  return WithLegend(Compose(panels, 4, cx.o.width, cx.o.height, cx.o.gutter),
                    {{kSegmentColor, "object"},
                     {kContactColor, "contact point and its path"},
                     {kAxis[0], "x"},
                     {kAxis[1], "y"},
                     {kAxis[2], "z (local frame)"}});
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
  Context cx{run, seq, options, views, framing, renderer, {}, {}, 3, 0, 0, ModelDensity(run.model, seq.camera())};
  cx.model_colors.reserve(run.model.size());
  for (const auto& c : run.model.colors) cx.model_colors.push_back(ToRgb8(c));
  const Density& density = cx.density;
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
  for (const RunDataInteraction& it : run.interactions) {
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
