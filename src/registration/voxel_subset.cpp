#include "registration/voxel_subset.h"

#include <cmath>
#include <unordered_map>

namespace cmx {

std::vector<int> VoxelSubset(const std::vector<Eigen::Vector3f>& points, double voxel) {
  struct Cell {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0, best = -1;
    double best_d2 = 0;
  };
  auto key = [voxel](const Eigen::Vector3f& p) {
    const long long x = static_cast<long long>(std::floor(p.x() / voxel)) & 0x1fffff;
    const long long y = static_cast<long long>(std::floor(p.y() / voxel)) & 0x1fffff;
    const long long z = static_cast<long long>(std::floor(p.z() / voxel)) & 0x1fffff;
    return (x << 42) | (y << 21) | z;
  };
  std::unordered_map<long long, Cell> cells;
  for (const Eigen::Vector3f& p : points) {
    Cell& c = cells[key(p)];
    c.sum += p.cast<double>();
    ++c.count;
  }
  for (int i = 0; i < static_cast<int>(points.size()); ++i) {
    Cell& c = cells[key(points[i])];
    const double d2 = (points[i].cast<double>() - c.sum / c.count).squaredNorm();
    if (c.best < 0 || d2 < c.best_d2) c.best = i, c.best_d2 = d2;  // ties: the lower index
  }
  std::vector<char> chosen(points.size(), 0);
  for (const auto& [k, c] : cells) chosen[c.best] = 1;
  std::vector<int> subset;
  for (int i = 0; i < static_cast<int>(points.size()); ++i)
    if (chosen[i]) subset.push_back(i);
  return subset;
}

}  // namespace cmx
