#include "registration/pixel_grid_nearest.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>

#include "core/point_kdtree.h"

namespace cmx {

PixelGridNearest::PixelGridNearest(const PointCloud& frame, const Camera& camera) : frame_(frame), camera_(camera) {
  bool usable = frame.pixels.size() == frame.size() && !frame.empty();
  int g = 0;
  if (usable)
    for (const Eigen::Vector2i& px : frame.pixels) {
      // A coordinate that g already divides leaves it (the common case: one modulo, no gcd).
      if (g == 0 || px.x() % g != 0) g = std::gcd(g, px.x());
      if (g == 0 || px.y() % g != 0) g = std::gcd(g, px.y());
    }
  cell_ = std::max(g, 1);
  width_ = (camera.width + cell_ - 1) / cell_;
  height_ = (camera.height + cell_ - 1) / cell_;
  if (usable) {
    index_.assign(static_cast<size_t>(width_) * height_, -1);
    for (size_t k = 0; k < frame.size() && usable; ++k) {
      const Eigen::Vector2i& px = frame.pixels[k];
      if (px.x() < 0 || px.y() < 0 || px.x() >= camera.width || px.y() >= camera.height || !(frame.points[k].z() > 0)) {
        usable = false;
        break;
      }
      int& c = index_[static_cast<size_t>(px.y() / cell_) * width_ + px.x() / cell_];
      if (c >= 0) usable = false;  // two points in one cell: not a back-projection
      c = static_cast<int>(k);
    }
  }
  if (!usable) {
    index_.clear();
    tree_ = std::make_unique<PointKdTree>(frame.points);
  }
}

PixelGridNearest::~PixelGridNearest() = default;

namespace {

// Squared distance summed in the kd-tree's order, so the same pairs pass the same bound.
float SquaredDistance(const Eigen::Vector3f& q, const Eigen::Vector3f& p) {
  const float tx = q.x() - p.x(), ty = q.y() - p.y(), tz = q.z() - p.z();
  float d2 = 0;
  d2 += tx * tx;
  d2 += ty * ty;
  d2 += tz * tz;
  return d2;
}

// Of exactly equidistant points the one of lower rank: a multiplicative hash of the index, so
// ties on a rendered lattice do not all go one way (the lower index slides a flat face).
uint32_t TieRank(int j) { return static_cast<uint32_t>(j) * 2654435761u; }

}  // namespace

PixelGridNearest::Projected PixelGridNearest::Project(const Eigen::Vector3f& q) const {
  const double z = q.z();
  if (!(z > 0)) return {z, 0, 0, 1, 1};
  return {z, camera_.fx * q.x() / z + camera_.cx, camera_.fy * q.y() / z + camera_.cy, 1 + std::abs(q.x() / z),
          1 + std::abs(q.y() / z)};
}

bool PixelGridNearest::Window(const Projected& q, double r, int* u0, int* u1, int* v0, int* v1) const {
  if (!(q.z > r)) {  // within r of the camera's plane: every cell
    *u0 = 0, *u1 = width_ - 1, *v0 = 0, *v1 = height_ - 1;
    return true;
  }
  // Every frame point f with |f - q| <= r projects within fx r (1 + |x_q / z_q|) / (z_q - r)
  // pixels of q's projection in u (fy and y_q in v); one pixel more for rounding.
  const double du = camera_.fx * r * q.ax / (q.z - r) + 1;
  const double dv = camera_.fy * r * q.ay / (q.z - r) + 1;
  auto cell = [&](double x, int n) { return static_cast<int>(std::floor(std::clamp(x / cell_, -1.0, n + 1.0))); };
  *u0 = std::max(0, cell(q.u - du, width_));
  *u1 = std::min(width_ - 1, cell(q.u + du, width_));
  *v0 = std::max(0, cell(q.v - dv, height_));
  *v1 = std::min(height_ - 1, cell(q.v + dv, height_));
  return *u0 <= *u1 && *v0 <= *v1;
}

template <class Visit, class Narrow>
void PixelGridNearest::Rings(const Projected& pq, int u0, int u1, int v0, int v1, Visit visit, Narrow narrow) const {
  const int cu = static_cast<int>(std::floor(std::clamp(pq.u / cell_, -1.0, width_ + 1.0)));
  const int cv = static_cast<int>(std::floor(std::clamp(pq.v / cell_, -1.0, height_ + 1.0)));
  auto test = [&](int gu, int gv) {
    const int k = index_[static_cast<size_t>(gv) * width_ + gu];
    if (k >= 0) visit(k);
  };
  for (int k = 0; cu - k >= u0 || cu + k <= u1 || cv - k >= v0 || cv + k <= v1; ++k) {
    const int a0 = std::max(u0, cu - k), a1 = std::min(u1, cu + k);
    for (int gv : {cv - k, cv + k}) {
      if (gv >= v0 && gv <= v1)
        for (int gu = a0; gu <= a1; ++gu) test(gu, gv);
      if (k == 0) break;
    }
    const int b0 = std::max(v0, cv - k + 1), b1 = std::min(v1, cv + k - 1);
    for (int gu : {cu - k, cu + k}) {
      if (k > 0 && gu >= u0 && gu <= u1)
        for (int gv = b0; gv <= b1; ++gv) test(gu, gv);
      if (k == 0) break;
    }
    if (!narrow(&u0, &u1, &v0, &v1)) break;
  }
}

int PixelGridNearest::Nearest(const Eigen::Vector3f& q, float max_dist_sq) const {
  if (tree_) return tree_->Nearest(q, max_dist_sq);
  int best = -1;
  float best_d2 = max_dist_sq;
  const Projected pq = Project(q);
  int u0, u1, v0, v1;
  if (!Window(pq, std::sqrt(static_cast<double>(max_dist_sq)), &u0, &u1, &v0, &v1)) return -1;
  // A nearer point found narrows the window to its distance, so a query on the surface stops
  // a ring or two past its nearest point. The window is recomputed only when the distance has
  // shrunk by a fair part (a wider window only costs cells: the answer is the same).
  float window_d2 = max_dist_sq;
  Rings(
      pq, u0, u1, v0, v1,
      [&](int k) {
        const float d2 = SquaredDistance(q, frame_.points[k]);
        if (d2 < best_d2 || (best >= 0 && d2 == best_d2 && TieRank(k) < TieRank(best))) {
          best_d2 = d2;
          best = k;
        }
      },
      [&](int* a0, int* a1, int* b0, int* b1) {
        if (!(best_d2 < 0.5f * window_d2)) return true;
        window_d2 = best_d2;
        return Window(pq, std::sqrt(static_cast<double>(best_d2)), a0, a1, b0, b1);
      });
  return best;
}

int PixelGridNearest::Knn(const Eigen::Vector3f& q, int k, float max_dist_sq, int* indices, float* dist_sq) const {
  if (k <= 0) return 0;
  if (tree_) {
    const int found = tree_->Knn(q, k, indices, dist_sq);
    int n = 0;
    while (n < found && dist_sq[n] < max_dist_sq) ++n;
    return n;
  }
  const Projected pq = Project(q);
  int u0, u1, v0, v1, n = 0;
  if (!Window(pq, std::sqrt(static_cast<double>(max_dist_sq)), &u0, &u1, &v0, &v1)) return 0;
  // Ring by ring; once k are found, the window narrows to the k-th's distance (a point outside
  // it is farther than all k), so the search ends a few rings out instead of at max_dist_sq.
  float ring_kth = -1;
  Rings(
      pq, u0, u1, v0, v1,
      [&](int j) {
        const float d2 = SquaredDistance(q, frame_.points[j]);
        if (!(d2 < max_dist_sq)) return;
        if (n == k && !(d2 < dist_sq[n - 1] || (d2 == dist_sq[n - 1] && TieRank(j) < TieRank(indices[n - 1])))) return;
        int c = n < k ? n++ : k - 1;  // insertion into the sorted list, the last dropped when full
        while (c > 0 && (d2 < dist_sq[c - 1] || (d2 == dist_sq[c - 1] && TieRank(j) < TieRank(indices[c - 1])))) {
          indices[c] = indices[c - 1];
          dist_sq[c] = dist_sq[c - 1];
          --c;
        }
        indices[c] = j;
        dist_sq[c] = d2;
      },
      [&](int* a0, int* a1, int* b0, int* b1) {
        if (n < k || dist_sq[k - 1] == ring_kth) return true;
        ring_kth = dist_sq[k - 1];
        return Window(pq, std::sqrt(static_cast<double>(ring_kth)), a0, a1, b0, b1);
      });
  return n;
}

}  // namespace cmx
