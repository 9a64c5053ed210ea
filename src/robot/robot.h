#pragma once
// From observation to robot (paper §5): per interaction, the grasp primitive on the handle,
// the articulation model of the object's motion, the grasp frame moved with the object (TUM
// trajectory + Cartesian waypoints) and an action graph approach -> grasp -> move -> release.
// Everything is in the camera frame (the pipeline never sees the world frame).
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/point_cloud.h"
#include "core/trajectory_io.h"
#include "robot/articulation.h"
#include "robot/grasp_primitive.h"
#include "robot/robot_options.h"

namespace cmx {

struct RobotInput {
  PointCloud segment;                    ///< object segment at the onset frame (points + normals used), camera frame
  Eigen::Vector3d contact_point = Eigen::Vector3d::Zero();  ///< where the hand holds the object, at the onset pose, camera frame [m]
  std::vector<Eigen::Isometry3d> motions;  ///< per frame onset..offset: p_t = T * p_onset (camera frame)
  std::vector<double> timestamps;        ///< per frame onset..offset [s]
  /// Optional: a full-resolution cloud of the same geometry (e.g. BackProjectFrame of frame 0
  /// with default options when nothing moved before onset). The handle is then detected on its
  /// points within robot.dense_radius of a segment point: a downsampled model keeps only a few
  /// dozen points of a 2 cm bar.
  PointCloud dense;
  int onset_frame = 0;                   ///< sequence indices, for the action graph
  int offset_frame = 0;
};

struct RobotResult {
  int onset_frame = 0, offset_frame = 0;
  std::vector<double> timestamps;
  bool has_grasp = false;
  bool grasp_from_dense = false;         ///< the handle was detected on RobotInput::dense
  std::string grasp_error;               ///< why there is no grasp primitive (when !has_grasp)
  GraspPrimitive grasp;                  ///< indices refer to the cloud it was detected on (segment or dense)
  ArticulationModel articulation;
  Eigen::Vector3d contact_point = Eigen::Vector3d::Zero();
  /// Grasp frame per frame: observed (T_t * T_cam_grasp) and as the articulation model
  /// predicts it (smooth, what a Cartesian planner should follow; = observed for free).
  /// Empty without a grasp primitive.
  std::vector<StampedPose> grasp_observed, grasp_model;
};

/// The points of `dense` within `radius` of a point of `segment` (hash grid; order kept), and
/// those within `centre_radius` of `centre` (0 = none).
PointCloud SelectNear(const PointCloud& dense, const PointCloud& segment, double radius,
                      const Eigen::Vector3d& centre = Eigen::Vector3d::Zero(), double centre_radius = 0);

/// Grasp primitive + articulation + grasp trajectories. Throws std::invalid_argument on bad
/// input (sizes, too few frames, non-finite values). A missing handle is reported in
/// has_grasp / grasp_error, or thrown with options.require_handle.
RobotResult AnalyzeInteraction(const RobotInput& input, const RobotOptions& options = {});

/// robot.json entry of one interaction (k from 1), naming the files below.
nlohmann::ordered_json RobotResultToJson(int k, const RobotResult& result);
/// Action graph of one interaction: nodes approach, grasp, move, release; edges with conditions.
nlohmann::ordered_json ActionGraphJson(int k, const RobotResult& result, const RobotOptions& options = {});
/// Cartesian waypoints {"frame", "waypoints": [{"t", "position", "orientation_xyzw"}]}.
nlohmann::ordered_json WaypointsJson(const std::vector<StampedPose>& poses);

/// Writes into dir, for interaction k: grasp_K.txt (observed grasp frame, TUM),
/// grasp_K_model.txt (model grasp frame, TUM), waypoints_K.json, action_graph_K.json (the
/// grasp files only with a grasp primitive). Returns the robot.json entry.
nlohmann::ordered_json WriteRobotOutputs(const std::string& dir, int k, const RobotResult& result,
                                         const RobotOptions& options = {});
/// All interactions: the per-K files and robot.json {"frame": "camera", "parameters",
/// "interactions": [...]}.
void WriteRobotOutputs(const std::string& dir, const std::vector<RobotResult>& results, const RobotOptions& options = {});

/// What eval needs back from robot.json, per interaction (in file order).
struct RobotSummary {
  int onset_frame = 0, offset_frame = 0;
  bool has_grasp = false;
  std::string rule;
  Eigen::Vector3d handle_center = Eigen::Vector3d::Zero(), handle_axis = Eigen::Vector3d::Zero();
  double handle_radius = 0, handle_length = 0;
  std::string joint_type;
  Eigen::Vector3d joint_axis = Eigen::Vector3d::Zero(), joint_point = Eigen::Vector3d::Zero();
  double range_lo = 0, range_hi = 0;  ///< rad (revolute) or m (prismatic)
  double confidence = 0;
};
/// Throws naming the file on missing or malformed content.
std::vector<RobotSummary> ReadRobotJson(const std::string& path);

}  // namespace cmx
