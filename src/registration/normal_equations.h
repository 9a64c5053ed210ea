#pragma once
// The non-rigid ICP's Gauss-Newton normal equations (the paper's energy, Huber by IRLS):
//   E(T) = sum_corr (n_y^T (T_i(x_i) - y))^2 + w_point sum_corr |T_i(x_i) - y|^2
//        + w_stiff sum_edges W_e sum_c psi_delta(D_e,c),
// linearized at the current parameters into H dx = -g with H kept matrix-free: per point its
// data block M_i = n n^T + w_point I, per edge its IRLS weights s_e and half vector h_e. The
// Gauss-Newton matrix uses the edge Jacobians at zero angle (symmetric positive definite and
// cheap to apply); the gradient is exact.
#include <Eigen/Core>
#include <vector>

#include "core/point_cloud.h"
#include "registration/nonrigid_options.h"
#include "registration/stiffness_graph.h"
#include "registration/two_level_preconditioner.h"
#include "registration/warp.h"

namespace cmx {

class NonRigidNormalEquations {
 public:
  /// `graph` and `options` must outlive this (the graph's weights may change between calls).
  NonRigidNormalEquations(const StiffnessGraph& graph, const NonRigidIcpOptions& options);

  /// The state's geometry: half edge vectors h_e = (x_j - x_i) / 2.
  void SetState(const PointCloud& state);
  /// Linearizes E at theta for the pairs corr (frame index per state point, -1 = none), with
  /// lm (Levenberg-Marquardt) + damping added to H's diagonal: fills the gradient, the data
  /// blocks, the edge weights and the preconditioner's diagonal blocks. Returns E(theta).
  double Linearize(const PointCloud& state, const PointCloud& frame, const std::vector<int>& corr,
                   const std::vector<Vector6d>& theta, double lm, TwoLevelPreconditioner* pre);
  /// q = H v (vf: v in float, which the edge pass reads); returns v . q. Called by every thread
  /// of a parallel region (orphaned worksharing), which all get the same value.
  double Apply(const Eigen::VectorXd& v, const Eigen::VectorXf& vf, Eigen::VectorXd* q);
  /// E(th) for the pairs cr; leaves th's rotations in *rotations (one per point).
  double Energy(const PointCloud& state, const PointCloud& frame, const std::vector<int>& cr,
                const std::vector<Vector6d>& th, std::vector<Eigen::Matrix3d>* rotations);

  const Eigen::VectorXd& gradient() const { return g; }
  const std::vector<Eigen::Vector3d>& half_edges() const { return h; }
  const std::vector<Vector6d>& edge_weights() const { return s; }
  const std::vector<Eigen::Matrix3d>& data_blocks() const { return M; }
  double diagonal() const { return diag_damping; }  ///< added to every diagonal entry of H

 private:
  void EdgeProductsChunk(const Eigen::VectorXf& vf, int begin, int end);
  double GatherChunk(const Eigen::VectorXd& v, int begin, int end, Eigen::VectorXd* q);

  const StiffnessGraph& graph;
  const NonRigidIcpOptions& opt;
  std::vector<EulerRotation> rot;     // R and its derivatives at theta, per point
  std::vector<Eigen::Matrix3d> M;     // data block m m^T + w_point I (zero without a pair)
  double diag_damping = 0;            // damping + LM lambda
  std::vector<Vector6d> s;            // per edge: IRLS stiffness weight of each component
  std::vector<Vector6d> sd;           // per edge: s (.) residual
  std::vector<Eigen::Vector3d> h;     // per edge: (x_j - x_i) / 2 in the current state
  // Matrix-free product, edge by edge: each edge's weights and half vector in float (so the CG
  // streams through them), its weighted linearized residual change S_e w_e per product, and per
  // adjacency entry (CSR order) the edge index, negated (~e) where the point is the edge's j.
  struct EdgeEntry {
    float s[6];
    float h[3];
  };
  std::vector<EdgeEntry> edge_coef;
  struct EdgeProduct {
    float sr[3];   // S_rot w_rot
    float st[3];   // S_t w_t
    float hst[3];  // h x S_t w_t
  };
  std::vector<EdgeProduct> edge_prod;
  std::vector<int> adj_edge;
  Eigen::VectorXd g;  // gradient (half), 6n
  std::vector<double> partial_data, partial_stiff, partial_dot;
};

}  // namespace cmx
