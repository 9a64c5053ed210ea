#pragma once
// What the figures draw from a run: RUN/ (read by core/run_folder.h) checked against its SEQ/
// and keyed by sequence frame.
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/options.h"
#include "core/point_cloud.h"
#include "core/sequence.h"
#include "core/trajectories.h"
#include "render/figures.h"

namespace cmx {

/// One interaction of the run, keyed by sequence frame.
struct RunDataInteraction {
  int number = 0;  // K (from 1)
  int onset = 0, offset = 0;  // sequence frames, inclusive
  int label = 0;  // the object's label in labels.npy (K + 1 unless result.json says)
  std::map<int, Eigen::Vector3f> contact;     // sequence frame -> contact point (camera frame)
  std::map<int, Eigen::Matrix3d> contact_axes;  // sequence frame -> local frame orientation (identity = unknown)
  std::map<int, Eigen::Isometry3d> motion;    // sequence frame -> T (p_t = T p_onset)
  std::vector<uint8_t> cluster;               // initial motion cluster mask; empty = not stored
};

/// The run as the figures read it.
struct RunData {
  std::string dir;
  Json result;
  PointCloud model;
  std::vector<uint8_t> labels;
  PointTrajectories traj;
  int first_frame = 0;
  std::vector<double> row_times;  // per tracked row
  std::vector<RunDataInteraction> interactions;

  int last_frame() const { return first_frame + traj.frames - 1; }
  int row(int frame) const { return frame - first_frame; }
};

/// Reads RUN/ and checks it against SEQ/ (same frames, same timestamps); `notes` gets one line
/// per optional file that is absent. Throws std::runtime_error naming the file.
RunData ReadRun(const std::string& run_dir, const RgbdSequenceReader& seq, const std::string& seq_dir,
                const RenderOptions& options, std::vector<std::string>* notes);

}  // namespace cmx
