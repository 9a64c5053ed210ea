#include "core/point_kdtree.h"

#include <nanoflann.hpp>

namespace cmx {
namespace {

struct CloudAdaptor {
  const std::vector<Eigen::Vector3f>* points;
  size_t kdtree_get_point_count() const { return points->size(); }
  float kdtree_get_pt(int i, size_t d) const { return (*points)[i][d]; }
  template <class B>
  bool kdtree_get_bbox(B&) const { return false; }
};

using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, CloudAdaptor, float, int>,
                                                 CloudAdaptor, 3, int>;

// 1-NN result set that starts with a finite radius, so the search prunes everything farther
// than the rejection distance from the start.
struct NearestWithin {
  float best_dist;
  int best = 0;
  bool found = false;
  explicit NearestWithin(float max_dist_sq) : best_dist(max_dist_sq) {}
  size_t size() const { return found ? 1 : 0; }
  bool full() const { return found; }
  bool addPoint(float dist, int index) {
    // nanoflann offers only points strictly closer than worstDist(), so of equidistant points
    // the first it meets stays.
    if (dist < best_dist) {
      best_dist = dist;
      best = index;
      found = true;
    }
    return true;
  }
  float worstDist() const { return best_dist; }
};

}  // namespace

struct PointKdTree::Impl {
  CloudAdaptor adaptor;
  Tree tree;
  Impl(const std::vector<Eigen::Vector3f>& points, int leaf_size)
      : adaptor{&points}, tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(static_cast<size_t>(leaf_size))) {}
};

PointKdTree::PointKdTree(const std::vector<Eigen::Vector3f>& points, int leaf_size)
    : impl_(std::make_unique<Impl>(points, leaf_size < 1 ? 1 : leaf_size)) {}

PointKdTree::~PointKdTree() = default;

int PointKdTree::size() const { return static_cast<int>(impl_->adaptor.points->size()); }

int PointKdTree::Nearest(const Eigen::Vector3f& query, float max_dist_sq, float* dist_sq) const {
  if (impl_->adaptor.points->empty()) return -1;
  NearestWithin result(max_dist_sq);
  impl_->tree.findNeighbors(result, query.data(), nanoflann::SearchParams());
  if (!result.found) return -1;
  if (dist_sq) *dist_sq = result.best_dist;
  return result.best;
}

int PointKdTree::Knn(const Eigen::Vector3f& query, int k, int* indices, float* dist_sq) const {
  if (impl_->adaptor.points->empty() || k <= 0) return 0;
  nanoflann::KNNResultSet<float, int, size_t> result(static_cast<size_t>(k));
  result.init(indices, dist_sq);
  impl_->tree.findNeighbors(result, query.data(), nanoflann::SearchParams());
  return static_cast<int>(result.size());
}

void PointKdTree::Radius(const Eigen::Vector3f& query, float radius, std::vector<std::pair<int, float>>* out) const {
  out->clear();
  if (impl_->adaptor.points->empty()) return;
  impl_->tree.radiusSearch(query.data(), radius * radius, *out, nanoflann::SearchParams(32, 0.f, true));
}

}  // namespace cmx
