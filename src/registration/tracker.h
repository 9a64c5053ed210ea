#pragma once
// Tracking through a sequence (paper §3.1-3.2): the frame-0 model is warped frame by frame to
// each new frame, starting from its previous state, which gives dense point trajectories.
#include <Eigen/Geometry>
#include <functional>
#include <vector>

#include "core/backproject.h"
#include "core/point_cloud.h"
#include "core/sequence.h"
#include "core/trajectories.h"
#include "registration/nonrigid_icp.h"

namespace cmx {

/// Diagnostics of one frame's registration.
struct FrameDiagnostics {
  int frame = 0;            ///< sequence index
  double timestamp = 0;     ///< seconds (0 when frames come from a function)
  int frame_points = 0;     ///< points of the frame cloud
  int correspondences = 0;  ///< in the last step
  int icp_iterations = 0;
  int catch_up_iterations = 0;      ///< of these, past the cap (NonRigidIcpOptions::catch_up_icp_iterations)
  int rigid_starts = 0;             ///< components started from their rigid motion (NonRigidIcpOptions::rigid_start)
  int gauss_newton_iterations = 0;
  int cg_iterations = 0;            ///< total over the frame's steps
  int max_cg_iterations_step = 0;   ///< largest CG count of one step (== cap: CG did not converge)
  double cg_relative_residual = 0;  ///< at exit of the last step
  double energy_initial = 0;        ///< E before the first step
  double energy_final = 0;          ///< E after the last step
  bool converged = false;
  double seconds_frame = 0;  ///< reading + back-projection of the frame
  double seconds_index = 0, seconds_correspondences = 0, seconds_assembly = 0, seconds_coarse = 0, seconds_cg = 0;
  double seconds_total = 0;  ///< registration
};

struct TrackingResult {
  int first_frame = 0, last_frame = 0;
  /// [last - first + 1 frames, model points], camera frame; frame 0 (= first_frame) is the model.
  PointTrajectories trajectories;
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
                             const NonRigidIcpOptions& options, const BackProjectOptions& frame_options,
                             const TrackingCallback& callback = {});

/// The same with frame clouds from a function (frame index -> cloud), e.g. for tests.
TrackingResult TrackSequence(const std::function<PointCloud(int)>& frame_cloud, int first_frame, int last_frame,
                             const PointCloud& model, const NonRigidIcpOptions& options,
                             const TrackingCallback& callback = {});

}  // namespace cmx
