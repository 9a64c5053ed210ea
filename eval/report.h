#pragma once
// `cmx report DIR... --out reports/`: merges any number of RUN/metrics.json (found recursively)
// into one results table written three ways with the same numbers (Markdown, CSV, JSON), each
// headed by the command and the commit that made it, plus PNG plots: per-frame pose error and
// contact distance of every run (from RUN/metrics_frames.json), and sweep heat maps when the
// runs differ in parameters.
#include <string>
#include <vector>

#include "core/options.h"

namespace cmx {

struct ReportOptions {
  std::string out_dir = "reports";  ///< output folder (created)
  std::string name = "report";      ///< file stem: <name>.md, <name>.csv, <name>.json
  std::string command;              ///< the command line that made the report (header)
  bool plots = true;                ///< write PNG plots under <out_dir>/plots/
  int decimals = 3;                 ///< digits after the point in all three tables

  template <class F>
  void ForEachField(F&& f) {
    f("out_dir", out_dir, "output folder");
    f("name", name, "file stem of the tables");
    f("command", command, "command line written into the headers");
    f("plots", plots, "write PNG plots");
    f("decimals", decimals, "digits after the decimal point");
  }
  void Check() const;
};

/// Every metrics.json under the given folders (recursively; a file path is taken as is), sorted,
/// without duplicates. Throws std::runtime_error naming a folder that does not exist.
std::vector<std::string> FindMetricsFiles(const std::vector<std::string>& dirs);

struct ReportResult {
  int runs = 0;
  std::vector<std::string> files;  ///< everything written
  Json table;                      ///< the JSON table (as written to <name>.json)
  std::string markdown;            ///< the Markdown table (as written to <name>.md)
};

/// Builds and writes the report. Throws std::runtime_error when no metrics.json is found
/// ("no metrics.json under ...: run cmx eval first") or one is malformed (naming it).
ReportResult WriteReport(const std::vector<std::string>& dirs, const ReportOptions& options = {});

/// The run's headline numbers as named columns (interaction metrics averaged over the true
/// interactions; missed interactions count in `detected` and the IoU/recall, not in errors).
/// Exposed for `cmx sweep` and the regression check.
std::vector<std::pair<std::string, double>> HeadlineMetrics(const Json& metrics);
/// True when a larger value of the headline column is better (IoU, recall, detected, fps).
bool HigherIsBetter(const std::string& column);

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
