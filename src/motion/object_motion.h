#pragma once
// Contact-guided segmentation of the manipulated object and its 6DOF motion (paper §3.5):
// 1. background trajectories within a radius of the contact point at onset, spectral clustering
//    into two groups with the rigidity similarity, the cluster that moves most;
// 2. per frame t, RANSAC + Umeyama between that cluster at onset and at t; the motion inliers
//    among all background points; the segment is the intersection of the inliers over the
//    interaction (optionally: inlier in at least a fraction of the frames); points it rejects
//    that follow the motion far more closely than they stay put are added back;
// 3. optionally the frames' depth decides where the two hypotheses differ (frame evidence).
// 4. optionally the poses come from the frames: a rigid refinement of the segment, or the
//    object tracked by a rigid model grown from the frames (object_tracking.cpp).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/point_cloud.h"
#include "core/trajectories.h"

namespace cmx {

struct ObjectMotionOptions {
  double neighbourhood_radius = 0.2;   ///< background trajectories within this of the contact point at onset [m]
  int max_cluster_points = 1200;       ///< larger neighbourhoods are subsampled (seeded) for the O(n^2) similarity
  double similarity_sigma = 0.01;      ///< sigma of s_ij = exp(-(d_max - d_min)^2 / (2 sigma^2)) [m]
  int kmeans_restarts = 10;            ///< k-means++ restarts of the spectral clustering
  /// A moving cluster smaller than this share of the neighbourhood may be a fragment (a few
  /// points the tracker tore off with the hand): the rest is split again, and its moving
  /// cluster replaces it when that moves at least fragment_motion_ratio times as much (and at
  /// least min_motion); up to max_fragment_splits times. 0 = off (the paper's single split).
  double min_cluster_fraction = 0.05;
  double fragment_motion_ratio = 0.25;
  int max_fragment_splits = 3;
  int ransac_iterations = 500;         ///< RANSAC hypotheses per frame at most
  double ransac_threshold = 0.005;     ///< RANSAC inlier distance on the cluster [m]
  double inlier_threshold = 0.01;      ///< motion inlier distance over all background points [m]
  double min_inlier_fraction = 1.0;    ///< in the segment when a motion inlier in this fraction of the frames (1 = intersection)
  /// Points the intersection rejects but whose trajectory follows the object's motion much
  /// more closely than staying put join the segment: RMS distance to the motion over the
  /// interaction under inlier_threshold and under this times the RMS distance to the onset
  /// position, never farther than 2 inlier_threshold from it (a one-frame glitch stays out).
  /// Near a hinge both hypotheses keep a point within inlier_threshold, and a few mm of lag
  /// in one frame reject it; 0 = off.
  double closer_to_motion_ratio = 0.5;
  /// Points that moved far (RMS distance to the onset position at least 3 inlier_threshold)
  /// also join when their RMS distance to the motion is under this times that distance, with
  /// no absolute bound: a surface the frames stop seeing (a drawer's inside, hidden by its
  /// front) moves with its neighbours but drifts along itself in proportion to the motion;
  /// 0 = off.
  double closer_to_motion_far_ratio = 0.15;
  /// Where the contact is held on the posed object past the trajectories' contact (the
  /// pipeline's hold_contact_on_pose), the closer-to-motion rule runs again over the whole held
  /// interaction with the tracked poses: near a hinge the frames up to the trajectories' end
  /// moved the panel too little to tell it from the wall.
  bool closer_to_motion_on_hold = true;
  bool refit_poses = true;             ///< re-estimate each frame's motion on the final segment (least squares on its inliers)
  double min_motion = 0.005;           ///< the object counts as moved when its mean displacement reaches this [m]
  /// Frame evidence (needs the frames' depth): a background point whose tracked trajectory was
  /// rejected (a few mm of lag in one frame is enough) joins the segment when the frames' depth
  /// shows it moved with the object: at its pixel under the object's motion the frame has a
  /// surface at its depth, and at its pixel unmoved it has none. The same test removes points
  /// the frames show static. Votes come only from frames where the two places differ. With
  /// `normals` in the input the depth expected at a pixel is the point's tangent plane's there.
  bool frame_evidence = true;
  int evidence_frames = 30;            ///< frames of the interaction examined (evenly spaced; 0 = all)
  double evidence_threshold = 0.01;    ///< a surface is "at its depth" within this [m]
  int evidence_min_votes = 3;          ///< frames that must agree (and outvote the other hypothesis 2:1)
  bool evidence_tangent_plane = true;  ///< with normals: expect the point's tangent plane's depth at each pixel (else its own depth)
  /// Object tracking on the frames (needs the frames' clouds): per
  /// frame, rigid point-to-plane ICP of an object model to the frame, from the previous frame's
  /// pose, from it moved on at constant velocity, and from the trajectories' pose where that
  /// agrees (track_max_correction); among the fits with nearly the most pairs the closest, the
  /// trajectories' on a near tie. The model starts as the
  /// segment and grows by the frame surface the object turns into view (next to the posed
  /// model, its colour and facing, clear of everything else tracked), so a pitcher turned over
  /// is still tracked by the side and bottom the frame-0 model never saw. On by default: mean
  /// ADD lower in 12 of 13 measured cells (pitcher 320x240 26 -> 3 mm); its weakness, a flat
  /// textureless front sliding a few mm in its plane, is in docs/object.md.
  bool track_on_frames = true;
  /// With track_on_frames: the contact lasts while the actor stays on the object as its tracked
  /// poses place it (HoldContactOnPosedObject: within contact.exit_threshold, and by
  /// contact.hold_margin of the distance held in contact or of its minimum over the
  /// contact.release_window_frames before), the frames after the contact's end tracked through
  /// the next interval's onset. The segment's own trajectories drift where the pose does not:
  /// a handle dragged off with the hand ends a contact with kinect noise 28-62 frames early,
  /// a pitcher turning the frame-0 model's side away 17 frames early (docs/object.md).
  bool hold_contact_on_pose = true;
  /// With hold_contact_on_pose: a contact whose posed object goes on moving after it (the
  /// segment's RMS displacement from the contact's end to the frame before the next contact on
  /// the object at least this) is joined with that next contact: objects do not move on their
  /// own, the hand went on holding where its tracked points were lost (a pitcher lowered with
  /// the hand behind it). 0 = off [m].
  double join_moved_distance = 0.02;
  int track_iterations = 10;           ///< ICP iterations per start
  /// A start's ICP also stops when its update lowers the pairs' energy by less than this
  /// fraction (with sensor noise the pose jitters above the step thresholds). 0 = off.
  double track_convergence_energy_ratio = 0;
  double track_max_distance = 0.01;    ///< ICP pair rejection distance [m]
  double track_max_correction = 0.02;  ///< the trajectories' pose is also a start where it moves no segment point farther than this from the constant-velocity start [m]
  double track_max_color_difference = 0.05; ///< with colours: reject ICP pairs (and model growth) whose chromaticity differs by more (the hand in front; 0 = off)
  double track_grow_spacing = 0.005;   ///< the model gains at most one point per cell of this size [m]
  double track_grow_distance = 0.01;   ///< a frame point within this of the posed model may join it [m]
  double track_clear_distance = 0.015; ///< ... unless a tracked point not in the segment is within this [m]
  /// Update only the pose directions the pairs constrain (eigenvalue ratio). A turning pitcher's tilt is weakly constrained while it shows the
  /// camera little more than its bottom: median rotation error at 320x240 0.70 deg at 0.005,
  /// 1.58 at 0.02, 1.92 at 0.15; at 0 it jumps by up to 53 deg a frame (99-102). A textureless
  /// box's in-plane slides are fixed only by its outline: 1 mm at 0.02, 7 mm at 0.005.
  double track_min_constraint = 0.005;
  int track_min_pairs = 30;            ///< fewer ICP pairs: the trajectories' pose stands for that frame
  int track_max_points = 20000;        ///< the model grows to at most this many points
  int track_icp_max_points = 5000;     ///< the ICP runs on every k-th model point, at most this many

  template <class F>
  void ForEachField(F&& f) {
    f("neighbourhood_radius", neighbourhood_radius, "radius around the contact point at onset [m]");
    f("max_cluster_points", max_cluster_points, "subsample the neighbourhood to at most this many points");
    f("similarity_sigma", similarity_sigma, "sigma of the trajectory similarity [m]");
    f("kmeans_restarts", kmeans_restarts, "k-means++ restarts");
    f("min_cluster_fraction", min_cluster_fraction, "a smaller moving cluster may be a fragment: split the rest again (0 = off)");
    f("fragment_motion_ratio", fragment_motion_ratio, "fragment test: the rest's moving cluster replaces it when it moves at least this times as much");
    f("max_fragment_splits", max_fragment_splits, "fragment test: at most this many further splits");
    f("ransac_iterations", ransac_iterations, "RANSAC hypotheses per frame");
    f("ransac_threshold", ransac_threshold, "RANSAC inlier distance on the motion cluster [m]");
    f("inlier_threshold", inlier_threshold, "motion inlier distance over the background [m]");
    f("min_inlier_fraction", min_inlier_fraction, "fraction of frames a segment point must be an inlier (1 = intersection)");
    f("closer_to_motion_ratio", closer_to_motion_ratio, "add rejected points whose RMS distance to the motion is below this times that to staying put (0 = off)");
    f("closer_to_motion_far_ratio", closer_to_motion_far_ratio, "also add points moved at least 3 inlier_threshold whose RMS distance to the motion is below this times that to staying put (0 = off)");
    f("closer_to_motion_on_hold", closer_to_motion_on_hold, "with hold_contact_on_pose: the closer-to-motion rule again over the whole held interaction");
    f("refit_poses", refit_poses, "refit the per-frame motion on the final segment");
    f("min_motion", min_motion, "least mean displacement of a moved object [m]");
    f("frame_evidence", frame_evidence, "decide segment membership from the frames' depth where the two hypotheses differ");
    f("evidence_frames", evidence_frames, "frames examined by the frame evidence (0 = all)");
    f("evidence_threshold", evidence_threshold, "frame evidence: depth agreement [m]");
    f("evidence_min_votes", evidence_min_votes, "frame evidence: least agreeing frames");
    f("evidence_tangent_plane", evidence_tangent_plane, "frame evidence: expected depth from the point's tangent plane (needs normals)");
    f("track_on_frames", track_on_frames, "track the object by rigid ICP of a growing object model to each frame");
    f("track_iterations", track_iterations, "object tracking: ICP iterations per start");
    f("track_convergence_energy_ratio", track_convergence_energy_ratio, "object tracking: a start's ICP also stops when its update lowers the pairs' energy by less than this fraction (0 = off)");
    f("track_max_distance", track_max_distance, "object tracking: ICP pair rejection distance [m]");
    f("track_max_correction", track_max_correction, "object tracking: the trajectories' pose is a start when within this of the constant-velocity one [m]");
    f("track_max_color_difference", track_max_color_difference, "object tracking: reject pairs and model growth whose chromaticity differs by more (0 = off)");
    f("join_moved_distance", join_moved_distance, "with hold_contact_on_pose: join a contact with the next one on its object when the posed object moved this much between them (0 = off) [m]");
    f("hold_contact_on_pose", hold_contact_on_pose, "with track_on_frames: the contact lasts while the actor stays on the object as its tracked poses place it");
    f("track_grow_spacing", track_grow_spacing, "object tracking: model cell size [m]");
    f("track_grow_distance", track_grow_distance, "object tracking: frame points within this of the posed model may join it [m]");
    f("track_clear_distance", track_clear_distance, "object tracking: ... unless another tracked point is within this [m]");
    f("track_min_constraint", track_min_constraint, "object tracking: update only directions whose eigenvalue is at least this fraction of the largest (0 = all)");
    f("track_min_pairs", track_min_pairs, "object tracking: least ICP pairs for a tracked pose");
    f("track_max_points", track_max_points, "object tracking: largest model");
    f("track_icp_max_points", track_icp_max_points, "object tracking: the ICP runs on every k-th model point, at most this many");
  }
  void Check() const;
};

struct ObjectMotionInput {
  const PointTrajectories* trajectories = nullptr;  ///< all model points, camera frame
  const std::vector<uint8_t>* is_actor = nullptr;   ///< per model point: 1 actor, 0 background
  int onset = 0, offset = 0;                        ///< the interaction's frames (inclusive)
  /// With options.track_on_frames: also track the object on the frames after offset through
  /// this one (the motion then holds track_through - onset + 1 poses; the segment and `moved`
  /// are the interaction's); -1 = offset.
  int track_through = -1;
  Eigen::Vector3f contact_point = Eigen::Vector3f::Zero();  ///< contact point at onset (camera frame) [m]
  unsigned long seed = 1;                           ///< seeds subsampling, k-means++ and RANSAC
  /// For options.frame_evidence: the camera and the depth of a frame (trajectory index, 0 =
  /// the model's frame). Empty: no frame evidence.
  const Camera* camera = nullptr;
  std::function<DepthImage(int frame)> depth;
  /// For options.track_on_frames: the frame's cloud (points + normals, camera frame).
  /// Empty: no refinement. The model's normals at onset (one per trajectory) serve the pose
  /// refinement and the frame evidence's tangent planes.
  std::function<PointCloud(int frame)> frame_cloud;
  const std::vector<Eigen::Vector3f>* normals = nullptr;
  /// Optional: the model's colours (RGB, one per trajectory), for the pose refinement's colour test.
  const std::vector<Eigen::Vector3f>* colors = nullptr;
};

/// Wall time of one SegmentObject call by part [s].
struct ObjectStageSeconds {
  double segment = 0;         ///< neighbourhood, similarity, clustering, RANSAC, closer-to-motion, refit
  double frame_evidence = 0;  ///< object.frame_evidence (reads the frames' depth)
  double track_read = 0;      ///< object.track_on_frames: getting each frame's cloud
  double track_icp = 0;       ///< ... the ICP of every start (the frame's pixel grid or kd-tree included)
  double track_grow = 0;      ///< ... the model's growth
  ObjectStageSeconds& operator+=(const ObjectStageSeconds& o) {
    segment += o.segment;
    frame_evidence += o.frame_evidence;
    track_read += o.track_read;
    track_icp += o.track_icp;
    track_grow += o.track_grow;
    return *this;
  }
};

struct ObjectMotionResult {
  std::vector<int> neighbourhood;  ///< model indices clustered (after subsampling), ascending
  std::vector<int> cluster;        ///< the moving cluster (model indices), ascending
  double cluster_motion = 0;       ///< its mean displacement from onset over the interaction [m]
  double other_motion = 0;         ///< the other cluster's [m]
  std::vector<int> fragments;      ///< points set aside as fragments (min_cluster_fraction), ascending
  std::vector<int> segment;        ///< the final object segment (model indices), ascending
  int closer_added = 0;                          ///< segment points added by closer_to_motion_ratio
  int closer_added_on_hold = 0;                  ///< of these, added over the frames held on the posed object (closer_to_motion_on_hold)
  int evidence_added = 0, evidence_removed = 0;  ///< segment points the frame evidence changed
  int extended_frames = 0;                       ///< frames added after the contact's end (hold_contact_on_pose)
  int tracked_frames = 0;                        ///< frames whose pose the object tracking set (track_on_frames; with track_through also those after offset, kept or not)
  int grown_points = 0;                          ///< points the object tracking added to its model
  /// Per frame onset..offset (through track_through when set): the object's motion relative to onset in the camera frame,
  /// p_t = motion[t - onset] * p_onset (identity at onset).
  std::vector<Eigen::Isometry3d> motion;
  std::vector<int> ransac_inliers;     ///< per frame: RANSAC inliers in the cluster
  std::vector<int> motion_inliers;     ///< per frame: motion inliers among the background
  std::vector<double> residual_rms;    ///< per frame: RMS of the segment under the final motion [m]
  /// Local frame at the contact point (onset): origin the contact point, axes the segment's
  /// principal axes (x largest extent, z smallest, facing the camera), in the camera frame.
  Eigen::Isometry3d T_cam_local = Eigen::Isometry3d::Identity();
  double max_displacement = 0;  ///< the segment's largest mean displacement from onset [m]
  bool moved = false;           ///< max_displacement >= min_motion
  ObjectStageSeconds seconds;
};

/// The closer-to-motion rule (options.closer_to_motion_ratio) over all of res->motion, which
/// holds the poses onset..onset + size - 1: background points outside the segment whose
/// trajectories follow it join the segment. Returns how many (also counted in closer_added and
/// closer_added_on_hold). For a contact held on the posed object past the interaction the
/// segment was made on.
int AddPointsCloserToTheHeldMotion(const PointTrajectories& trajectories, const std::vector<uint8_t>& is_actor,
                                   int onset, const ObjectMotionOptions& options, ObjectMotionResult* res);

/// Throws std::invalid_argument on inconsistent input (sizes, frames out of range).
ObjectMotionResult SegmentObject(const ObjectMotionInput& input, const ObjectMotionOptions& options = {});

/// Appends to `result`'s per-frame arrays (motion, inlier counts, residuals) the frames after
/// its last one through `new_offset`: seeded RANSAC + Umeyama on the segment, onset -> t (the
/// inlier counts are then the segment's, not the background's).
void ExtendObjectMotion(const PointTrajectories& trajectories, int onset, int new_offset,
                        const ObjectMotionOptions& options, unsigned long seed, ObjectMotionResult* result);

/// options.track_on_frames (step 6 of SegmentObject): replaces result->motion[1..] by the poses
/// of a rigid ICP of a growing object model to each frame (in.frame_cloud), frame by frame.
/// Needs in.frame_cloud and in.normals and a segment of 10 points or more; otherwise nothing.
void TrackObjectOnFrames(const ObjectMotionInput& input, const ObjectMotionOptions& options, ObjectMotionResult* result);

/// Intersection rule on a per-frame inlier table: item i is kept when inlier[t][i] holds in at
/// least ceil(fraction * frames) of the frames (fraction 1: all). Returns kept items, ascending.
std::vector<int> ConsistentInliers(const std::vector<std::vector<uint8_t>>& inlier, double fraction);

/// Principal axes of points as a rotation (columns: largest to smallest spread), right-handed,
/// the third axis pointing towards `view_from` and the first with a non-negative largest entry.
Eigen::Matrix3d PrincipalAxes(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& view_from);

}  // namespace cmx
