#pragma once
// The one 3D kd-tree of cmx, over a point array (nanoflann inside the .cpp, so this header
// stays light). Queries are const and thread-safe: run them from parallel loops.
#include <Eigen/Core>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

namespace cmx {

class PointKdTree {
 public:
  /// Indexes `points`, which must outlive the tree and stay unchanged while it is used.
  explicit PointKdTree(const std::vector<Eigen::Vector3f>& points, int leaf_size = 16);
  ~PointKdTree();
  PointKdTree(const PointKdTree&) = delete;
  PointKdTree& operator=(const PointKdTree&) = delete;

  int size() const;
  /// Index of the nearest point with squared distance below max_dist_sq, or -1 if none.
  /// Of equidistant points, the first the traversal meets (so the tree's shape decides).
  int Nearest(const Eigen::Vector3f& query, float max_dist_sq = std::numeric_limits<float>::infinity(),
              float* dist_sq = nullptr) const;
  /// Up to k nearest points, closest first; returns how many were found.
  int Knn(const Eigen::Vector3f& query, int k, int* indices, float* dist_sq) const;
  /// Points within `radius`, closest first, as (index, squared distance).
  void Radius(const Eigen::Vector3f& query, float radius, std::vector<std::pair<int, float>>* out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cmx
