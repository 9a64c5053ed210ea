#pragma once
// The active region of a frame's registration (TrackerOptions::active_hops, beyond the paper):
// a manipulation leaves most of the scene still, so each frame solves the non-rigid ICP only on
// the model points that may move (seeds: the frame's depth at the points' pixels disagrees with
// theirs, the point moved in the last frame, or its start moves it) and on the points
// within a few stiffness-graph hops of them; the others keep their state in that frame.
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "core/camera.h"
#include "core/point_cloud.h"
#include "registration/nonrigid_icp.h"
#include "registration/stiffness_graph.h"
#include "registration/warp.h"

namespace cmx {

class FrameGrid;

/// TrackerOptions::active_* (the defaults are there).
struct ActiveRegionOptions {
  int hops = 0;               ///< graph hops the seeds grow by (0 = off: every point is solved)
  double depth_change = 0;    ///< mean depth disagreement of a seed (it and its graph neighbours) at 1 m; grows with z^2 [m]
  double min_motion = 0;      ///< a point that moved this much in the last frame is a seed [m]
  double max_fraction = 0.5;  ///< above this fraction of the model, every point is solved
};

/// The model points to solve in this frame (sorted), or every point's index when they would be
/// more than max_fraction of the model. `grid`: the frame's pixel grid (built on `frame`);
/// `previous`: the state's points one frame earlier (empty = none; points beyond its size
/// count as still); `initial`: the frame's starting parameters (empty = identity).
std::vector<int> SelectActivePoints(const PointCloud& state, const std::vector<Eigen::Vector3f>& previous,
                                    const std::vector<Vector6d>& initial, const PointCloud& frame,
                                    const FrameGrid& grid, const StiffnessGraph& graph,
                                    const ActiveRegionOptions& options);

/// The frame points (indices, in order) whose pixel grid cells lie within `reach` (at the
/// nearest of `points`' depths) of a cell one of `points` projects to: those a registration of
/// `points` can pair with. `grid`: built for the frame's pixel stride.
std::vector<int> FramePointsNear(const PointCloud& points, const PointCloud& frame, const FrameGrid& grid,
                                 const Camera& camera, int pixel_stride, double reach);

/// The registration of one frame on its active region: a NonRigidIcp on the active points'
/// part of the model's graph (torn edges stay torn), built per frame. Needs the camera (off
/// without one).
class ActiveRegion {
 public:
  ActiveRegion(const ActiveRegionOptions& options, const Camera* camera, int pixel_stride);
  ~ActiveRegion();
  bool enabled() const { return enabled_; }

  /// Registers the active points of `state` to `frame` (`full`: the model's ICP, whose graph
  /// and options it takes; `torn`: its torn edges; `given_pairs`: as
  /// NonRigidIcp::RegisterWithPairs, null = none) into *result, sized for the whole model: the
  /// others keep their state (identity). False when every point is to be solved (nothing done).
  /// *active: the points solved.
  bool Register(const NonRigidIcp& full, const std::vector<char>& torn, const PointCloud& state,
                const PointCloud& frame, const std::vector<Vector6d>& initial, const std::vector<int>* given_pairs,
                NonRigidIcpResult* result, int* active);

  /// The state's points before this frame's registration: the next frame's seeds include the
  /// points that moved from them.
  void Remember(const std::vector<Eigen::Vector3f>& before) { previous_ = before; }

 private:
  bool enabled_;
  ActiveRegionOptions options_;
  Camera camera_;
  int pixel_stride_;
  std::unique_ptr<FrameGrid> grid_;
  std::vector<Eigen::Vector3f> previous_;
};

}  // namespace cmx
