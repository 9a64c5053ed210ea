#pragma once
// Internal: a nanoflann kd-tree over a list of 3D points. Include from .cpp files of cmx_core,
// cmxlib and cmx_eval only (nanoflann's include directory is private to those libraries).
#include <Eigen/Core>
#include <nanoflann.hpp>
#include <utility>
#include <vector>

namespace cmx::detail {

/// Points addressed through an index list (or all of them), as nanoflann's dataset adaptor.
struct PointListAdaptor {
  const std::vector<Eigen::Vector3f>* points = nullptr;
  const int* index = nullptr;  ///< optional subset: tree entry k is points[index[k]]
  size_t count = 0;

  size_t kdtree_get_point_count() const { return count; }
  float kdtree_get_pt(size_t k, size_t dim) const { return (*points)[index ? index[k] : k][dim]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};

class PointIndex {
 public:
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, PointListAdaptor>,
                                                   PointListAdaptor, 3, int>;
  /// Indexes all points (the vector must outlive the index).
  explicit PointIndex(const std::vector<Eigen::Vector3f>& points) : adaptor_{&points, nullptr, points.size()}, tree_(3, adaptor_, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}
  /// Indexes points[subset[k]] (both must outlive the index); results are positions k in subset.
  PointIndex(const std::vector<Eigen::Vector3f>& points, const std::vector<int>& subset)
      : adaptor_{&points, subset.data(), subset.size()}, tree_(3, adaptor_, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}

  size_t size() const { return adaptor_.count; }

  /// Nearest entry: (entry, squared distance); entry -1 when the index is empty.
  std::pair<int, float> Nearest(const Eigen::Vector3f& q) const {
    if (adaptor_.count == 0) return {-1, 0.f};
    int idx = -1;
    float d2 = 0;
    nanoflann::KNNResultSet<float, int> rs(1);
    rs.init(&idx, &d2);
    tree_.findNeighbors(rs, q.data(), nanoflann::SearchParams());
    return {idx, d2};
  }
  /// Entries within `radius` (sorted by distance): (entry, squared distance).
  void Radius(const Eigen::Vector3f& q, float radius, std::vector<std::pair<int, float>>* out) const {
    out->clear();
    if (adaptor_.count == 0) return;
    tree_.radiusSearch(q.data(), radius * radius, *out, nanoflann::SearchParams(32, 0.f, true));
  }

 private:
  PointListAdaptor adaptor_;
  Tree tree_;
};

}  // namespace cmx::detail
