#pragma once
// The conjugate-gradient preconditioner of the non-rigid ICP's normal equations, two levels:
// - block-Jacobi: the inverse of each point's 6x6 diagonal block;
// - a coarse level: aggregates of graph-connected points, each moved by one rigid increment
//   (prolongation P_i u = (u_rot, u_t + u_rot x (x_i - c_a))), which the stiffness term does not
//   penalize inside an aggregate. A_c = P^T H P is solved exactly (sparse Cholesky, its pattern
//   analysed once per set of aggregates). The low-frequency modes of the stiff graph, which
//   block-Jacobi CG needs hundreds of iterations for, live in this space.
// Applied as z = Pinv r + P A_c^-1 P^T r (additive), symmetric positive definite.
#include <Eigen/Core>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <vector>

#include "core/point_cloud.h"
#include "registration/stiffness_graph.h"

namespace cmx {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

/// Inverse of a symmetric positive definite 6x6 matrix (reads its lower triangle); false when
/// A is not definite.
bool InverseSpd6(const Matrix6d& A, Matrix6d* inv);

class TwoLevelPreconditioner {
 public:
  /// Sizes the block-Jacobi level for `points` points.
  void Resize(int points);
  /// Block-Jacobi: stores the inverse of point k's diagonal block H (its diagonal's inverse
  /// where H is not definite). Thread-safe for distinct k.
  void SetBlock(int k, const Matrix6d& H) {
    if (!InverseSpd6(H, &Pinv[k])) Pinv[k] = H.diagonal().cwiseMax(1e-12).cwiseInverse().asDiagonal();
  }
  /// Aggregates of about `target` points grown breadth-first through the graph's edges not
  /// flagged in `cut` (null: none); no coarse level when target <= 1 or the graph has fewer
  /// than 2 target points.
  void BuildAggregates(const StiffnessGraph& graph, int target, const std::vector<char>* cut);
  /// The aggregates' centres in the state (the pivots of their rigid increments); after every
  /// BuildAggregates and for every new state.
  void CentreAggregates(const PointCloud& state);
  /// Assembles A_c = P^T H P from the normal equations' current terms (h: half edge vectors,
  /// s: per edge weights, M: per point data blocks, diag_damping: added to H's diagonal) and
  /// factorizes it; the coarse level is skipped when that fails.
  void Factor(const StiffnessGraph& graph, const std::vector<Eigen::Vector3d>& h, const std::vector<Vector6d>& s,
              const std::vector<Eigen::Matrix3d>& M, double diag_damping);
  /// z = M^-1 r; returns r . z. Called by every thread of a parallel region (orphaned
  /// worksharing), which all get the same value.
  double Apply(const Eigen::VectorXd& r, const PointCloud& state, Eigen::VectorXd* z);

  /// Aggregate id per point (empty before the first coarse level).
  const std::vector<int>& aggregates() const { return agg; }
  int aggregate_count() const { return na; }
  bool coarse_factored() const { return coarse_ok; }

 private:
  std::vector<Matrix6d> Pinv;  // block-Jacobi: inverse of the diagonal block, per point
  std::vector<double> partial;
  int na = 0;
  std::vector<int> agg, agg_offsets, agg_members;
  std::vector<int> cpair_a, cpair_b, cpair_offsets, cpair_edges;
  std::vector<int> agg_pair_offsets, agg_pairs;
  std::vector<Eigen::Vector3d> agg_centre;
  std::vector<Eigen::Vector3d> lever;  // per point: x_i - c_a, the arm of its aggregate's rotation
  Eigen::SparseMatrix<double> Ac;      // lower triangle
  std::vector<int> diag_index;         // 21 per aggregate (r >= c)
  std::vector<int> off_index;          // 36 per coarse pair: block (b, a), b > a
  std::vector<Matrix6d> pair_aa, pair_bb, pair_ba;
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>, Eigen::Lower> llt;
  Eigen::VectorXd rc, uc;
  bool coarse_ok = false;
};

}  // namespace cmx
