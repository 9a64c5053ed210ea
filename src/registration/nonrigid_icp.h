#pragma once
// Non-rigid ICP of the paper (§3.2): a warp field of one 6DOF rigid transform per model point
// (registration/warp.h), minimizing
//   E(T) = sum_corr (n_y^T (T_i(x_i) - y))^2 + w_point sum_corr |T_i(x_i) - y|^2
//        + w_stiff sum_i sum_{j in N(i)} w_ij psi_delta(T_i - T_j)
// on a fixed kNN graph of the frame-0 model (registration/stiffness_graph.h), psi_delta the sum
// of the Huber losses of the 6 components of the difference about the pair's midpoint.
// Each correspondence update (registration/correspondence.h) is followed by Levenberg-Marquardt
// steps on the Gauss-Newton normal equations (registration/normal_equations.h), solved by
// conjugate gradient (registration/pcg.h) with a two-level preconditioner
// (registration/two_level_preconditioner.h). docs/nonrigid.md says why each piece is what it is.
// With options.node_spacing > 0 the warp is a deformation graph instead
// (registration/deformation_graph.h), behind the same interface.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <vector>

#include "core/camera.h"
#include "core/point_cloud.h"
#include "registration/nonrigid_options.h"
#include "registration/stiffness_graph.h"
#include "registration/warp.h"

namespace cmx {

class DeformationGraphIcp;

/// One Gauss-Newton step, for the callback and the result.
struct NonRigidIteration {
  int icp_iteration = 0;          ///< correspondence update this step belongs to (0-based)
  int gauss_newton_iteration = 0; ///< step index (0-based, over the whole call)
  double energy = 0;              ///< E before the step (with this step's correspondences)
  int correspondences = 0;
  int cg_iterations = 0;
  double cg_relative_residual = 0;  ///< |H dx + g| / |g| at CG exit
  double max_step = 0;              ///< largest point displacement of the step [m]
  double max_step_rotation_deg = 0; ///< largest point rotation of the step, after the trust region [deg]
  double energy_after = 0;          ///< E after the step (same correspondences)
  double lm_lambda = 0;             ///< damping used
  bool accepted = true;             ///< false: E rose, the step was undone and lambda raised
};

using NonRigidCallback = std::function<void(const NonRigidIteration&)>;

struct NonRigidIcpResult {
  std::vector<Vector6d> parameters;           ///< per point (alpha, beta, gamma, dx, dy, dz) about the state point
  std::vector<Eigen::Isometry3f> transforms;  ///< the same as transforms of the camera frame: warped = T_i * state point
  std::vector<Eigen::Vector3f> warped_points;       ///< camera frame [m]
  std::vector<Eigen::Vector3f> warped_normals;
  std::vector<int> correspondence;  ///< frame point of each model point in the last step, -1 = none
  int icp_iterations = 0;
  int gauss_newton_iterations = 0;
  int cg_iterations = 0;                 ///< total over all steps
  double cg_relative_residual = 0;       ///< at exit of the last step's CG
  bool converged = false;                ///< stopped by a convergence test, not the iteration cap
  int correspondences = 0;               ///< pairs used in the last step
  std::vector<double> energy;            ///< before each step, then after the last one
  std::vector<NonRigidIteration> iterations;
  // Wall time per phase [s].
  double seconds_index = 0;            ///< kd-tree (and pixel grid) on the frame
  double seconds_correspondences = 0;  ///< nearest neighbours + rejection
  double seconds_assembly = 0;         ///< Jacobians, normal equations, preconditioner, energy
  double seconds_coarse = 0;           ///< coarse preconditioner level: assembly + sparse Cholesky
  double seconds_cg = 0;               ///< conjugate-gradient iterations (incl. coarse solves)
  double seconds_total = 0;
};

/// Non-rigid ICP with its buffers: construct once for a model (builds the stiffness graph),
/// then register the model's successive states to frames without reallocating.
class NonRigidIcp {
 public:
  /// `model`: the frame-0 model (positions define the graph and its weights).
  NonRigidIcp(const PointCloud& model, const NonRigidIcpOptions& options);
  /// With the stiffness graph given (e.g. a part of a model's graph: registration/active_region.h);
  /// the paper's warp only (throws std::invalid_argument when options.node_spacing > 0).
  NonRigidIcp(StiffnessGraph graph, const NonRigidIcpOptions& options);
  ~NonRigidIcp();
  NonRigidIcp(const NonRigidIcp&) = delete;
  NonRigidIcp& operator=(const NonRigidIcp&) = delete;

  const NonRigidIcpOptions& options() const;
  /// Enables the visibility test (options.occlusion_margin): frames come from this camera,
  /// back-projected every `pixel_stride` pixels (PointCloud::pixels are full-image pixels).
  void SetCamera(const Camera& camera, int pixel_stride);
  /// The stiffness term's graph: between model points, or between the nodes in graph mode.
  const StiffnessGraph& graph() const;
  /// Model index of each vertex of graph() (0 .. n-1, or the nodes' points in graph mode).
  const std::vector<int>& graph_points() const { return graph_points_; }
  /// Removes the flagged graph edges (one flag per edge of graph(); unflagged ones are
  /// restored) from the stiffness term and from the coarse aggregates, e.g. where the motion
  /// tracked so far has torn the model apart: the Huber term's constant pull across a door's
  /// gap would otherwise slide the textureless wall along with the panel.
  void TearEdges(const std::vector<char>& torn);

  /// Warps `state` (the model in its previous state: same points, same order; colors are
  /// compared with the frame's) to `frame`. `initial`: per-point parameters (about the state's
  /// points) to start from; empty = identity. Throws std::invalid_argument on degenerate input
  /// (empty, too few points, collinear, non-finite, size mismatch).
  NonRigidIcpResult Register(const PointCloud& state, const PointCloud& frame,
                             const std::vector<Vector6d>& initial = {}, const NonRigidCallback& callback = {});

  /// Register, with the pairs of some points given (frame index per state point, -1 = searched
  /// as usual; e.g. optical flow pairs, registration/image_flow.h): in every correspondence
  /// update they replace those points' searched pairs.
  NonRigidIcpResult RegisterWithPairs(const PointCloud& state, const PointCloud& frame, const std::vector<int>& given_pairs,
                                      const std::vector<Vector6d>& initial = {}, const NonRigidCallback& callback = {});

  /// Gauss-Newton on fixed correspondences (frame index per state point, -1 = none): the same
  /// energy without correspondence updates; runs max_icp_iterations * gauss_newton_iterations steps.
  NonRigidIcpResult Solve(const PointCloud& state, const PointCloud& frame, const std::vector<int>& correspondence,
                          const std::vector<Vector6d>& initial = {}, const NonRigidCallback& callback = {});

  /// E(parameters) for fixed correspondences (graph mode: the nodes at their points' parameters).
  double Energy(const PointCloud& state, const PointCloud& frame, const std::vector<int>& correspondence,
                const std::vector<Vector6d>& parameters) const;

  /// Aggregates of the coarse preconditioner level (aggregate id per point; empty when off or
  /// in graph mode).
  const std::vector<int>& aggregates() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;                 // the paper's warp, one transform per point
  std::unique_ptr<DeformationGraphIcp> graph_;  // or the deformation graph (node_spacing > 0)
  std::vector<int> graph_points_;
};

/// Convenience: graph on `model`, one registration of the model to the frame.
NonRigidIcpResult RegisterNonRigid(const PointCloud& model, const PointCloud& frame,
                                   const NonRigidIcpOptions& options = {}, const NonRigidCallback& callback = {});

}  // namespace cmx
