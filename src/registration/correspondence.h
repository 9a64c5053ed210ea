#pragma once
// Correspondences of the non-rigid ICP: each warped model point pairs with the closest frame
// point that passes the distance, normal and colour tests, found through a kd-tree on the frame;
// with a camera, a point hidden behind the frame's surface (or outside the image) gets no pair.
// Chromaticity is also the rigid ICP's colour.
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "core/camera.h"
#include "core/point_cloud.h"
#include "registration/nonrigid_options.h"

namespace cmx {

class PointKdTree;

/// Chromaticity rgb / (r + g + b), blind to shading; near black it is undefined and set to grey
/// (1/3, 1/3, 1/3). The colour the correspondence tests compare (here and in the rigid ICP).
Eigen::Vector3f Chromaticity(const Eigen::Vector3f& rgb);

/// Pairs present in `pairs` (frame index per model point, -1 = none).
int CountPairs(const std::vector<int>& pairs);
/// Replaces the pairs of the points that `given` pairs (-1 = keep *pairs' own); returns the pairs.
int OverlayPairs(const std::vector<int>& given, std::vector<int>* pairs);

/// The frame's nearest depth and point index on a grid of pixel_stride cells (0 and -1 = no
/// point there), from the frame's pixels.
class FrameGrid {
 public:
  void SetCamera(const Camera& camera, int pixel_stride);
  /// Fills the grid from `frame`; without pixels every cell stays empty.
  void Build(const PointCloud& frame);
  /// Grid cell of a point's projection; false outside the image (or behind the camera).
  bool CellOf(const Eigen::Vector3f& p, int* gu, int* gv) const;
  /// False when the point is outside the image or behind a frame surface by more than margin.
  bool Visible(const Eigen::Vector3f& p, float margin) const;
  int width() const { return width_; }
  int height() const { return height_; }
  int Index(int gu, int gv) const { return index_[static_cast<size_t>(gv) * width_ + gu]; }

 private:
  Camera camera_;
  int cell_ = 1, width_ = 0, height_ = 0;
  std::vector<float> z_;
  std::vector<int> index_;
};

class PixelGridNearest;

/// The correspondence search of one registration: Prepare once per frame, then Update after
/// every warp. Reads the correspondence options (max_distance .. occlusion_margin).
class CorrespondenceSearch {
 public:
  explicit CorrespondenceSearch(const NonRigidIcpOptions& options);
  ~CorrespondenceSearch();
  /// Enables the visibility test.
  void SetCamera(const Camera& camera, int pixel_stride);
  /// Indexes `frame` (with the camera its pixel grid's nearest-point search, else a kd-tree;
  /// the pixel grid for the visibility test) and the two clouds' colours.
  void Prepare(const PointCloud& state, const PointCloud& frame);
  /// Pairs of the warped model (points and normals, one per state point) in `corr` (frame
  /// index, -1 = none; its previous pairs bound the search). Returns the pair count.
  int Update(const std::vector<Eigen::Vector3f>& warped, const std::vector<Eigen::Vector3f>& warped_normals,
             const PointCloud& state, const PointCloud& frame, std::vector<int>* corr) const;
  /// Drops the frame's index (it refers to the frame's points).
  void Release();

 private:
  const NonRigidIcpOptions& opt_;
  bool has_camera_ = false;
  Camera camera_;
  FrameGrid grid_;
  std::unique_ptr<PointKdTree> tree_;              // without the camera
  std::unique_ptr<PixelGridNearest> grid_search_;  // with it
  std::vector<Eigen::Vector3f> frame_chroma_, state_chroma_;
};

}  // namespace cmx
