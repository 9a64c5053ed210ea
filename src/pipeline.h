#pragma once
// The whole chain of the paper, one function from an RGBD sequence to a result (docs/pipeline.md):
// frame-0 model -> non-rigid tracking (dense trajectories) -> actor segmentation -> contact
// detection -> contact-guided object segmentation and 6DOF motion per interaction.
// Never reads ground truth. WriteRunFolder writes RUN/ (docs/formats.md §4).
#include <array>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "core/backproject.h"
#include "core/camera.h"
#include "core/frame_store.h"
#include "core/options.h"
#include "core/point_cloud.h"
#include "core/sequence.h"
#include "core/trajectories.h"
#include "interaction/interaction_analysis.h"
#include "robot/robot.h"
#include "robot/robot_options.h"

#include "registration/tracker.h"

namespace cmx {

/// Options of the run itself (stage "run").
struct RunOptions {
  unsigned long seed = 1;    ///< seeds every random choice of the run (subsampling, k-means++, RANSAC)
  int threads = 0;           ///< OpenMP threads (0 = all cores, at most the hardware threads)
  int first_frame = 0;       ///< first sequence frame processed (its cloud is the model)
  int end_frame = -1;        ///< one past the last frame processed (-1 = the sequence's end)
  bool keep_static_contacts = false;  ///< report contacts that move nothing as interactions too
  /// Memory for the frames the tracking read and the analysis reads again (FrameStore); beyond
  /// it, frames are read again from disk. 0: the page faults of keeping them cost more than the
  /// reading they save on the standard scenes [MiB].
  int frame_memory_mb = 0;

  template <class F>
  void ForEachField(F&& f) {
    f("seed", seed, "random seed of the run");
    f("threads", threads, "OpenMP threads, in [0, hardware threads] (0 = all cores)");
    f("first_frame", first_frame, "first frame processed (the model's frame)");
    f("end_frame", end_frame, "one past the last frame processed (-1 = end)");
    f("keep_static_contacts", keep_static_contacts, "keep contacts whose object does not move");
    f("frame_memory_mb", frame_memory_mb, "memory for tracked frames kept for the analysis; beyond it they are read again (0 = none) [MiB]");
  }
  void Check() const;
};

/// Every stage's options, bound as "stage.key" by BindOptions.
struct PipelineOptions {
  SequenceInputOptions input;  ///< stage "input": intrinsics for sequences without camera.json
  BackProjectOptions model;    ///< stage "model": the frame-0 model (downsampled)
  BackProjectOptions frames;   ///< stage "frames": every tracked frame
  NonRigidIcpOptions nonrigid;  ///< stage "nonrigid"
  TrackerOptions tracker;       ///< stage "tracker": per-frame starts, tearing
  ActorSegmentationOptions actor;  ///< stage "actor"
  ContactOptions contact;          ///< stage "contact"
  ObjectMotionOptions object;      ///< stage "object"
  RobotOptions robot;              ///< stage "robot": grasp primitive, articulation, exports (paper §5)
  RunOptions run;                  ///< stage "run"

  PipelineOptions();  ///< the pipeline's defaults (model: every 2nd pixel, 1 cm voxels; frames: every 2nd pixel; both: noisy depth filtered)
};

/// Binds every stage of `options` (which must outlive `set`) under its stage name.
void BindOptions(OptionSet& set, PipelineOptions& options);

/// The interaction analysis's share of the options (actor, contact, object, run.seed,
/// run.keep_static_contacts).
InteractionOptions InteractionOptionsOf(const PipelineOptions& options);

struct PipelineResult {
  std::string sequence_folder;
  int sequence_frames = 0;           ///< frames in the sequence
  int first_frame = 0;               ///< sequence index of trajectory frame 0
  std::vector<double> timestamps;    ///< per processed frame [s]
  Camera camera;
  PointCloud model;                  ///< frame first_frame, downsampled; pixels = source (u, v)
  PointTrajectories trajectories;    ///< [processed frames, model points], camera frame
  /// Per model point, the trajectory row from which it is tracked: the model grew
  /// (tracker.grow_distance) by the points after the first frame's; empty = all from row 0.
  std::vector<int> first_rows;
  std::vector<std::array<int, 6>> grown_anchors;  ///< per gained point: the points that carried it back
  Json tracking;                     ///< tracking summary (per-frame diagnostics)
  InteractionAnalysis analysis;
  std::vector<RobotResult> robot;    ///< per kept interaction (same order as analysis.interactions)
  std::vector<std::pair<std::string, double>> stage_seconds;  ///< "model", "tracking", "actor", "contact", "object", "robot"
  double total_seconds = 0;
  int threads = 0;                   ///< OpenMP threads used
  /// "complete": every stage ran; "not run": tracking only (cmx track); "failed": a stage after
  /// the tracking failed (failed_stage, error), the tracking is kept.
  std::string analysis_status = "not run";
  std::string failed_stage, error;
};

struct PipelineHooks {
  /// Replaces the non-rigid tracker (tests, oracle studies): (model, first_frame, last_frame
  /// inclusive) -> trajectories with frame 0 = the model.
  std::function<PointTrajectories(const PointCloud& model, int first_frame, int last_frame)> track;
  /// Progress of the tracking: (frames done, frames total).
  std::function<void(int, int)> tracking_progress;
};

/// Runs the whole chain: RunTracking, then RunAnalysis. Throws std::invalid_argument on bad
/// options or a frame range outside the sequence, std::runtime_error on a sequence too short
/// (< 2 frames in range), an empty model, a seed pixel without a model point, or unreadable
/// frames. No actor and no interaction are valid results (analysis.no_actor,
/// analysis.interactions empty).
PipelineResult RunPipeline(const RgbdSequenceReader& sequence, const PipelineOptions& options,
                           const PipelineHooks& hooks = {});
/// The first two stages: the frame-0 model and its trajectories (labels all 0, analysis_status
/// "not run"). `frames` back-projects with options.frames (std::invalid_argument if not); the
/// clouds it keeps serve RunAnalysis. Throws as RunPipeline for the frame range, the model and
/// the frames.
PipelineResult RunTracking(const FrameStore& frames, const PipelineOptions& options, const PipelineHooks& hooks = {});
/// The stages after tracking on `result` (interaction analysis, robot). On an error it sets
/// result->analysis_status = "failed", failed_stage and error, leaves the tracking as it was
/// (no labels, no interactions) and rethrows.
void RunAnalysis(const FrameStore& frames, const PipelineOptions& options, PipelineResult* result);

/// result.json content (docs/formats.md §4 "result.json": parameters, seed, threads, version,
/// commit, sequence, model_points, stage_seconds, interactions, plus actor / contact details).
Json RunResultJson(const PipelineResult& result, const PipelineOptions& options);

/// Robot stage input of kept interaction k (0-based) of `result`: the object segment (model
/// points), the contact point and motions onset..offset, the timestamps and sequence frames,
/// and `dense` (may be empty) as the full-resolution cloud of the model's frame.
RobotInput MakeRobotInput(const PipelineResult& result, size_t k, const PointCloud& dense);

/// Writes RUN/: result.json, model.ply, trajectories.npy, labels.npy, contact_K.txt,
/// object_K_poses.txt (K = 1, 2, ...), robot.json and the robot stage's per-K files into `out`,
/// then commits it. Make `out` before the pipeline runs, so that a bad --out fails before the work.
void WriteRunFolder(StagedOutputDir& out, const PipelineResult& result, const PipelineOptions& options);
/// The checks of a RUN/ folder written from the sequence `seq_folder` (core/output_dir.h).
OutputSpec RunOutputSpec(const std::string& seq_folder, bool force = false);
/// The same into `out_dir`, checked now (for tests and library callers).
void WriteRunFolder(const std::string& out_dir, const PipelineResult& result, const PipelineOptions& options);

}  // namespace cmx
