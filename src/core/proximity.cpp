#include "core/proximity.h"

#include <algorithm>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>

#include "core/point_kdtree.h"

namespace cmx {

namespace {

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(int n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int Find(int i) {
    while (parent[i] != i) {
      parent[i] = parent[parent[i]];
      i = parent[i];
    }
    return i;
  }
  void Union(int a, int b) {
    a = Find(a);
    b = Find(b);
    if (a == b) return;
    if (a < b) std::swap(a, b);
    parent[a] = b;  // the root is the lowest index: independent of the order of unions
  }
};

}  // namespace

std::vector<int> ProximityComponents(const std::vector<Eigen::Vector3f>& points, double threshold,
                                     std::vector<int>* sizes) {
  const int n = static_cast<int>(points.size());
  std::vector<int> comp(n, -1);
  if (sizes) sizes->clear();
  if (n == 0) return comp;
  const PointKdTree index(points);
  // Neighbour lists in parallel (each point's list is independent), unions serially.
  std::vector<std::vector<int>> nbrs(n);
  const float r = static_cast<float>(threshold);
#pragma omp parallel
  {
    std::vector<std::pair<int, float>> found;
#pragma omp for schedule(dynamic, 256)
    for (int i = 0; i < n; ++i) {
      index.Radius(points[i], r, &found);
      for (const auto& [j, d2] : found)
        if (j > i && d2 < r * r) nbrs[i].push_back(j);
    }
  }
  UnionFind uf(n);
  for (int i = 0; i < n; ++i)
    for (int j : nbrs[i]) uf.Union(i, j);

  // Number components by decreasing size, ties by their lowest point index (= the root).
  std::vector<int> root_size(n, 0);
  for (int i = 0; i < n; ++i) ++root_size[uf.Find(i)];
  std::vector<int> roots;
  for (int i = 0; i < n; ++i)
    if (uf.Find(i) == i) roots.push_back(i);
  std::stable_sort(roots.begin(), roots.end(), [&](int a, int b) { return root_size[a] > root_size[b]; });
  std::vector<int> id_of_root(n, -1);
  for (size_t k = 0; k < roots.size(); ++k) id_of_root[roots[k]] = static_cast<int>(k);
  for (int i = 0; i < n; ++i) comp[i] = id_of_root[uf.Find(i)];
  if (sizes) {
    sizes->resize(roots.size());
    for (size_t k = 0; k < roots.size(); ++k) (*sizes)[k] = root_size[roots[k]];
  }
  return comp;
}

std::vector<int> GrowRegion(const std::vector<Eigen::Vector3f>& points, int seed, double threshold) {
  const int n = static_cast<int>(points.size());
  if (seed < 0 || seed >= n) throw std::invalid_argument("GrowRegion: seed " + std::to_string(seed) + " out of range");
  const PointKdTree index(points);
  std::vector<uint8_t> seen(n, 0);
  std::vector<int> queue{seed}, region;
  seen[seed] = 1;
  std::vector<std::pair<int, float>> found;
  const float r = static_cast<float>(threshold);
  while (!queue.empty()) {
    const int i = queue.back();
    queue.pop_back();
    region.push_back(i);
    index.Radius(points[i], r, &found);
    for (const auto& [j, d2] : found)
      if (!seen[j] && d2 < r * r) {
        seen[j] = 1;
        queue.push_back(j);
      }
  }
  std::sort(region.begin(), region.end());
  return region;
}

}  // namespace cmx
