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
  /// Bilateral filter of the depth before back-projection (as KinectFusion-class trackers
  /// smooth sensor depth): its half-width on a surface 1 m away, DepthFilterRadiusPx pixels
  /// (spatial sigma = half of it), so that it covers the same surface at any resolution; 0 =
  /// off, the raw depth (the paper; the pipeline's default is 5 mm) [m].
  double depth_filter_radius = 0;
  double depth_filter_sigma = 0.01;  ///< bilateral filter: depth-difference sigma [m]
  /// The filter runs only on frames whose DepthNoise reaches this: noise-free depth stays as
  /// it is (0 = every frame) [m at 1 m].
  double depth_filter_min_noise = 0.0005;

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
    f("depth_filter_radius", depth_filter_radius, "bilateral depth filter half-width before back-projection, on a surface 1 m away: fx times this pixels, at most 10 (0 = off, the raw depth, the paper) [m]");
    f("depth_filter_sigma", depth_filter_sigma, "bilateral depth filter: depth-difference sigma [m]");
    f("depth_filter_min_noise", depth_filter_min_noise, "bilateral depth filter: only on frames whose depth noise (mean |second difference| along rows / z^2) reaches this (0 = always) [m at 1 m]");
  }
  void Check() const;
};

/// The bilateral filter's half-width in pixels: fx * depth_filter_radius rounded, at most 10
/// (0 = no filter).
int DepthFilterRadiusPx(const BackProjectOptions& options, const Camera& camera);

/// Whether BackProjectFrame filters this depth: a half-width of at least a pixel and, unless
/// depth_filter_min_noise is 0, DepthNoise at least depth_filter_min_noise.
bool DepthFilterApplies(const DepthImage& depth, const BackProjectOptions& options, const Camera& camera);

/// The depth's noise level: the mean absolute second difference of depth along rows, over
/// pixel triples on one surface (steps under 2 % of the depth), each divided by z^2 (sensor
/// noise grows with the square of the depth) [m at 1 m]. 0 without such triples.
double DepthNoise(const DepthImage& depth);

/// Back-projects every valid pixel (stride / voxel as set); points without a valid normal
/// (isolated pixels) are dropped. Normals face the camera (n . p < 0).
PointCloud BackProjectFrame(const RgbdFrame& frame, const Camera& camera, const BackProjectOptions& options = {});
/// The same into an existing cloud, reusing its memory (for per-frame loops).
void BackProjectFrameInto(const RgbdFrame& frame, const Camera& camera, const BackProjectOptions& options, PointCloud* out);

}  // namespace cmx
