#pragma once
// Pinhole camera model of a registered RGBD sensor (camera.json: docs/formats.md §2).
#include <Eigen/Core>
#include <string>

namespace cmx {

struct Camera {
  int width = 640;            ///< image width [px]
  int height = 480;           ///< image height [px]
  double fx = 525.0;          ///< focal length x [px]
  double fy = 525.0;          ///< focal length y [px]
  double cx = 319.5;          ///< principal point x [px]
  double cy = 239.5;          ///< principal point y [px]
  double depth_scale = 5000;  ///< depth PNG units per metre

  /// Point in the camera frame (x right, y down, z forward) seen at pixel (u, v) with depth z [m].
  Eigen::Vector3f BackProject(float u, float v, float z) const {
    return {static_cast<float>((u - cx) * z / fx), static_cast<float>((v - cy) * z / fy), z};
  }
  /// Pixel coordinates of a camera-frame point (z must be > 0).
  Eigen::Vector2f Project(const Eigen::Vector3f& p) const {
    return {static_cast<float>(fx * p.x() / p.z() + cx), static_cast<float>(fy * p.y() / p.z() + cy)};
  }
  bool InImage(float u, float v) const { return u >= 0 && v >= 0 && u <= width - 1 && v <= height - 1; }

  /// Throws std::invalid_argument naming the field when a value is impossible.
  void Check() const;
};

/// The TUM RGB-D default intrinsics (freiburg "ROS default"), used for captured sequences
/// without camera.json.
inline Camera TumDefaultCamera() { return Camera{}; }

/// Reads camera.json ({"width","height","fx","fy","cx","cy","depth_scale"}); throws
/// std::runtime_error naming the file and the problem.
Camera ReadCameraJson(const std::string& path);
void WriteCameraJson(const std::string& path, const Camera& camera);

}  // namespace cmx
