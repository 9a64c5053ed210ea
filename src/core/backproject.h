#pragma once
// RGBD frame -> colored point cloud with normals.
#include <string>

#include "core/camera.h"
#include "core/point_cloud.h"
#include "core/sequence.h"

namespace cmx {

struct BackProjectOptions {
  int pixel_stride = 1;          ///< take every n-th pixel in u and v (>= 1)
  double voxel_size = 0.0;       ///< voxel-grid downsampling edge [m]; 0 = off
  double min_depth = 0.1;        ///< ignore depth below [m]
  double max_depth = 10.0;       ///< ignore depth beyond [m]
  std::string normals = "image"; ///< "image": from the depth neighbourhood (fast); "knn": PCA of k neighbours
  int normal_radius_px = 2;      ///< image normals: half-width of the central differences [px]
  double max_depth_jump = 0.05;  ///< image normals: neighbours farther in depth than this are not used [m]
  int knn = 12;                  ///< knn normals: neighbours per point

  template <class F>
  void ForEachField(F&& f) {
    f("pixel_stride", pixel_stride, "take every n-th pixel (>= 1)");
    f("voxel_size", voxel_size, "voxel downsampling edge [m]: 0 = off, else in [1e-4, 1]");
    f("min_depth", min_depth, "minimum depth [m], >= 0");
    f("max_depth", max_depth, "maximum depth [m], in (min_depth, 100]");
    f("normals", normals, "normal estimation: image | knn");
    f("normal_radius_px", normal_radius_px, "image normals: neighbourhood half-width [px]");
    f("max_depth_jump", max_depth_jump, "image normals: depth discontinuity [m]");
    f("knn", knn, "knn normals: neighbours per point");
  }
  void Check() const;
};

/// Back-projects every valid pixel (stride / voxel as set); points without a valid normal
/// (isolated pixels) are dropped. Normals face the camera (n . p < 0).
PointCloud BackProjectFrame(const RgbdFrame& frame, const Camera& camera, const BackProjectOptions& options = {});
/// The same into an existing cloud, reusing its memory (for per-frame loops).
void BackProjectFrameInto(const RgbdFrame& frame, const Camera& camera, const BackProjectOptions& options, PointCloud* out);

}  // namespace cmx
