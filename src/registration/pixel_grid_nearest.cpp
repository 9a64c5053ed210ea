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
  int best = -1;
  float best_d2 = max_dist_sq;
  auto test = [&](int gu, int gv) {
    const int k = index_[static_cast<size_t>(gv) * width_ + gu];
    if (k < 0) return;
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
  };
  const double z = q.z();
  if (!(z > std::sqrt(static_cast<double>(max_dist_sq)))) {  // within r of the camera's plane: every cell
    for (int gv = 0; gv < height_; ++gv)
      for (int gu = 0; gu < width_; ++gu) test(gu, gv);
    return best;
  }
  // Every frame point f with |f - q| <= r projects within fx r (1 + |x_q / z_q|) / (z_q - r)
  // pixels of q's projection in u (fy and y_q in v); one pixel more for rounding.
  const double u = camera_.fx * q.x() / z + camera_.cx, v = camera_.fy * q.y() / z + camera_.cy;
  const double ku = camera_.fx * (1 + std::abs(q.x() / z)), kv = camera_.fy * (1 + std::abs(q.y() / z));
  int u0, u1, v0, v1;
  auto window = [&](double r) {
    const double du = ku * r / (z - r) + 1, dv = kv * r / (z - r) + 1;
    auto cell = [&](double x, int n) { return static_cast<int>(std::floor(std::clamp(x / cell_, -1.0, n + 1.0))); };
    u0 = std::max(0, cell(u - du, width_));
    u1 = std::min(width_ - 1, cell(u + du, width_));
    v0 = std::max(0, cell(v - dv, height_));
    v1 = std::min(height_ - 1, cell(v + dv, height_));
  };
  window(std::sqrt(static_cast<double>(max_dist_sq)));
  if (u0 > u1 || v0 > v1) return -1;
  // Rings of cells outward from q's own; each nearer point found narrows the window to its
  // distance, so a query on the surface stops a ring or two past its nearest point.
  const int cu = static_cast<int>(std::floor(std::clamp(u / cell_, -1.0, width_ + 1.0)));
  const int cv = static_cast<int>(std::floor(std::clamp(v / cell_, -1.0, height_ + 1.0)));
  for (int k = 0; cu - k >= u0 || cu + k <= u1 || cv - k >= v0 || cv + k <= v1; ++k) {
    const int before = best;
    const float before_d2 = best_d2;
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
    if (best != before || best_d2 != before_d2) window(std::sqrt(static_cast<double>(best_d2)));
  }
  return best;
}

}  // namespace cmx
