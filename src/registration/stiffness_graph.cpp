#include "registration/stiffness_graph.h"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <utility>

#include "core/point_kdtree.h"

namespace cmx {

namespace {

// The CSR adjacency of g's edges (offsets, adjacent, adjacent_edge).
void FillAdjacency(StiffnessGraph* graph) {
  StiffnessGraph& g = *graph;
  const int n = g.points;
  g.offsets.assign(static_cast<size_t>(n) + 1, 0);
  for (size_t e = 0; e < g.edges(); ++e) {
    ++g.offsets[g.edge_i[e] + 1];
    ++g.offsets[g.edge_j[e] + 1];
  }
  for (int p = 0; p < n; ++p) g.offsets[p + 1] += g.offsets[p];
  g.adjacent.resize(g.offsets[n]);
  g.adjacent_edge.resize(g.offsets[n]);
  std::vector<int> fill(g.offsets.begin(), g.offsets.end() - 1);
  for (size_t e = 0; e < g.edges(); ++e) {
    const int a = g.edge_i[e], b = g.edge_j[e];
    g.adjacent[fill[a]] = b;
    g.adjacent_edge[fill[a]++] = static_cast<int>(e);
    g.adjacent[fill[b]] = a;
    g.adjacent_edge[fill[b]++] = static_cast<int>(e);
  }
}

}  // namespace

StiffnessGraph BuildStiffnessGraph(const std::vector<Eigen::Vector3f>& points, const NonRigidIcpOptions& options,
                                   const std::vector<Eigen::Vector3f>* normals) {
  options.Check();
  if (normals && normals->size() != points.size()) {
    throw std::invalid_argument("stiffness graph: " + std::to_string(normals->size()) + " normals for " +
                                std::to_string(points.size()) + " points");
  }
  const bool cut_creases = normals && options.concave_crease_deg > 0;
  const float cos_crease = static_cast<float>(std::cos(options.concave_crease_deg * M_PI / 180.0));
  // Concave: the normals converge along the edge. Needs consistently oriented normals.
  auto across_concave_crease = [&](int i, int j) {
    const Eigen::Vector3f& ni = (*normals)[i];
    const Eigen::Vector3f& nj = (*normals)[j];
    return ni.dot(nj) < cos_crease && (nj - ni).dot(points[j] - points[i]) < 0;
  };
  const int n = static_cast<int>(points.size());
  StiffnessGraph g;
  g.points = n;
  g.offsets.assign(static_cast<size_t>(n) + 1, 0);
  if (n < 2) return g;
  const int k = std::min(options.neighbours, n - 1);
  const float r2 = static_cast<float>(options.neighbour_radius * options.neighbour_radius);
  const double inv2s2 = 1.0 / (2.0 * options.sigma_reg * options.sigma_reg);
  PointKdTree tree(points);
  // Directed kNN pairs (i, j in N(i)), stored as (min, max) so both directions of a pair meet.
  std::vector<std::pair<long long, double>> directed(static_cast<size_t>(n) * k, {-1, 0.0});
#pragma omp parallel
  {
    std::vector<int> idx(static_cast<size_t>(k) + 1);
    std::vector<float> d2(static_cast<size_t>(k) + 1);
#pragma omp for schedule(static)
    for (int i = 0; i < n; ++i) {
      const int found = tree.Knn(points[i], k + 1, idx.data(), d2.data());
      int used = 0;
      for (int m = 0; m < found && used < k; ++m) {
        const int j = idx[m];
        if (j == i) continue;
        auto& slot = directed[static_cast<size_t>(i) * k + used++];
        if (d2[m] > r2 || (cut_creases && across_concave_crease(i, j))) continue;
        const long long a = std::min(i, j), b = std::max(i, j);
        slot = {a * n + b, std::exp(-static_cast<double>(d2[m]) * inv2s2)};
      }
    }
  }
  directed.erase(std::remove_if(directed.begin(), directed.end(), [](const auto& e) { return e.first < 0; }),
                 directed.end());
  std::sort(directed.begin(), directed.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  for (size_t m = 0; m < directed.size();) {
    size_t e = m;
    double w = 0;
    while (e < directed.size() && directed[e].first == directed[m].first) w += directed[e++].second;
    g.edge_i.push_back(static_cast<int>(directed[m].first / n));
    g.edge_j.push_back(static_cast<int>(directed[m].first % n));
    g.weight.push_back(w);
    m = e;
  }
  FillAdjacency(&g);
  return g;
}

StiffnessGraph SubGraph(const StiffnessGraph& graph, const std::vector<int>& vertices, std::vector<int>* edge_of) {
  std::vector<int> local(graph.points, -1);
  for (size_t k = 0; k < vertices.size(); ++k) local[vertices[k]] = static_cast<int>(k);
  StiffnessGraph g;
  g.points = static_cast<int>(vertices.size());
  if (edge_of) edge_of->clear();
  for (size_t e = 0; e < graph.edges(); ++e) {
    const int a = local[graph.edge_i[e]], b = local[graph.edge_j[e]];
    if (a < 0 || b < 0) continue;
    g.edge_i.push_back(a);  // sorted vertices keep edge_i < edge_j
    g.edge_j.push_back(b);
    g.weight.push_back(graph.weight[e]);
    if (edge_of) edge_of->push_back(static_cast<int>(e));
  }
  FillAdjacency(&g);
  return g;
}

bool TearGraphEdges(const std::vector<char>& torn, StiffnessGraph* graph, std::vector<double>* untorn,
                    std::vector<char>* current) {
  if (torn.size() != graph->edges()) {
    throw std::invalid_argument("non-rigid ICP: " + std::to_string(torn.size()) + " edge flags for " +
                                std::to_string(graph->edges()) + " graph edges");
  }
  if (torn == *current) return false;
  if (untorn->empty()) *untorn = graph->weight;
  for (size_t e = 0; e < torn.size(); ++e) graph->weight[e] = torn[e] ? 0.0 : (*untorn)[e];
  *current = torn;
  return true;
}

}  // namespace cmx
