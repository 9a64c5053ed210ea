#pragma once
// The conjugate-gradient preconditioner of the deformation graph's normal equations
// (registration/deformation_graph.h), whose matrix is stored as 6x6 blocks per node row: two
// levels as the paper mode's (registration/two_level_preconditioner.h):
// - block-Jacobi: the inverse of each node's diagonal block;
// - a coarse level: aggregates of graph-connected nodes, each moved by one rigid increment
//   (P_k u = (u_rot, u_t + u_rot x (g_k - c_a))), A_c = P^T H P solved by sparse Cholesky.
// Applied as z = D^-1 r + P A_c^-1 P^T r. Without the coarse level block-Jacobi CG needs
// hundreds of iterations for the smooth modes of the stiff node graph.
#include <Eigen/Core>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <vector>

#include "registration/stiffness_graph.h"

namespace cmx {

class GraphPreconditioner {
 public:
  using Matrix6d = Eigen::Matrix<double, 6, 6>;

  /// The matrix's layout: per node row k the blocks (k, l), l <= k, at [row_offsets[k],
  /// row_offsets[k+1]) with columns block_column; per row k the blocks (l, k), l > k, at
  /// [upper_offsets[k], upper_offsets[k+1]) of upper_block (their rows upper_row). Aggregates of
  /// about `target` nodes grow breadth-first through the edges of `graph` of non-zero weight;
  /// target <= 1: block-Jacobi only. Call again when the graph's weights change.
  void Build(const StiffnessGraph& graph, int target, const std::vector<int>& row_offsets,
             const std::vector<int>& block_column, const std::vector<int>& upper_offsets,
             const std::vector<int>& upper_block, const std::vector<int>& upper_row);
  /// The aggregates' centres from the nodes' positions (the pivots of their rigid increments).
  void Centre(const std::vector<Eigen::Vector3d>& nodes);
  /// Inverts the diagonal blocks and assembles and factorizes A_c from `blocks` (the layout of
  /// Build); the coarse level is skipped when that fails.
  void Factor(const std::vector<Matrix6d>& blocks, const std::vector<int>& diagonal_block);
  /// z = M^-1 r; returns r . z. Called by every thread of a parallel region (orphaned
  /// worksharing), which all get the same value.
  double Apply(const Eigen::VectorXd& r, Eigen::VectorXd* z);

  int aggregate_count() const { return na_; }
  bool coarse_factored() const { return coarse_ok_; }

 private:
  int m_ = 0, na_ = 0;
  std::vector<int> agg_, agg_offsets_, agg_members_;
  std::vector<Eigen::Vector3d> centre_, lever_;  // per aggregate; per node: g_k - c_a
  const std::vector<int>* row_offsets_ = nullptr;
  const std::vector<int>* block_column_ = nullptr;
  const std::vector<int>* upper_offsets_ = nullptr;
  const std::vector<int>* upper_block_ = nullptr;
  const std::vector<int>* upper_row_ = nullptr;
  std::vector<int> coarse_offsets_, coarse_column_;  // per aggregate row A: columns B <= A
  std::vector<Matrix6d> coarse_blocks_;
  std::vector<int> coarse_value_;  // 36 per coarse block: Ac.valuePtr() index, -1 above the diagonal
  std::vector<Matrix6d> inverse_;
  std::vector<double> partial_;
  Eigen::SparseMatrix<double> Ac_;  // lower triangle
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>, Eigen::Lower> llt_;
  Eigen::VectorXd rc_, uc_;
  bool coarse_ok_ = false;
};

}  // namespace cmx
