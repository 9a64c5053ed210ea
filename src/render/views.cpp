#include "render/views.h"

#include <algorithm>
#include <cmath>

namespace cmx {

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

}  // namespace cmx
