#pragma once
// Off-screen point and line rendering (OSMesa, legacy fixed-function GL; no display, no window).
// The GL headers stay in renderer.cpp. Rendering is deterministic: flat colors, square points,
// no blending or anti-aliasing, one fixed draw order, so the same input gives identical pixels.
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/image.h"

namespace cmx {

using Rgb8 = std::array<uint8_t, 3>;

/// A pinhole view in the computer-vision convention (x right, y down, z forward), like
/// cmx::Camera, placed in the frame the points live in ("world"; for cmx runs: the sensor's
/// camera frame). A pixel centre is at integer (u, v), v counting rows from the top.
struct ViewCamera {
  int width = 640;     ///< image width [px]
  int height = 480;    ///< image height [px]
  double fx = 525.0;   ///< focal length x [px]
  double fy = 525.0;   ///< focal length y [px]
  double cx = 319.5;   ///< principal point x [px]
  double cy = 239.5;   ///< principal point y [px]
  double near_m = 0.01;  ///< near clipping distance [m]
  double far_m = 100.0;  ///< far clipping distance [m]
  Eigen::Isometry3d T_view_world = Eigen::Isometry3d::Identity();

  /// A view at `eye` looking at `target`, `up` pointing up in the image; square pixels, the
  /// principal point in the image centre, horizontal field of view `fov_x_deg`.
  static ViewCamera LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up,
                           int width, int height, double fov_x_deg);
  /// Pixel of a world point (its view-frame z must be > 0).
  Eigen::Vector2d Project(const Eigen::Vector3d& p_world) const;
  /// Throws std::invalid_argument naming the field when a value is impossible.
  void Check() const;
};

/// One draw call: points (GL_POINTS, square, `size` px) or line segments (GL_LINES, vertices in
/// pairs, `size` px wide). Colors: one per vertex, or a single color for all.
struct DrawLayer {
  enum class Kind { kPoints, kLines };
  Kind kind = Kind::kPoints;
  std::vector<Eigen::Vector3f> vertices;  ///< world frame [m]
  std::vector<Rgb8> colors;               ///< size 1 or vertices.size()
  float size = 2.0f;                      ///< point size or line width [px]
  bool depth_test = true;                 ///< false: drawn on top of everything drawn before

  static DrawLayer Points(std::vector<Eigen::Vector3f> v, std::vector<Rgb8> c, float size, bool depth_test = true);
  static DrawLayer Lines(std::vector<Eigen::Vector3f> v, std::vector<Rgb8> c, float width, bool depth_test = true);
};

/// Layers are drawn in order.
struct RenderScene {
  Rgb8 background{0, 0, 0};
  std::vector<DrawLayer> layers;
};

struct RenderedImage {
  ColorImage color;
  Image<uint8_t, 1> coverage;  ///< 255 where something was drawn, 0 = background
};

/// Owns one OSMesa context; use one renderer per thread. Throws std::runtime_error when OSMesa
/// cannot create a context.
class OffscreenRenderer {
 public:
  OffscreenRenderer();
  ~OffscreenRenderer();
  OffscreenRenderer(const OffscreenRenderer&) = delete;
  OffscreenRenderer& operator=(const OffscreenRenderer&) = delete;

  /// Renders the scene from the view; image size = the view's size. Throws
  /// std::invalid_argument on a bad view or layer (color count, size).
  RenderedImage Render(const RenderScene& scene, const ViewCamera& view);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cmx
