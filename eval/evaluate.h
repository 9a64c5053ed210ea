#pragma once
// Scoring of a run against the generator's ground truth (`cmx eval SEQ/ RUN/`): reads RUN/
// (result.json, model.ply, trajectories.npy, labels.npy, contact_K.txt, object_K_poses.txt) and
// SEQ/groundtruth/, and returns metrics.json (keys: docs/formats.md §5; definitions:
// docs/eval.md). Never calls the pipeline.
#include <string>

#include "core/options.h"
#include "eval/metrics.h"

namespace cmx {

struct EvalOptions {
  double recall_fraction = 0.1;           ///< add_recall / adds_recall: ADD(-S) below this fraction of the object diameter
  double max_depth_mismatch = 0.03;       ///< wrong-sequence check: largest median |z_model - z_SEQ(u, v)| [m]
  double timestamp_tolerance = 5e-4;      ///< a RUN timestamp matches a SEQ frame within this [s]
  bool contact_distance_series = true;    ///< compute the per-frame actor-to-scene distance for plots
  double epe_bin_mm = 0.01;               ///< tracking EPE median/p90 resolution [mm]

  template <class F>
  void ForEachField(F&& f) {
    f("recall_fraction", recall_fraction, "add_recall, adds_recall: ADD(-S) threshold as a fraction of the object diameter");
    f("max_depth_mismatch", max_depth_mismatch, "wrong-sequence check: median model-vs-SEQ depth difference limit [m]");
    f("timestamp_tolerance", timestamp_tolerance, "timestamp matching tolerance [s]");
    f("contact_distance_series", contact_distance_series, "compute per-frame actor-to-scene distance for plots");
    f("epe_bin_mm", epe_bin_mm, "tracking EPE quantile resolution [mm]");
  }
  void Check() const;
};

struct EvaluationResult {
  Json metrics;  ///< RUN/metrics.json (keys: docs/formats.md §5)
  Json frames;   ///< RUN/metrics_frames.json: per-frame series for plots (pose error, EPE, contact distance)
};

/// Scores RUN against SEQ. Throws std::runtime_error naming the file and the problem when SEQ has
/// no groundtruth/, RUN lacks a file, or RUN was made from another sequence (frame count,
/// timestamps, camera, or model geometry do not match SEQ).
EvaluationResult EvaluateRunDetailed(const std::string& seq_dir, const std::string& run_dir, const EvalOptions& options = {});
/// The metrics only.
Json EvaluateRun(const std::string& seq_dir, const std::string& run_dir, const EvalOptions& options = {});

/// Writes RUN/metrics.json and RUN/metrics_frames.json (each atomically: temp file + rename).
void WriteEvaluation(const std::string& run_dir, const EvaluationResult& result);

/// {mean, median[, max][, p90]} of a summary; null values when it has no samples.
Json StatsJson(const SummaryStats& s, bool with_max = true, bool with_p90 = false);

/// A short human-readable table of the headline metrics (what `cmx eval` prints).
std::string FormatMetricsTable(const Json& metrics);

}  // namespace cmx
