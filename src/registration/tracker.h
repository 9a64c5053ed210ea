#pragma once
// Tracking through a sequence (paper §3.1-3.2): the frame-0 model is warped frame by frame to
// each new frame, starting from its previous state, which gives dense point trajectories.
#include <Eigen/Geometry>
#include <array>
#include <functional>
#include <vector>

#include "core/backproject.h"
#include "core/frame_store.h"
#include "core/point_cloud.h"
#include "core/sequence.h"
#include "core/trajectories.h"
#include "registration/nonrigid_icp.h"

namespace cmx {

/// The tracker's own options (stage "tracker"): how each frame's registration starts and what
/// the motion tracked so far changes in the stiffness graph.
struct TrackerOptions {
  /// Once the motions tracked so far move an edge's midpoint apart by more than this, the edge
  /// leaves the stiffness graph for the rest of the sequence (NonRigidIcp::TearEdges); 0 = off:
  /// the paper's fixed graph [m].
  double tear_distance = 0.005;
  /// Beyond the paper: model points that optical flow (registration/image_flow.h) moves by at
  /// least flow_min_motion from their start pair with the frame point they moved to, in every
  /// correspondence update, instead of the nearest one, so a motion past max_distance is inside
  /// the basin; the other points search as the paper's. Needs the sequence's colour and depth
  /// images. false: the paper's search only.
  bool flow_pairs = false;
  double flow_min_motion = 0.01;     ///< flow pairs closer than this are left to the search [m]
  /// When one rigid motion carries at least this fraction of the view's correspondences, the
  /// camera (or the whole scene) moved: every point starts from that motion. Without flow pairs
  /// the correspondences are ORB matches, tried where a coarse flow finds the view moving
  /// (registration/scene_motion.h); with them, the flow targets (RANSAC, 1 cm inliers, their
  /// median moved by at least flow_min_motion). 0 = never (the paper).
  double flow_scene_fraction = 0.5;
  /// Texture (ImageFlow::Texture: the weaker direction of the grey gradients over 7x7) below
  /// which a pixel's flow is not trusted [grey levels per pixel].
  double flow_min_texture = 1.0;
  /// ... and at least this times the frame's grey noise (ImageFlow::Noise): under a sensor's
  /// colour noise, weak texture's flow follows the noise (docs/tracker.md).
  double flow_texture_noise_ratio = 2.0;
  /// Beyond the paper, coarse to fine (registration/coarse_level.h): each frame is first
  /// registered on one model point per coarse_spacing voxel with pairs up to
  /// coarse_max_distance apart; the full registration starts from that motion. 0 = off [m].
  double coarse_spacing = 0;
  double coarse_max_distance = 0.09;  ///< [m]
  /// Only points whose nearest coarse point moved at least this start from the level's motion;
  /// slower ones are inside the paper's basin and keep their start [m].
  double coarse_min_motion = 0.01;
  /// Beyond the paper, a model that grows (registration/model_growth.h): every grow_every
  /// frames, frame points farther than grow_distance from every tracked point, in pixel-connected
  /// sets of at least grow_min_points, join the model (one per grow_spacing voxel) and are
  /// tracked from that frame on. 0 = off: the frame-0 model only [m].
  double grow_distance = 0;
  double grow_spacing = 0.01;  ///< [m], as model.voxel_size
  int grow_min_points = 30;
  int grow_every = 5;          ///< frames
  double grow_max_color_difference = 0.05;  ///< chromaticity; neighbours of one surface differ by less
  /// The model gains at most this fraction of its frame-0 size in all (noisy depth would
  /// otherwise add points without bound).
  double grow_max_fraction = 0.5;
  /// Beyond the paper, the active region (registration/active_region.h): each frame solves only
  /// the points that may move (the frame's depth at their pixels differs from theirs, on average
  /// over a point and its graph neighbours, by more than active_depth_change at 1 m, growing
  /// with z^2, or it moved at least
  /// active_min_motion in the last frame, or its start moves it) and those within active_hops
  /// graph hops of them; the others keep their state in that frame. Every point is solved when
  /// they would be more than active_max_fraction of the model or the camera moved, and in the
  /// deformation-graph mode. 0 = off: every point in every frame, the paper.
  int active_hops = 10;
  double active_depth_change = 0.004;  ///< [m at 1 m]
  double active_min_motion = 0.002;    ///< [m]
  double active_max_fraction = 0.5;

  template <class F>
  void ForEachField(F&& f) {
    f("tear_distance", tear_distance, "a graph edge whose ends' tracked motions differ by more is removed for good (0 = off) [m]");
    f("flow_pairs", flow_pairs, "pair points that optical flow moves by at least flow_min_motion with the frame point they moved to (beyond the paper)");
    f("flow_min_motion", flow_min_motion, "flow pairs: pairs closer than this are left to the nearest-point search [m]");
    f("flow_scene_fraction", flow_scene_fraction, "camera motion: a rigid motion that carries at least this fraction of the view's matches starts every point (0 = never, the paper)");
    f("flow_min_texture", flow_min_texture, "flow pairs: only pixels whose grey gradients over 7x7 reach this in their weaker direction [levels/px]");
    f("flow_texture_noise_ratio", flow_texture_noise_ratio, "flow pairs: and at least this times the frame's grey noise (robust Immerkaer estimate; 0 = flow_min_texture alone) [levels/px per level]");
    f("coarse_spacing", coarse_spacing, "coarse to fine: first register one model point per voxel of this edge with a wide gate, then all (0 = off; beyond the paper) [m]");
    f("coarse_max_distance", coarse_max_distance, "coarse to fine: the coarse level's correspondence rejection distance [m]");
    f("coarse_min_motion", coarse_min_motion, "coarse to fine: only points the level moved at least this start from its motion [m]");
    f("grow_distance", grow_distance, "growing model: frame points farther than this from every tracked point join the model (0 = off, the paper's frame-0 model) [m]");
    f("grow_spacing", grow_spacing, "growing model: at most one new point per voxel of this edge [m]");
    f("grow_min_points", grow_min_points, "growing model: only pixel-connected sets of at least this many unexplained frame points join");
    f("grow_every", grow_every, "growing model: frames between two growth steps");
    f("grow_max_color_difference", grow_max_color_difference, "growing model: neighbouring pixels continue one surface when their chromaticities differ by at most this (0 = depth alone)");
    f("grow_max_fraction", grow_max_fraction, "growing model: at most this fraction of the frame-0 model's points is added in all");
    f("active_hops", active_hops, "active region: solve only points that may move and those within this many graph hops of them (0 = off: every point, the paper)");
    f("active_depth_change", active_depth_change, "active region: a point whose frame depth differs by more (mean over it and its graph neighbours), at 1 m (growing with z^2), may move [m]");
    f("active_min_motion", active_min_motion, "active region: a point that moved at least this in the last frame may move [m]");
    f("active_max_fraction", active_max_fraction, "active region: above this fraction of the model, every point is solved");
  }
  void Check() const;
};

/// Diagnostics of one frame's registration.
struct FrameDiagnostics {
  int frame = 0;            ///< sequence index
  double timestamp = 0;     ///< seconds (0 when frames come from a function)
  int frame_points = 0;     ///< points of the frame cloud
  int correspondences = 0;  ///< in the last step
  int icp_iterations = 0;
  int flow_pairs = 0;               ///< model points paired by optical flow (TrackerOptions::flow_pairs)
  bool scene_motion = false;        ///< every point started from the camera's motion (flow_scene_fraction)
  int coarse_correspondences = 0;   ///< pairs of the coarse level (TrackerOptions::coarse_spacing)
  int grown_points = 0;             ///< points the model gained after this frame (TrackerOptions::grow_distance)
  int active_points = 0;            ///< points solved (TrackerOptions::active_hops; else the whole model)
  int gauss_newton_iterations = 0;
  int cg_iterations = 0;            ///< total over the frame's steps
  int max_cg_iterations_step = 0;   ///< largest CG count of one step (== cap: CG did not converge)
  double cg_relative_residual = 0;  ///< at exit of the last step
  double energy_initial = 0;        ///< E before the first step
  double energy_final = 0;          ///< E after the last step
  bool converged = false;
  double seconds_frame = 0;  ///< reading + back-projection of the frame
  double seconds_flow = 0;   ///< optical flow and its pairs
  double seconds_coarse_level = 0;  ///< the coarse level's registration
  double seconds_growth = 0;        ///< finding the model's new points and rebuilding its graph
  double seconds_active = 0;        ///< choosing the active region and building its solver
  double seconds_index = 0, seconds_correspondences = 0, seconds_assembly = 0, seconds_coarse = 0, seconds_cg = 0;
  double seconds_total = 0;  ///< registration
};

struct TrackingResult {
  int first_frame = 0, last_frame = 0;
  /// [last - first + 1 frames, points], camera frame; frame 0 (= first_frame) is the model. The
  /// frame-0 model's points come first, then the points it gained (TrackerOptions::grow_distance)
  /// in the order they appeared.
  PointTrajectories trajectories;
  /// Per point, the row from which it is tracked (0 for the frame-0 model; empty when the model
  /// did not grow). A gained point's earlier rows follow its nearest points (model_growth.h).
  std::vector<int> first_rows;
  /// Per gained point, the points of the surface it continues (registration/model_growth.h).
  std::vector<std::array<int, 6>> grown_anchors;
  /// The points gained: at row 0 (position and normal carried back), with their colour and
  /// pixel in the frame where they appeared.
  PointCloud grown;
  /// Per model point: its frame-0 position -> its position in the last frame.
  std::vector<Eigen::Isometry3f> T_last_first;
  /// Normals of the model in the last frame.
  std::vector<Eigen::Vector3f> last_normals;
  /// One entry per registered frame (first_frame + 1 .. last_frame).
  std::vector<FrameDiagnostics> frames;
};

/// Called after each registered frame with its diagnostics and the frames done so far.
using TrackingCallback = std::function<void(const FrameDiagnostics&, int frames_done, int frames_total)>;

/// Tracks `model` (the first frame's model) through frames first_frame+1 .. last_frame of the
/// sequence; each frame is back-projected with frame_options. Throws std::invalid_argument on a
/// bad frame range or degenerate input, std::runtime_error on unreadable frames.
TrackingResult TrackSequence(const RgbdSequenceReader& sequence, int first_frame, int last_frame, const PointCloud& model,
                             const NonRigidIcpOptions& options, const TrackerOptions& tracking,
                             const BackProjectOptions& frame_options, const TrackingCallback& callback = {});

/// The same with the frames of a store: the clouds it keeps serve the later stages.
TrackingResult TrackSequence(const FrameStore& frames, int first_frame, int last_frame, const PointCloud& model,
                             const NonRigidIcpOptions& options, const TrackerOptions& tracking,
                             const TrackingCallback& callback = {});

/// The same with frames from a function (frame index -> depth and colour images seen by
/// `camera`), e.g. frames held in memory.
TrackingResult TrackSequence(const std::function<RgbdFrame(int)>& frames, const Camera& camera, int first_frame,
                             int last_frame, const PointCloud& model, const NonRigidIcpOptions& options,
                             const TrackerOptions& tracking, const BackProjectOptions& frame_options,
                             const TrackingCallback& callback = {});

/// The same with frame clouds from a function (frame index -> cloud), e.g. for tests; without
/// images there are no flow pairs (TrackerOptions::flow_pairs) and no visibility test.
TrackingResult TrackSequence(const std::function<PointCloud(int)>& frame_cloud, int first_frame, int last_frame,
                             const PointCloud& model, const NonRigidIcpOptions& options,
                             const TrackerOptions& tracking = {}, const TrackingCallback& callback = {});

}  // namespace cmx
