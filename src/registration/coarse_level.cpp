#include "registration/coarse_level.h"

#include <cmath>
#include <stdexcept>

#include "core/point_kdtree.h"
#include "registration/voxel_subset.h"
#include "registration/warp.h"

namespace cmx {

CoarseLevel::CoarseLevel(const PointCloud& model, const NonRigidIcpOptions& fine, double spacing, double max_distance,
                         double min_motion, const Camera* camera, int pixel_stride)
    : min_motion_(min_motion) {
  if (!(spacing > 0)) return;
  subset_ = VoxelSubset(model.points, spacing);
  if (subset_.size() < 10) {  // too small to register: no level
    subset_.clear();
    return;
  }
  const PointCloud coarse = model.Select(subset_);
  model_points_ = coarse.points;
  NonRigidIcpOptions o = fine;
  o.max_distance = max_distance;
  o.node_spacing = 0;  // the level is already coarse: one transform per level point
  // The level's graph spans its spacing: edges and weights as the fine graph's at ~1 cm.
  o.neighbour_radius = std::max(fine.neighbour_radius, 2.5 * spacing);
  o.sigma_reg = std::max(fine.sigma_reg, spacing);
  icp_ = std::make_unique<NonRigidIcp>(coarse, o);
  if (camera) icp_->SetCamera(*camera, pixel_stride);
  torn_.assign(icp_->graph().edges(), 0);

  // Blend weights: the level's kAnchors nearest points at frame 0, Gaussian in the spacing.
  const PointKdTree tree(model_points_);
  const int n = static_cast<int>(model.size());
  anchor_.resize(n);
  weight_.resize(n);
  const double inv = 1.0 / (2.0 * spacing * spacing);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    int idx[kAnchors];
    float d2[kAnchors];
    const int found = tree.Knn(model.points[i], kAnchors, idx, d2);
    double sum = 0;
    for (int k = 0; k < kAnchors; ++k) {
      anchor_[i][k] = k < found ? idx[k] : idx[0];
      weight_[i][k] = k < found ? static_cast<float>(std::exp(-d2[k] * inv)) : 0.f;
      sum += weight_[i][k];
    }
    for (int k = 0; k < kAnchors; ++k) weight_[i][k] = static_cast<float>(weight_[i][k] / sum);
  }
}

CoarseLevel::~CoarseLevel() = default;

int CoarseLevel::Start(const PointCloud& state, const PointCloud& frame, std::vector<Vector6d>* initial) {
  if (!icp_) return 0;
  const PointCloud coarse_state = state.Select(subset_);
  std::vector<Vector6d> coarse_initial;
  if (!initial->empty()) {
    coarse_initial.resize(subset_.size());
    for (size_t k = 0; k < subset_.size(); ++k) coarse_initial[k] = (*initial)[subset_[k]];
  }
  NonRigidIcpResult r;
  try {
    r = icp_->Register(coarse_state, frame, coarse_initial);
  } catch (const std::invalid_argument&) {
    return 0;  // degenerate frame for the level: the fine registration starts as it would have
  }
  if (r.correspondences == 0) return 0;
  // Each level point's motion about its own state point, as a rigid map of the camera frame.
  const int m = size();
  std::vector<Eigen::Matrix3d> R(m);
  for (int k = 0; k < m; ++k) R[k] = EulerToRotation(r.parameters[k][0], r.parameters[k][1], r.parameters[k][2]);
  const int n = static_cast<int>(state.size());
  if (initial->empty()) initial->assign(n, Vector6d::Zero());
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    // A level point's own displacement is its translation (its rotation is about itself).
    if (r.parameters[anchor_[i][0]].tail<3>().norm() < min_motion_) continue;
    const Eigen::Vector3d y = state.points[i].cast<double>();
    Eigen::Vector3d target = Eigen::Vector3d::Zero();
    for (int k = 0; k < kAnchors; ++k) {
      const int a = anchor_[i][k];
      const Eigen::Vector3d c = coarse_state.points[a].cast<double>();
      target += weight_[i][k] * (R[a] * (y - c) + c + r.parameters[a].tail<3>());
    }
    Vector6d p;
    p.head<3>() = r.parameters[anchor_[i][0]].head<3>();  // the nearest level point's rotation
    p.tail<3>() = target - y;
    (*initial)[i] = p;
  }
  return r.correspondences;
}

void CoarseLevel::Tear(const std::vector<Eigen::Isometry3d>& T_acc, double limit) {
  if (!icp_) return;
  const StiffnessGraph& g = icp_->graph();
  for (int e = 0; e < static_cast<int>(g.edges()); ++e) {
    if (torn_[e]) continue;
    const int a = g.edge_i[e], b = g.edge_j[e];
    const Eigen::Vector3d mid = 0.5 * (model_points_[a] + model_points_[b]).cast<double>();
    if ((T_acc[subset_[a]] * mid - T_acc[subset_[b]] * mid).norm() > limit) torn_[e] = 1;
  }
  icp_->TearEdges(torn_);
}

}  // namespace cmx
