#pragma once
// The generator's ground truth SEQ/groundtruth/ (docs/formats.md §3), read only by eval, and
// the true trajectory of a model point derived from its reference-frame pixel.
#include <Eigen/Geometry>
#include <string>
#include <utility>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/trajectory_io.h"

namespace cmx {

struct GtPart {
  int id = 0;
  std::string name;
  std::string role;    ///< "actor" | "object" | "static"
  std::string object;  ///< object it belongs to ("" for static scenery and the actor)
  std::vector<Eigen::Isometry3d> T_world_part;  ///< per frame
};

struct GtJoint {
  std::string type;  ///< "prismatic" | "revolute" | "free"
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d pivot = Eigen::Vector3d::Zero();
  double range_lo = 0, range_hi = 0;  ///< radians (revolute) or metres (prismatic)
};

struct GtInteraction {
  std::string object;
  std::vector<int> moved_part_ids;
  int onset_frame = 0;   ///< first frame in contact
  int offset_frame = 0;  ///< last frame in contact (inclusive)
  std::vector<Eigen::Vector3d> contact_points_world;  ///< per frame onset..offset [m]
  GtJoint joint;
};

struct GroundTruth {
  std::string folder;  ///< SEQ/groundtruth
  std::string scene;   ///< parts.json "scene" (name of the scene), "" if absent
  int frames = 0;
  double fps = 30;
  std::vector<double> timestamps;  ///< [frames] seconds
  Camera camera;
  Eigen::Isometry3d T_world_cam = Eigen::Isometry3d::Identity();
  std::vector<GtPart> parts;
  double contact_threshold = 0.01;  ///< [m]
  std::vector<GtInteraction> interactions;

  /// nullptr when no part has this id.
  const GtPart* FindPart(int id) const;
  /// Camera-frame motion of a part from frame a to frame b: p_b = T p_a for points on it,
  /// T = T_cam_world T_world_part(b) T_world_part(a)^-1 T_world_cam.
  Eigen::Isometry3d PartMotionCam(const GtPart& part, int frame_a, int frame_b) const;
};

/// Reads SEQ/groundtruth/{parts,interactions,camera}.json (not the images). Throws
/// std::runtime_error naming the file and the problem (a sequence without groundtruth/ included).
GroundTruth LoadGroundTruth(const std::string& seq_dir);

/// Index of the SEQ frame whose timestamp is nearest `t` within `tol` [s], -1 if none.
int FrameOfTimestamp(const std::vector<double>& timestamps, double t, double tol);
/// A TUM trajectory's poses keyed by SEQ frame index, in frame order. Throws naming `path` when a
/// timestamp is no frame of the sequence.
std::vector<std::pair<int, Eigen::Isometry3d>> PosesByFrame(const std::vector<StampedPose>& poses, const std::string& path,
                                                            const std::vector<double>& timestamps, double tol);

/// Paths of the per-frame ground-truth images (NNNNNN = frame index, 6 digits).
std::string GtLabelPath(const std::string& seq_dir, int frame);
std::string GtDepthPath(const std::string& seq_dir, int frame);

/// Truth of every model point, from its pixel (u, v) in the reference frame (the frame the
/// model was built from): true depth -> camera point -> world point -> part hit there.
struct ModelPointTruth {
  int reference_frame = 0;
  std::vector<int> part_index;              ///< index into GroundTruth::parts, -1 = nothing / no depth
  std::vector<Eigen::Vector3d> p_world;     ///< world point at the reference frame [m]
  bool valid(size_t i) const { return part_index[i] >= 0; }
  size_t size() const { return part_index.size(); }
};

/// `labels` / `depth`: the ground-truth images of the reference frame. Pixels outside the image,
/// with depth 0 or label 0 (or an id not in parts.json) make the point invalid.
ModelPointTruth ComputeModelPointTruth(const GroundTruth& gt, const std::vector<Eigen::Vector2i>& pixels,
                                       const LabelImage& labels, const DepthImage& depth, int reference_frame);
/// As above, reading the reference frame's images from SEQ/groundtruth/.
ModelPointTruth ComputeModelPointTruth(const GroundTruth& gt, const std::vector<Eigen::Vector2i>& pixels,
                                       const std::string& seq_dir, int reference_frame);
/// As above for points seen first in other frames (`pixel_frames`, per point, the frame of its
/// pixel; empty = all reference_frame): each point's truth there, moved with its part to the
/// reference frame.
ModelPointTruth ComputeModelPointTruth(const GroundTruth& gt, const std::vector<Eigen::Vector2i>& pixels,
                                       const std::vector<int>& pixel_frames, const std::string& seq_dir,
                                       int reference_frame);

/// True position of model point i at frame t, camera frame [m]:
/// T_cam_world T_world_part(t) T_world_part(ref)^-1 p_world. Requires truth.valid(i).
Eigen::Vector3d TruePointCam(const GroundTruth& gt, const ModelPointTruth& truth, size_t i, int frame);

}  // namespace cmx
