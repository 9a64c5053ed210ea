#pragma once
// `cmx report DIR... --out reports/`: merges any number of RUN/metrics.json (found recursively)
// into a Markdown report (the targets met, a headline table with a mark per target, and for runs
// that differ in parameters the sweep's decision), a CSV and a JSON table of every metric (same
// numbers; the JSON holds the provenance), plus PNG plots: per-frame pose error and contact
// distance of every run (from RUN/metrics_frames.json), and sweep heat maps.
#include <string>
#include <vector>

#include "core/options.h"

namespace cmx {

struct ReportOptions {
  std::string out_dir = "reports";  ///< output folder (created)
  std::string name = "report";      ///< file stem: <name>.md, <name>.csv, <name>.json
  std::string command;              ///< the command line that made the report (header)
  bool plots = true;                ///< write PNG plots under <out_dir>/plots/
  bool run_plots = true;            ///< with plots: also each run's pose and contact plots (else a sweep's heat maps only)
  int decimals = 3;                 ///< digits after the point in all three tables
  std::string objective;            ///< a sweep's objective: report columns in order ("" = targets_met,adds_mm,seg_iou)
  /// Not an option: the default pipeline options {stage: {key: value}}, to mark a sweep's default cell.
  Json defaults = Json::object();

  template <class F>
  void ForEachField(F&& f) {
    f("out_dir", out_dir, "output folder");
    f("name", name, "file stem of the tables");
    f("command", command, "command line written into the headers");
    f("plots", plots, "write PNG plots");
    f("run_plots", run_plots, "with plots: each run's pose and contact plots too (false: a sweep's heat maps only)");
    f("decimals", decimals, "digits after the decimal point");
    f("objective", objective, "a sweep's objective: report columns compared in order (empty = targets_met,adds_mm,seg_iou)");
  }
  void Check() const;
};

/// Every metrics.json under the given folders (recursively; a file path is taken as is), sorted,
/// without duplicates. Throws std::runtime_error naming a folder that does not exist.
std::vector<std::string> FindMetricsFiles(const std::vector<std::string>& dirs);

struct ReportResult {
  int runs = 0;
  std::vector<std::string> files;  ///< everything written
  std::vector<std::string> plots;  ///< of these, the PNG plots
  Json table;                      ///< the JSON table (as written to <name>.json)
  std::string markdown;            ///< the Markdown report (as written to <name>.md)
  std::string summary;             ///< a few lines for the terminal: targets met per group, a sweep's answer
};

/// Builds and writes the report. Throws std::runtime_error when no metrics.json is found
/// ("no metrics.json under ...: run cmx eval first") or one is malformed (naming it).
ReportResult WriteReport(const std::vector<std::string>& dirs, const ReportOptions& options = {});

/// Regression check of the runs under `dirs` against thresholds
/// {"checks": [{"scene": "drawer_open" | "*", "noise": "none" | "*", "metric": <report column>,
///              "min": x | "max": x}, ...]}: every matching run must satisfy every check (a
/// missing value fails; a check that matches no run fails). Returns {"passed", "failed",
/// "results": [{metric, scene, noise, seed, run, value, min|max, passed, by}]}; throws
/// naming `source` on a malformed thresholds file.
Json CheckRegression(const std::vector<std::string>& dirs, const Json& thresholds, const std::string& source = "thresholds");
/// A table of what regressed and by how much (or one line when all passed).
std::string FormatRegression(const Json& result);

}  // namespace cmx
