#include "registration/pixel_grid_nearest.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "core/point_kdtree.h"

namespace cmx {

PixelGridNearest::PixelGridNearest(const PointCloud& frame, const Camera& camera) : frame_(frame), camera_(camera) {
  bool usable = frame.pixels.size() == frame.size() && !frame.empty();
  int g = 0;
  if (usable)
    for (const Eigen::Vector2i& px : frame.pixels) g = std::gcd(g, std::gcd(px.x(), px.y()));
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

int PixelGridNearest::Nearest(const Eigen::Vector3f& q, float max_dist_sq) const {
  if (tree_) return tree_->Nearest(q, max_dist_sq);
  // Window of the points within r: |u_f - u_q| <= fx r (1 + |x_q / z_q|) / (z_q - r) for any
  // frame point f with |f - q| <= r (and the same in v); one pixel more for rounding. A query
  // within r of the camera's plane searches the whole grid.
  const double r = std::sqrt(static_cast<double>(max_dist_sq));
  int u0 = 0, u1 = width_ - 1, v0 = 0, v1 = height_ - 1;
  if (q.z() > r) {
    const double z = q.z(), u = camera_.fx * q.x() / z + camera_.cx, v = camera_.fy * q.y() / z + camera_.cy;
    const double du = camera_.fx * r * (1 + std::abs(q.x() / z)) / (z - r) + 1;
    const double dv = camera_.fy * r * (1 + std::abs(q.y() / z)) / (z - r) + 1;
    auto clamp = [](double x, int hi) { return static_cast<int>(std::clamp(x, -1.0, static_cast<double>(hi) + 1)); };
    u0 = std::max(u0, clamp(std::floor((u - du) / cell_), width_));
    u1 = std::min(u1, clamp(std::floor((u + du) / cell_), width_));
    v0 = std::max(v0, clamp(std::floor((v - dv) / cell_), height_));
    v1 = std::min(v1, clamp(std::floor((v + dv) / cell_), height_));
  }
  int best = -1;
  float best_d2 = max_dist_sq;
  for (int gv = v0; gv <= v1; ++gv) {
    const int* row = index_.data() + static_cast<size_t>(gv) * width_;
    for (int gu = u0; gu <= u1; ++gu) {
      const int k = row[gu];
      if (k < 0) continue;
      const Eigen::Vector3f& p = frame_.points[k];
      // Summed in the kd-tree's order, so the same pairs pass the same bound.
      const float tx = q.x() - p.x(), ty = q.y() - p.y(), tz = q.z() - p.z();
      float d2 = 0;
      d2 += tx * tx;
      d2 += ty * ty;
      d2 += tz * tz;
      if (d2 < best_d2 || (best >= 0 && d2 == best_d2 && k < best)) {
        best_d2 = d2;
        best = k;
      }
    }
  }
  return best;
}

}  // namespace cmx
