#pragma once
// The nearest frame point within a radius, found on the frame's pixel grid instead of a kd-tree:
// a back-projected frame holds at most one point per grid cell, and every point within r of a
// query projects into a window of cells about the query's projection whose half-width follows
// from r, the query's depth and its offset from the optical axis. The answer is the kd-tree's
// (of exactly equidistant points the one of lower hashed rank, where the tree keeps the first its
// traversal meets) at a cost that does not grow with the frame.
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "core/camera.h"
#include "core/point_cloud.h"

namespace cmx {

class PointKdTree;

class PixelGridNearest {
 public:
  /// Indexes `frame` (which must outlive this and stay unchanged). The grid's cell is the
  /// greatest common divisor of the points' pixel coordinates (the back-projection's stride).
  /// Without pixels, with two points in one cell or a pixel outside the camera's image, every
  /// query goes to a kd-tree (built here). Queries are const and thread-safe.
  PixelGridNearest(const PointCloud& frame, const Camera& camera);
  ~PixelGridNearest();
  PixelGridNearest(const PixelGridNearest&) = delete;
  PixelGridNearest& operator=(const PixelGridNearest&) = delete;

  int size() const { return static_cast<int>(frame_.size()); }
  /// True when queries are answered on the grid (else by the kd-tree).
  bool on_grid() const { return !index_.empty(); }
  /// Index of the nearest point with squared distance below max_dist_sq (finite), or -1.
  int Nearest(const Eigen::Vector3f& query, float max_dist_sq) const;
  /// Up to k nearest points with squared distance below max_dist_sq (finite), closest first
  /// (equidistant: as Nearest chooses); returns how many. The kd-tree's Knn filtered by the
  /// same bound, but for the order of exactly equidistant points.
  int Knn(const Eigen::Vector3f& query, int k, float max_dist_sq, int* indices, float* dist_sq) const;

 private:
  const PointCloud& frame_;
  Camera camera_;
  int cell_ = 1, width_ = 0, height_ = 0;
  std::vector<int> index_;  // per cell: its point, -1 = none; empty = not on the grid
  std::unique_ptr<PointKdTree> tree_;  // only when not on the grid
  // A query's depth, pixel (0 behind the camera) and 1 + |x / z|, 1 + |y / z|: computed once
  // per query, used by every window it narrows to.
  struct Projected {
    double z, u, v, ax, ay;
  };
  Projected Project(const Eigen::Vector3f& q) const;
  // The cells that can hold a point within r of the query; false when none.
  bool Window(const Projected& q, double r, int* u0, int* u1, int* v0, int* v1) const;
  // Visits the points of the window's cells (visit(index)) ring by ring outward from the
  // query's own cell; after each ring narrow(&u0, &u1, &v0, &v1) may shrink the window or end
  // the search (false).
  template <class Visit, class Narrow>
  void Rings(const Projected& q, int u0, int u1, int v0, int v1, Visit visit, Narrow narrow) const;
};

}  // namespace cmx
