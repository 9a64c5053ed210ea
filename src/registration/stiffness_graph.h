#pragma once
// The stiffness term's graph (the paper's §3.2): a fixed kNN graph on the frame-0 model with
// Gaussian weights w_ij = exp(-|x_i - x_j|^2 / (2 sigma_reg^2)), and the residual of one edge,
// the difference of its two ends' transforms about the edge's midpoint m = (x_i + x_j) / 2:
//   T_i - T_j = (angles_i - angles_j,  d_i - d_j + (R_i - I) h + (R_j - I) h),  h = (x_j - x_i) / 2,
// which is zero for any rigid motion and independent of where the world origin is.
#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "registration/nonrigid_options.h"
#include "registration/warp.h"

namespace cmx {

/// The fixed neighbourhood graph of the stiffness term, as undirected edges: the paper's double
/// sum over i and j in N(i) counts a pair twice when each is among the other's neighbours, so
/// an edge's weight is (1 or 2) * w_ij.
struct StiffnessGraph {
  int points = 0;
  std::vector<int> edge_i, edge_j;  ///< endpoints, edge_i < edge_j
  std::vector<double> weight;       ///< multiplicity * w_ij
  std::vector<int> offsets;         ///< CSR per point: adjacency of point p is [offsets[p], offsets[p+1])
  std::vector<int> adjacent;        ///< neighbouring point
  std::vector<int> adjacent_edge;   ///< edge index
  size_t edges() const { return edge_i.size(); }
};

/// kNN graph (k = options.neighbours, edges up to options.neighbour_radius) on the points;
/// with normals (one per point), edges across concave creases beyond options.concave_crease_deg
/// are dropped.
StiffnessGraph BuildStiffnessGraph(const std::vector<Eigen::Vector3f>& points, const NonRigidIcpOptions& options,
                                   const std::vector<Eigen::Vector3f>* normals = nullptr);

/// The graph on the given vertices (sorted indices of graph's), renumbered 0..k-1, weights as
/// they are; *edge_of (if set): per edge of the result, its edge in `graph`.
StiffnessGraph SubGraph(const StiffnessGraph& graph, const std::vector<int>& vertices, std::vector<int>* edge_of);

/// Sets the flagged edges' weights to 0 and the others' back to *untorn (the weights before any
/// tear, saved on the first call); *current holds the flags in force. Returns false when `torn`
/// equals *current. Throws std::invalid_argument unless there is one flag per edge.
bool TearGraphEdges(const std::vector<char>& torn, StiffnessGraph* graph, std::vector<double>* untorn,
                    std::vector<char>* current);

/// Residual of edge e = (i, j) at the parameters th (R_i, R_j: their rotations; h: half the
/// edge vector in the state): (angles_i - angles_j, d_i - d_j + (R_i + R_j - 2I) h).
inline Vector6d StiffnessResidual(const StiffnessGraph& graph, int e, const std::vector<Vector6d>& th,
                                  const Eigen::Matrix3d& Ri, const Eigen::Matrix3d& Rj, const Eigen::Vector3d& h) {
  const int i = graph.edge_i[e], j = graph.edge_j[e];
  Vector6d d;
  d.head<3>() = th[i].head<3>() - th[j].head<3>();
  d.tail<3>() = th[i].tail<3>() - th[j].tail<3>() + (Ri + Rj - 2.0 * Eigen::Matrix3d::Identity()) * h;
  return d;
}

/// Huber loss L(d) = d^2/2 (|d| <= delta), delta (|d| - delta/2) beyond, the paper's psi_delta
/// per component of an edge residual.
inline double Huber(double d, double delta) {
  const double a = std::abs(d);
  return a <= delta ? 0.5 * d * d : delta * (a - 0.5 * delta);
}
/// Its IRLS weight w(d) = L'(d) / d = 1 or delta / |d|, so that d^2 w / 2 has L's gradient at d.
inline double HuberWeight(double d, double delta) {
  const double a = std::abs(d);
  return a <= delta ? 1.0 : delta / a;
}

}  // namespace cmx
