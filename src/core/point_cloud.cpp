#include "core/point_cloud.h"

#include <stdexcept>
#include <string>

namespace cmx {

void PointCloud::reserve(size_t n) {
  points.reserve(n);
  normals.reserve(n);
  colors.reserve(n);
  pixels.reserve(n);
}

void PointCloud::clear() {
  points.clear();
  normals.clear();
  colors.clear();
  pixels.clear();
}

void PointCloud::push_back_from(const PointCloud& other, size_t i) {
  points.push_back(other.points[i]);
  if (!other.normals.empty()) normals.push_back(other.normals[i]);
  if (!other.colors.empty()) colors.push_back(other.colors[i]);
  if (!other.pixels.empty()) pixels.push_back(other.pixels[i]);
}

PointCloud PointCloud::Select(const std::vector<int>& indices) const {
  PointCloud out;
  out.reserve(indices.size());
  for (int i : indices) out.push_back_from(*this, static_cast<size_t>(i));
  return out;
}

void PointCloud::CheckConsistent() const {
  const size_t n = points.size();
  if ((!normals.empty() && normals.size() != n) || (!colors.empty() && colors.size() != n) ||
      (!pixels.empty() && pixels.size() != n))
    throw std::invalid_argument("point cloud: arrays differ in length (points " + std::to_string(n) + ", normals " +
                                std::to_string(normals.size()) + ", colors " + std::to_string(colors.size()) +
                                ", pixels " + std::to_string(pixels.size()) + ")");
  for (size_t i = 0; i < n; ++i) {
    if (!points[i].allFinite()) throw std::invalid_argument("point cloud: point " + std::to_string(i) + " is not finite");
    if (!normals.empty() && !normals[i].allFinite())
      throw std::invalid_argument("point cloud: normal " + std::to_string(i) + " is not finite");
  }
}

}  // namespace cmx
