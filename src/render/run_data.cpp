#include "render/run_data.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "core/fs.h"
#include "core/run_folder.h"

namespace cmx {
namespace {

// Row of the tracked frame whose time matches t (TUM files are matched by timestamp). Within
// 0.45 frame periods the nearest frame is unambiguous, and an RGB timestamp (TUM associations
// pair it with a depth image up to ~20 ms apart) still finds its frame.
int RowOfTime(const std::vector<double>& row_times, double t, const std::string& file, size_t line) {
  double tolerance = 1e-3;
  if (row_times.size() > 1) {
    std::vector<double> gaps(row_times.size() - 1);
    for (size_t i = 0; i + 1 < row_times.size(); ++i) gaps[i] = row_times[i + 1] - row_times[i];
    std::nth_element(gaps.begin(), gaps.begin() + gaps.size() / 2, gaps.end());
    tolerance = std::max(tolerance, 0.45 * gaps[gaps.size() / 2]);
  }
  const auto it = std::lower_bound(row_times.begin(), row_times.end(), t);
  int best = -1;
  double best_dt = 1e300;
  for (auto c : {it, it == row_times.begin() ? it : it - 1}) {
    if (c == row_times.end()) continue;
    const double dt = std::abs(*c - t);
    if (dt < best_dt) best_dt = dt, best = static_cast<int>(c - row_times.begin());
  }
  if (best < 0 || best_dt > tolerance) {
    std::ostringstream s;
    s << file << ": entry " << line + 1 << " has timestamp " << std::fixed << t << ", which is no tracked frame of the run";
    throw std::runtime_error(s.str());
  }
  return best;
}

}  // namespace

// Reads RUN/ (core/run_folder.h) and checks it against SEQ/: same frames, same timestamps.
RunData ReadRun(const std::string& run_dir, const RgbdSequenceReader& seq, const std::string& seq_dir,
                const RenderOptions& options, std::vector<std::string>* notes) {
  RunFolder folder = ReadRunFolder(run_dir, options.cluster_file);
  const std::string result_path = RunFilePath(run_dir, run_file::kResult);
  const std::string traj_path = RunFilePath(run_dir, run_file::kTrajectories);
  RunData run;
  run.dir = run_dir;
  run.result = std::move(folder.result);
  run.model = std::move(folder.model);
  run.labels = std::move(folder.labels);
  run.traj = std::move(folder.trajectories);
  run.first_frame = folder.first_frame;
  const int F = run.traj.frames;
  if (folder.sequence_frames >= 0 && folder.sequence_frames != seq.size()) {
    std::ostringstream s;
    s << seq_dir << ": has " << seq.size() << " frames but " << result_path << " says sequence.sequence_frames = "
      << folder.sequence_frames << " (another sequence?)";
    throw std::runtime_error(s.str());
  }
  const int64_t end = int64_t{run.first_frame} + F;  // one past the last tracked frame, in 64 bits: no overflow
  if (end > seq.size()) {
    std::ostringstream s;
    s << traj_path << ": tracked frames " << run.first_frame << ".." << end - 1 << " are out of range of " << seq_dir
      << " (" << seq.size() << " frames): another sequence?";
    throw std::runtime_error(s.str());
  }
  run.row_times.resize(F);
  for (int r = 0; r < F; ++r) run.row_times[r] = seq.timestamp(run.first_frame + r);
  for (size_t i = 0; i < folder.timestamps.size(); ++i) {
    const double ts_seq = run.row_times[i];
    if (std::abs(folder.timestamps[i] - ts_seq) > 1e-4) {
      std::ostringstream s;
      s << seq_dir << ": frame " << run.first_frame + i << " has timestamp " << std::fixed << ts_seq << " but " << result_path
        << " says " << folder.timestamps[i] << " (another sequence?)";
      throw std::runtime_error(s.str());
    }
  }

  for (RunInteraction& ri : folder.interactions) {
    RunDataInteraction it;
    it.number = ri.number;
    it.label = ri.label;
    it.onset = ri.onset_frame;
    it.offset = ri.offset_frame;
    const std::string contact_path = RunFilePath(run_dir, ri.contact_file);
    const std::string poses_path = RunFilePath(run_dir, ri.poses_file);
    for (const std::string& path : {contact_path, poses_path})
      if (!PathExists(path)) throw std::runtime_error(path + ": missing (a run folder holds it: docs/formats.md, RUN/)");
    for (size_t i = 0; i < ri.contact.size(); ++i) {
      const int f = run.first_frame + RowOfTime(run.row_times, ri.contact[i].timestamp, contact_path, i);
      it.contact[f] = ri.contact[i].pose.translation().cast<float>();
      it.contact_axes[f] = ri.contact[i].pose.linear();
    }
    for (size_t i = 0; i < ri.poses.size(); ++i)
      it.motion[run.first_frame + RowOfTime(run.row_times, ri.poses[i].timestamp, poses_path, i)] = ri.poses[i].pose;
    it.cluster = std::move(ri.cluster);
    if (it.cluster.empty())
      notes->push_back(run_dir + "/" + run_file::Numbered(options.cluster_file, it.number) + " absent: segmentation_" +
                       std::to_string(it.number) + ".png shows the contact area without the initial motion cluster");
    run.interactions.push_back(std::move(it));
  }
  for (int f : options.frames)
    if (f < run.first_frame || f > run.last_frame())
      throw std::runtime_error("render.frames: frame " + std::to_string(f) + " is out of range of the tracked frames " +
                               std::to_string(run.first_frame) + ".." + std::to_string(run.last_frame()) + " of " + traj_path);
  return run;
}

}  // namespace cmx
