#pragma once
// Small analytic scenes for the registration tests and benchmark: textureless rectangles
// ray-cast exactly into a pinhole camera (no synth library, no files).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "core/camera.h"
#include "core/point_cloud.h"
#include "core/sequence.h"

namespace cmx::testscene {

/// The points corner + a * edge_u + b * edge_v, a, b in [0, 1] (edges orthogonal).
struct Rect {
  Eigen::Vector3d corner, edge_u, edge_v;
  Eigen::Vector3f color{0.5f, 0.5f, 0.5f};
  int id = 0;
};

inline Rect Transformed(const Rect& r, const Eigen::Isometry3d& T) {
  Rect o = r;
  o.corner = T * r.corner;
  o.edge_u = T.linear() * r.edge_u;
  o.edge_v = T.linear() * r.edge_v;
  return o;
}

struct Rendered {
  PointCloud cloud;
  std::vector<int> ids;  ///< rect id per point
};

/// The nearest rectangle on the ray t * d (t > 0): its index (-1 = none), t, the hit's
/// coordinates (a, b) in [0, 1] along its edges, and its normal facing the camera.
struct RayHit {
  int rect = -1;
  double t = 1e30, a = 0, b = 0;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
};

inline RayHit CastRay(const std::vector<Rect>& rects, const Eigen::Vector3d& d) {
  RayHit hit;
  for (size_t k = 0; k < rects.size(); ++k) {
    const Rect& r = rects[k];
    Eigen::Vector3d n = r.edge_u.cross(r.edge_v).normalized();
    const double nd = n.dot(d);
    if (std::abs(nd) < 1e-9) continue;
    const double t = n.dot(r.corner) / nd;
    if (t <= 0 || t >= hit.t) continue;
    const Eigen::Vector3d p = t * d - r.corner;
    const double a = p.dot(r.edge_u) / r.edge_u.squaredNorm(), b = p.dot(r.edge_v) / r.edge_v.squaredNorm();
    if (a < 0 || a > 1 || b < 0 || b > 1) continue;
    hit = RayHit{static_cast<int>(k), t, a, b, nd > 0 ? -n : n};
  }
  return hit;
}

/// Ray-casts every stride-th pixel (skipping `margin` pixels at the image border); the nearest
/// rectangle hit gives the point, its normal (facing the camera) and color.
inline Rendered Render(const std::vector<Rect>& rects, const Camera& cam, int stride = 1, int margin = 0) {
  Rendered out;
  for (int v = margin; v < cam.height - margin; v += stride) {
    for (int u = margin; u < cam.width - margin; u += stride) {
      const Eigen::Vector3d d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      const RayHit hit = CastRay(rects, d);
      if (hit.rect < 0) continue;
      out.cloud.points.push_back((hit.t * d).cast<float>());
      out.cloud.normals.push_back(hit.normal.cast<float>());
      out.cloud.colors.push_back(rects[hit.rect].color);
      out.cloud.pixels.emplace_back(u, v);
      out.ids.push_back(rects[hit.rect].id);
    }
  }
  return out;
}

/// The images of a full-resolution render (stride 1): depth and colour of every pixel hit.
inline RgbdFrame Images(const Rendered& rendered, const Camera& cam, int index, double timestamp) {
  RgbdFrame fr;
  fr.index = index;
  fr.timestamp = timestamp;
  fr.depth = DepthImage(cam.width, cam.height, 0.0f);
  fr.color = ColorImage(cam.width, cam.height, 0);
  for (size_t i = 0; i < rendered.cloud.size(); ++i) {
    const auto& px = rendered.cloud.pixels[i];
    *fr.depth.at(px.x(), px.y()) = rendered.cloud.points[i].z();
    for (int c = 0; c < 3; ++c) fr.color.at(px.x(), px.y())[c] = static_cast<uint8_t>(255 * rendered.cloud.colors[i][c]);
  }
  return fr;
}

/// A rigid motion of the bumps scene (RenderBumps): 2 degrees about the middle of the scene, 2 m
/// away, plus 2 cm; its points move by up to about 4 cm.
inline Eigen::Isometry3d TurnAndShift() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(2.0 * M_PI / 180.0, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()).toRotationMatrix();
  const Eigen::Vector3d centre(0, 0, 2.0);
  T.translation() = centre - T.linear() * centre + Eigen::Vector3d(0.012, -0.008, 0.015);
  return T;
}

/// A 320x240 camera with the field of view of a Kinect (fx = 262.5).
inline Camera SmallCamera() {
  Camera c;
  c.width = 320;
  c.height = 240;
  c.fx = c.fy = 262.5;
  c.cx = 159.5;
  c.cy = 119.5;
  return c;
}

// Door scene (camera frame: x right, y down, z forward): a wall (id 1) left of a 0.6 m door
// panel (id 2) 2 m away, a 5 mm gap between them, a floor (id 4) below and a background wall
// (id 3) 0.8 m behind. The door turns about its hinge, the vertical line x = 0.005, z = 2.
constexpr int kWall = 1, kDoor = 2, kBackground = 3, kFloor = 4;
inline Eigen::Vector3d DoorHinge() { return {0.005, 0.0, 2.0}; }

/// Rigid motion of the door panel opened by `angle` [rad] (its far edge comes towards the camera).
inline Eigen::Isometry3d DoorMotion(double angle) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T.translation() = DoorHinge() - T.linear() * DoorHinge();
  return T;
}

inline std::vector<Rect> DoorScene(double angle) {
  std::vector<Rect> rects;
  Rect wall{{-1.2, -0.7, 2.0}, {1.2, 0, 0}, {0, 1.4, 0}, {0.30f, 0.55f, 0.80f}, kWall};
  Rect door{{0.005, -0.7, 2.0}, {0.6, 0, 0}, {0, 1.4, 0}, {0.80f, 0.35f, 0.20f}, kDoor};
  Rect back{{-2.0, -1.5, 2.8}, {4.0, 0, 0}, {0, 2.2, 0}, {0.60f, 0.60f, 0.55f}, kBackground};
  Rect floor{{-2.0, 0.7, 1.0}, {4.0, 0, 0}, {0, 0, 1.8}, {0.45f, 0.40f, 0.35f}, kFloor};
  rects.push_back(wall);
  rects.push_back(Transformed(door, DoorMotion(angle)));
  rects.push_back(back);
  rects.push_back(floor);
  return rects;
}

/// Room corner (floor, back wall, side wall, a box on the floor): constrains all 6 DOF of a
/// rigid motion with point-to-plane terms.
inline std::vector<Rect> CornerScene(const Eigen::Isometry3d& T = Eigen::Isometry3d::Identity()) {
  std::vector<Rect> rects = {
      {{-1.0, 0.5, 1.2}, {2.0, 0, 0}, {0, 0, 1.4}, {0.5f, 0.4f, 0.3f}, 1},          // floor (y = 0.5)
      {{-1.0, -0.8, 2.6}, {2.0, 0, 0}, {0, 1.3, 0}, {0.7f, 0.7f, 0.6f}, 2},         // back wall
      {{-0.7, -0.8, 1.2}, {0, 0, 1.4}, {0, 1.3, 0}, {0.3f, 0.6f, 0.3f}, 3},         // side wall (x = -0.7)
      {{0.1, 0.2, 1.8}, {0.3, 0, 0}, {0, 0.3, 0}, {0.8f, 0.2f, 0.2f}, 4},           // box front
      {{0.1, 0.2, 1.8}, {0, 0, 0.3}, {0, 0.3, 0}, {0.8f, 0.3f, 0.2f}, 5},           // box side
      {{0.1, 0.2, 1.8}, {0.3, 0, 0}, {0, 0, 0.3}, {0.8f, 0.2f, 0.3f}, 6},           // box top
  };
  for (Rect& r : rects) r = Transformed(r, T);
  return rects;
}

/// A bumpy wall z = 2 + A sin(2 pi x / L) sin(2 pi y / L) (A = 3 cm, L = 30 cm) filling the view,
/// moved by T: geometric texture everywhere, so every neighbourhood constrains all six
/// degrees of freedom. Ray-cast by Newton iterations on the ray depth.
inline Rendered RenderBumps(const Camera& cam, int stride, int margin, const Eigen::Isometry3d& T = Eigen::Isometry3d::Identity()) {
  const double A = 0.03, k = 2 * M_PI / 0.3;
  const Eigen::Isometry3d Tinv = T.inverse();
  auto f = [&](const Eigen::Vector3d& p) {  // implicit surface in the surface frame
    return p.z() - 2.0 - A * std::sin(k * p.x()) * std::sin(k * p.y());
  };
  auto grad = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector3d(-A * k * std::cos(k * p.x()) * std::sin(k * p.y()),
                           -A * k * std::sin(k * p.x()) * std::cos(k * p.y()), 1.0);
  };
  Rendered out;
  for (int v = margin; v < cam.height - margin; v += stride) {
    for (int u = margin; u < cam.width - margin; u += stride) {
      const Eigen::Vector3d d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      double t = 2.0;
      bool ok = false;
      for (int it = 0; it < 50; ++it) {
        const Eigen::Vector3d p = Tinv * (t * d);
        const double fv = f(p);
        const double df = grad(p).dot(Tinv.linear() * d);
        if (std::abs(df) < 1e-9) break;
        const double step = fv / df;
        t -= std::clamp(step, -0.05, 0.05);
        if (std::abs(step) < 1e-12) {
          ok = true;
          break;
        }
      }
      if (!ok) continue;
      const Eigen::Vector3d ps = Tinv * (t * d);
      Eigen::Vector3d nrm = (T.linear() * grad(ps)).normalized();
      if (nrm.dot(d) > 0) nrm = -nrm;
      out.cloud.points.push_back((t * d).cast<float>());
      out.cloud.normals.push_back(nrm.cast<float>());
      out.cloud.colors.push_back(Eigen::Vector3f(0.6f, 0.5f, 0.4f));
      out.cloud.pixels.emplace_back(u, v);
      out.ids.push_back(1);
    }
  }
  return out;
}

inline double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

inline double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

}  // namespace cmx::testscene
