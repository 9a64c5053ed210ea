#pragma once
// Coarse-to-fine tracking (TrackerOptions::coarse_spacing): each frame is first registered on a
// voxel subset of the model (its own stiffness graph) with a wide correspondence gate, so that a
// motion of several centimetres per frame is inside the basin; the subset's motion, blended onto
// every model point, is where the full registration with the paper's gate starts.
#include <array>
#include <memory>
#include <vector>

#include "core/camera.h"
#include "core/point_cloud.h"
#include "registration/nonrigid_icp.h"

namespace cmx {

class CoarseLevel {
 public:
  /// The level of `model` (the frame-0 model): one point per `spacing` voxel, registered with
  /// `fine`'s energy but pairs up to `max_distance` apart. spacing 0 = no level (enabled() false).
  CoarseLevel(const PointCloud& model, const NonRigidIcpOptions& fine, double spacing, double max_distance,
              double min_motion, const Camera* camera, int pixel_stride);
  ~CoarseLevel();
  bool enabled() const { return icp_ != nullptr; }
  int size() const { return static_cast<int>(subset_.size()); }
  /// Model index of each level point.
  const std::vector<int>& subset() const { return subset_; }

  /// Registers the level's points of `state` (the model's previous state) to `frame`, starting
  /// from *initial (per model point about its state point; empty = identity), and replaces the
  /// start of every model point whose nearest level point moved at least `min_motion` with the
  /// level's motion there (slower points are inside the paper's basin and keep their start).
  /// Returns the level's pairs (0 when it could not register: *initial is then unchanged).
  int Start(const PointCloud& state, const PointCloud& frame, std::vector<Vector6d>* initial);
  /// Removes the level's graph edges whose ends' motions so far (T_acc, per model point) move
  /// the edge's midpoint apart by more than `limit` (the tracker's tearing, on this level).
  void Tear(const std::vector<Eigen::Isometry3d>& T_acc, double limit);

 private:
  static constexpr int kAnchors = 4;
  double min_motion_ = 0;
  std::vector<int> subset_;
  std::vector<Eigen::Vector3f> model_points_;              // the level's frame-0 positions
  std::vector<std::array<int, kAnchors>> anchor_;          // per model point: level points, nearest first
  std::vector<std::array<float, kAnchors>> weight_;        // their blend weights (sum 1)
  std::unique_ptr<NonRigidIcp> icp_;
  std::vector<char> torn_;
};

}  // namespace cmx
