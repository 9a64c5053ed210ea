#include "registration/graph_blend.h"

#include <cmath>

#include "core/point_kdtree.h"

namespace cmx {

NodeBlend NodeBlend::Build(const PointCloud& model, const PointCloud& nodes, const StiffnessGraph& graph,
                           double spacing) {
  constexpr int kCandidates = 12;
  const int n = static_cast<int>(model.size()), m = static_cast<int>(nodes.size());
  const PointKdTree tree(nodes.points);
  NodeBlend b;
  b.node.resize(n);
  b.weight.resize(n);
  const double inv = 1.0 / (2.0 * spacing * spacing);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    int idx[kCandidates];
    float d2[kCandidates];
    const int found = tree.Knn(model.points[i], kCandidates, idx, d2);
    auto facing = [&](int c) { return nodes.normals[idx[c]].dot(model.normals[i]) > 0.5f; };
    int first = 0;
    while (first < found && !facing(first)) ++first;
    if (first == found) first = 0;
    const int k0 = idx[first];
    int slots = 0;
    double d2_slot[kBlendNodes];
    b.node[i][slots] = k0;
    d2_slot[slots++] = d2[first];
    for (int c = 0; c < found && slots < kBlendNodes; ++c) {
      if (c == first || !facing(c)) continue;
      bool joined = false;
      for (int q = graph.offsets[k0]; q < graph.offsets[k0 + 1] && !joined; ++q) joined = graph.adjacent[q] == idx[c];
      if (!joined) continue;
      b.node[i][slots] = idx[c];
      d2_slot[slots++] = d2[c];
    }
    double sum = 0;
    for (int a = 0; a < kBlendNodes; ++a) {
      if (a >= slots) b.node[i][a] = k0;
      b.weight[i][a] = a < slots ? std::exp(-(d2_slot[a] - d2_slot[0]) * inv) : 0.0;  // relative: no underflow
      sum += b.weight[i][a];
    }
    for (int a = 0; a < kBlendNodes; ++a) b.weight[i][a] /= sum;
  }
  b.untorn_ = b.weight;
  b.moved_offsets.assign(m + 1, 0);
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < kBlendNodes; ++a)
      if (b.weight[i][a] > 0) ++b.moved_offsets[b.node[i][a] + 1];
  for (int k = 0; k < m; ++k) b.moved_offsets[k + 1] += b.moved_offsets[k];
  b.moved.resize(b.moved_offsets[m]);
  std::vector<int> fill(b.moved_offsets.begin(), b.moved_offsets.end() - 1);
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < kBlendNodes; ++a)
      if (b.weight[i][a] > 0) b.moved[fill[b.node[i][a]]++] = {i, a};
  return b;
}

void NodeBlend::Cut(const StiffnessGraph& graph, const std::vector<char>& torn) {
  const int n = static_cast<int>(node.size());
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    const int k0 = node[i][0];
    double sum = 0;
    for (int a = 0; a < kBlendNodes; ++a) {
      weight[i][a] = untorn_[i][a];
      for (int q = graph.offsets[k0]; a > 0 && q < graph.offsets[k0 + 1]; ++q)
        if (graph.adjacent[q] == node[i][a] && torn[graph.adjacent_edge[q]]) weight[i][a] = 0;
      sum += weight[i][a];
    }
    for (int a = 0; a < kBlendNodes; ++a) weight[i][a] /= sum;
  }
}

}  // namespace cmx
