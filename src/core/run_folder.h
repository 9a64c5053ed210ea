#pragma once
// RUN/, the folder `cmx run` writes and `cmx eval` and `cmx render` read: the one owner of its
// file names, shapes and internal consistency (docs/formats.md, RUN/). Plain data in, plain
// data out: whether a run belongs to a sequence is the reader's caller's question (it has the
// sequence), what the numbers mean is the stages'. The robot files (robot/robot.h) and the
// metrics (eval/) have their own owners.
#include <cstdint>
#include <string>
#include <vector>

#include "core/options.h"
#include "core/point_cloud.h"
#include "core/trajectories.h"
#include "core/trajectory_io.h"

namespace cmx {

/// File names inside RUN/; K counts the interactions from 1.
namespace run_file {
inline constexpr char kResult[] = "result.json";
inline constexpr char kModel[] = "model.ply";
inline constexpr char kTrajectories[] = "trajectories.npy";
inline constexpr char kLabels[] = "labels.npy";
std::string Contact(int k);        ///< contact_K.txt
std::string ObjectPoses(int k);    ///< object_K_poses.txt
std::string ObjectCluster(int k);  ///< object_K_cluster.npy
/// `pattern` with every {K} replaced by k.
std::string Numbered(std::string pattern, int k);
}  // namespace run_file

/// One detected interaction: its frames and its two TUM files.
struct RunInteraction {
  int number = 0;                         ///< K (from 1)
  int onset_frame = 0, offset_frame = 0;  ///< sequence frames, inclusive
  int label = 0;                          ///< the object's label in labels.npy (K + 1 unless result.json says)
  std::string contact_file, poses_file;   ///< as result.json names them (relative to RUN/ or absolute)
  std::vector<StampedPose> contact;       ///< contact point (translation) and local frame per frame, camera frame
  std::vector<StampedPose> poses;         ///< object motion T_t, p_t = T_t p_onset, per frame
  bool has_contact = false, has_poses = false;  ///< the files exist (the reader reads what exists)
  std::vector<uint8_t> cluster;           ///< initial moving cluster over the model points; empty = none
};

struct RunFolder {
  Json result = Json::object();    ///< result.json; the fields below are its checked copies
  PointCloud model;                ///< model.ply: the points of frame first_frame (with pixels)
  std::vector<uint8_t> labels;     ///< labels.npy: 0 background, 1 actor, K + 1 object of interaction K
  PointTrajectories trajectories;  ///< trajectories.npy: row r = sequence frame first_frame + r
  /// model.ply first_row: per point, the row from which it is tracked (a model that grew:
  /// TrackerOptions::grow_distance); empty = every point from row 0.
  std::vector<int> first_rows;
  int first_frame = 0;             ///< result.json sequence.first_frame
  int sequence_frames = -1;        ///< result.json sequence.sequence_frames (-1 = not stated)
  std::vector<double> timestamps;  ///< result.json sequence.timestamps, one per row (empty = not stated)
  std::vector<RunInteraction> interactions;  ///< result.json interactions[]

  int frames() const { return trajectories.frames; }
  int last_frame() const { return first_frame + trajectories.frames - 1; }
};

/// Writes model.ply, trajectories.npy, labels.npy, each interaction's contact_K.txt,
/// object_K_poses.txt and (when it has one) object_K_cluster.npy under these names (K =
/// number; result.json, written as given, must name them so), into the existing folder `dir`
/// (a staging folder: core/output_dir.h). `trajectories`: the rows to write instead of
/// run.trajectories (the caller's own, so the largest output is not copied).
void WriteRunFolderFiles(const std::string& dir, const RunFolder& run, const PointTrajectories* trajectories = nullptr);

/// Reads RUN/ and checks it in itself: the model has points and pixels, labels and trajectories
/// match its point count, trajectories are finite and as many rows as sequence.frames, the
/// interactions lie inside the tracked frames with labels in [2, 255]. Contact and pose files
/// are read when they exist (has_contact, has_poses); `cluster_pattern` ({K} = the number,
/// empty = none) names the optional cluster masks. Throws std::runtime_error naming the file
/// (and the field of result.json).
RunFolder ReadRunFolder(const std::string& dir, const std::string& cluster_pattern = "object_{K}_cluster.npy");

/// The path of a file named by result.json: absolute, or relative to the run folder.
std::string RunFilePath(const std::string& dir, const std::string& name);

}  // namespace cmx
