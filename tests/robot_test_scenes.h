#pragma once
// Small synthetic object segments for the robot tests: a door with a handle bar, a flat panel,
// a pitcher-like body with a handle, a noisy half cylinder. Camera frame, metres.
#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

namespace cmx {
namespace robot_test {

struct Segment {
  std::vector<Eigen::Vector3f> points, normals;
  void Add(const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    points.push_back(p.cast<float>());
    normals.push_back(n.normalized().cast<float>());
  }
};

struct Cylinder {
  Eigen::Vector3d center, axis;  // axis unit
  double radius, length;
};

// Samples the part of a cylinder's side facing the camera (at the origin), `step` apart.
inline void SampleCylinder(const Cylinder& c, double step, Segment& s, double noise, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  const Eigen::Vector3d e1 = c.axis.unitOrthogonal(), e2 = c.axis.cross(e1);
  const int nl = std::max(2, static_cast<int>(c.length / step)), na = std::max(8, static_cast<int>(2 * M_PI * c.radius / step));
  for (int i = 0; i <= nl; ++i) {
    for (int j = 0; j < na; ++j) {
      const double phi = 2 * M_PI * j / na;
      const Eigen::Vector3d n = std::cos(phi) * e1 + std::sin(phi) * e2;
      const Eigen::Vector3d p = c.center + (i * c.length / nl - 0.5 * c.length) * c.axis + c.radius * n;
      if (n.dot(-p) <= 0) continue;  // back side: not seen
      // Normals get noisier with the depth noise (about 1 deg per 0.5 mm here).
      s.Add(p + noise * Eigen::Vector3d(g(rng), g(rng), g(rng)), n + 35.0 * noise * Eigen::Vector3d(g(rng), g(rng), g(rng)));
    }
  }
}

struct Door {
  Eigen::Isometry3d T_cam_door;    // door frame: panel in z = 0, x in [0, w] from the hinge, y up the door, +z to the camera
  double width = 0.8, height = 1.6;
  Cylinder handle;                 // camera frame
  Eigen::Vector3d hinge_axis, hinge_point, contact;  // camera frame
  Segment segment;
};

// A door seen at an angle, 1.8 m away, with a vertical handle bar (radius 1 cm, 20 cm long,
// centre 5 cm in front of the panel) on two posts. `with_handle` = false gives a flat panel.
inline Door MakeDoor(double noise, bool with_handle = true, unsigned seed = 1) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Door d;
  // Door axes in the camera frame: x to the right (yawed 25 deg), y up (camera y down), z towards the camera.
  const Eigen::Matrix3d yaw = Eigen::AngleAxisd(25 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  Eigen::Matrix3d R;
  R.col(0) = yaw * Eigen::Vector3d::UnitX();
  R.col(1) = -Eigen::Vector3d::UnitY();
  R.col(2) = R.col(0).cross(R.col(1));
  d.T_cam_door.setIdentity();
  d.T_cam_door.linear() = R;
  d.T_cam_door.translation() = Eigen::Vector3d(-0.45, 0.6, 1.9);
  if (d.T_cam_door.linear().col(2).dot(-d.T_cam_door.translation()) < 0) std::abort();  // must face the camera
  const double step = 0.01;
  const Eigen::Vector3d n = R.col(2);
  for (double x = 0; x <= d.width; x += step) {
    for (double y = 0; y <= d.height; y += step) {
      const Eigen::Vector3d p = d.T_cam_door * Eigen::Vector3d(x, y, 0);
      d.segment.Add(p + noise * Eigen::Vector3d(g(rng), g(rng), g(rng)), n);
    }
  }
  d.handle.center = d.T_cam_door * Eigen::Vector3d(0.7, 0.9, 0.05);
  d.handle.axis = R.col(1);
  d.handle.radius = 0.01;
  d.handle.length = 0.2;
  if (with_handle) {
    SampleCylinder(d.handle, 0.004, d.segment, noise, rng);
    for (double yy : {0.83, 0.97}) {  // posts from the panel to the bar
      SampleCylinder({d.T_cam_door * Eigen::Vector3d(0.7, yy, 0.025), R.col(2), 0.006, 0.04}, 0.004, d.segment, noise, rng);
    }
  }
  d.hinge_axis = R.col(1);
  d.hinge_point = d.T_cam_door.translation();
  d.contact = d.handle.center + d.handle.radius * (d.T_cam_door.linear().col(2));
  return d;
}

struct Pitcher {
  Cylinder body, handle;
  Eigen::Vector3d contact;
  Segment segment;
};

// A pitcher-like body (radius 8 cm, 22 cm tall, 1.1 m away) with a vertical handle bar 13 cm
// from its axis, facing the camera side-on, plus the handle's two connectors.
inline Pitcher MakePitcher(double noise, unsigned seed = 2) {
  std::mt19937_64 rng(seed);
  Pitcher p;
  const Eigen::Vector3d up(0, -1, 0), side = Eigen::Vector3d(1, 0, 0.3).normalized();
  p.body = {Eigen::Vector3d(0.0, 0.1, 1.1), up, 0.08, 0.22};
  SampleCylinder(p.body, 0.005, p.segment, noise, rng);
  p.handle = {p.body.center + 0.13 * side, up, 0.011, 0.10};
  SampleCylinder(p.handle, 0.004, p.segment, noise, rng);
  for (double h : {-0.05, 0.05}) {
    SampleCylinder({p.body.center + 0.105 * side + h * up, side, 0.007, 0.05}, 0.004, p.segment, noise, rng);
  }
  const Eigen::Vector3d to_cam = (-p.handle.center).normalized();
  p.contact = p.handle.center + p.handle.radius * (to_cam - up * up.dot(to_cam)).normalized();
  return p;
}

}  // namespace robot_test
}  // namespace cmx
