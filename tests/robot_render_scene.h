#pragma once
// A door with a bar handle, ray-cast analytically into a 640x480 depth image (the geometry and
// camera of scenes/door_open.json), optionally with kinect-like noise (axial sigma of Nguyen et
// al. 2012 and 1/8 px disparity quantization), then back-projected by the core's
// BackProjectFrame: the normals and sampling the pipeline really gives the robot stage (the
// pipeline's model: every 2nd pixel, 1 cm voxels).
#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "core/backproject.h"
#include "core/camera.h"
#include "core/sequence.h"

namespace cmx {
namespace robot_test {

struct RenderedDoor {
  Camera camera;
  Eigen::Isometry3d T_world_cam;
  // Truth in the camera frame.
  Eigen::Vector3d handle_center, handle_axis, hinge_point, hinge_axis, door_normal, contact;
  double handle_radius = 0.011, handle_length = 0.12;
  std::vector<Eigen::Vector3f> points, normals;  // the object segment (door panel + handle), camera frame
  PointCloud all;                                 // the whole frame (door, wall around it)
};

namespace detail {
// Ray o + s d against a finite cylinder (axis through c along unit a, radius r, half length h).
inline double HitCylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& c,
                          const Eigen::Vector3d& a, double r, double h) {
  const Eigen::Vector3d w = o - c;
  const Eigen::Vector3d dp = d - a * a.dot(d), wp = w - a * a.dot(w);
  const double A = dp.squaredNorm(), B = 2 * dp.dot(wp), C = wp.squaredNorm() - r * r;
  const double disc = B * B - 4 * A * C;
  if (A < 1e-12 || disc < 0) return -1;
  for (double s : {(-B - std::sqrt(disc)) / (2 * A), (-B + std::sqrt(disc)) / (2 * A)}) {
    if (s > 0 && std::abs(a.dot(w + s * d)) <= h) return s;
  }
  return -1;
}
}  // namespace detail

inline RenderedDoor RenderDoor(bool kinect_noise, const BackProjectOptions& sampling = {}, unsigned seed = 3) {
  RenderedDoor out;
  // World: z up, the door in the wall plane y = 0, front face at y = -0.02 towards the camera.
  const Eigen::Vector3d cam_pos(0.5, -1.7, 1.35), look_at(0.05, -0.2, 1.0), up(0, 0, 1);
  const Eigen::Vector3d zc = (look_at - cam_pos).normalized(), xc = zc.cross(up).normalized(), yc = zc.cross(xc);
  out.T_world_cam.setIdentity();
  out.T_world_cam.linear() << xc, yc, zc;
  out.T_world_cam.translation() = cam_pos;
  const double front = -0.02, x0 = -0.4, x1 = 0.4, z0 = 0.0, z1 = 2.0;
  const Eigen::Vector3d bar_c(x1 - 0.07 - 0.06, front - 0.05, 1.0), bar_a(1, 0, 0);
  const double bar_r = out.handle_radius, bar_h = out.handle_length / 2;
  const Eigen::Vector3d post_a(0, 1, 0);

  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  const Camera& cam = out.camera;
  RgbdFrame frame;
  frame.depth = DepthImage(cam.width, cam.height, 0.0f);
  frame.color = ColorImage(cam.width, cam.height, 128);
  std::vector<uint8_t> on_object(static_cast<size_t>(cam.width) * cam.height, 0);
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d d =
          (out.T_world_cam.linear() * Eigen::Vector3d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0)).normalized();
      double best = 1e9;
      bool object = false;
      // Wall / door plane y = front (the door) or y = 0 (the wall around it; not the object).
      if (d.y() > 1e-9) {
        const double s = (front - cam_pos.y()) / d.y();
        const Eigen::Vector3d p = cam_pos + s * d;
        if (p.x() >= x0 && p.x() <= x1 && p.z() >= z0 && p.z() <= z1) {
          best = s, object = true;
        } else {
          best = -cam_pos.y() / d.y();
        }
      }
      const double sb = detail::HitCylinder(cam_pos, d, bar_c, bar_a, bar_r, bar_h);
      if (sb > 0 && sb < best) best = sb, object = true;
      for (double end : {-1.0, 1.0}) {  // standoffs at the bar's ends
        const Eigen::Vector3d pc = bar_c + end * (bar_h - 0.01) * bar_a + Eigen::Vector3d(0, 0.025, 0);
        const double sp = detail::HitCylinder(cam_pos, d, pc, post_a, 0.8 * bar_r, 0.025);
        if (sp > 0 && sp < best) best = sp, object = true;
      }
      if (best >= 1e8) continue;
      double z = best * d.dot(zc);
      if (kinect_noise) {
        const double sigma = 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4);
        z += sigma * g(rng);
        const double fb = cam.fx * 0.075, disparity = std::round(8.0 * fb / z) / 8.0;  // 1/8 px steps
        z = fb / disparity;
      }
      z = std::round(z * cam.depth_scale) / cam.depth_scale;
      *frame.depth.at(u, v) = static_cast<float>(z);
      on_object[static_cast<size_t>(v) * cam.width + u] = object;
    }
  }
  const PointCloud cloud = BackProjectFrame(frame, cam, sampling);
  out.all = cloud;
  for (size_t i = 0; i < cloud.size(); ++i) {
    if (on_object[static_cast<size_t>(cloud.pixels[i].y()) * cam.width + cloud.pixels[i].x()]) {
      out.points.push_back(cloud.points[i]);
      out.normals.push_back(cloud.normals[i]);
    }
  }
  const Eigen::Isometry3d T_cam_world = out.T_world_cam.inverse();
  out.handle_center = T_cam_world * bar_c;
  out.handle_axis = T_cam_world.linear() * bar_a;
  out.hinge_point = T_cam_world * Eigen::Vector3d(x0, front, 0.0);
  out.hinge_axis = T_cam_world.linear() * Eigen::Vector3d::UnitZ();
  out.door_normal = T_cam_world.linear() * Eigen::Vector3d(0, -1, 0);
  // The hand touches the bar's front.
  out.contact = T_cam_world * (bar_c + Eigen::Vector3d(0, -bar_r, 0));
  return out;
}

}  // namespace robot_test
}  // namespace cmx
