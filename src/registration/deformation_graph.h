#pragma once
// The non-rigid ICP's deformation-graph mode (NonRigidIcpOptions::node_spacing > 0), embedded
// deformation as in DynamicFusion-class trackers: the nodes are one model point per
// node_spacing voxel (registration/voxel_subset.h), each with a 6DOF transform about itself
// (registration/warp.h), and every model point moves by the blend of a few nodes'
// (registration/graph_blend.h),
//   x_i' = sum_k w_ik (R_k (x_i - g_k) + g_k + t_k).
// The energy is the paper's: its data terms on every model point, its stiffness term on a kNN
// graph of the nodes (registration/stiffness_graph.h). Unknowns are 6 per node instead of 6 per
// point; each Gauss-Newton step assembles the normal equations as 6x6 blocks per node row and
// solves them by CG (registration/pcg.h) with a two-level preconditioner
// (registration/graph_preconditioner.h). Reached through NonRigidIcp, whose contract it follows.
#include <memory>
#include <vector>

#include "core/camera.h"
#include "core/point_cloud.h"
#include "registration/nonrigid_icp.h"

namespace cmx {

class DeformationGraphIcp {
 public:
  /// `model`: the frame-0 model; options.node_spacing > 0.
  DeformationGraphIcp(const PointCloud& model, const NonRigidIcpOptions& options);
  ~DeformationGraphIcp();
  DeformationGraphIcp(const DeformationGraphIcp&) = delete;
  DeformationGraphIcp& operator=(const DeformationGraphIcp&) = delete;

  const NonRigidIcpOptions& options() const;
  void SetCamera(const Camera& camera, int pixel_stride);
  /// The stiffness graph between the nodes.
  const StiffnessGraph& graph() const;
  /// Model index of each node.
  const std::vector<int>& nodes() const;
  /// Removes the flagged node-graph edges from the stiffness term (NonRigidIcp::TearEdges).
  void TearEdges(const std::vector<char>& torn);

  /// NonRigidIcp's Register (fixed_corr and given_pairs null), RegisterWithPairs (given_pairs)
  /// and Solve (fixed_corr). `initial` is per model point; each node starts from its own point's
  /// parameters. The result is per model point: its blended motion as a rigid transform about
  /// it (the weighted mean of its nodes' rotations, and its own displacement).
  NonRigidIcpResult Run(const PointCloud& state, const PointCloud& frame, const std::vector<int>* fixed_corr,
                        const std::vector<Vector6d>& initial, const NonRigidCallback& callback,
                        const std::vector<int>* given_pairs);
  /// E for fixed pairs, the nodes at their own points' `parameters` (one per model point).
  double Energy(const PointCloud& state, const PointCloud& frame, const std::vector<int>& correspondence,
                const std::vector<Vector6d>& parameters);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cmx
