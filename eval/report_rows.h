#pragma once
// The rows of `cmx report`: one per RUN/metrics.json, its identity (scene, noise, seed, the
// run's parameters), its headline numbers as named columns and the targets it meets. Shared by
// the tables (report.cpp), the sweep's decision (sweep_decision.cpp) and the regression check.
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/options.h"
#include "eval/targets.h"

namespace cmx {

struct ReportColumn {
  const char* name;    ///< CSV / JSON key
  const char* header;  ///< Markdown header with its unit
  bool integer;        ///< a count or a frame offset: printed without decimals where whole
};
/// Every column of the full tables, in order.
const std::vector<ReportColumn>& ReportColumns();
/// Index of a column by name; -1 when there is none.
int ReportColumnIndex(const std::string& name);

/// The run's headline numbers as named columns (interaction metrics averaged over the true
/// interactions; missed interactions count in `detected` and the IoU/recall, not in errors).
std::vector<std::pair<std::string, double>> HeadlineMetrics(const Json& metrics);
/// True when a larger value of the headline column is better (IoU, recall, detected, fps).
bool HigherIsBetter(const std::string& column);

struct ReportRow {
  std::string file, run, scene, noise, seed;
  std::map<std::string, std::string> params;  ///< flattened "stage.key" -> value text
  std::vector<double> values;                 ///< per ReportColumns()
  std::string frames_file;                    ///< metrics_frames.json next to metrics.json, if any
  std::string slug;                           ///< unique file-name stem of the run
  std::string image;                          ///< "WxH" of the run's camera, "" if unknown
  std::string run_commit;                     ///< commit of the cmx that made the run
  TargetCheck targets;
  double value(const std::string& column) const;
  std::string param(const std::string& key) const;  ///< "-" when the run lacks the key
};

/// Every metrics.json under the folders as a row. Throws std::runtime_error when there is none
/// ("run `cmx eval SEQ/ RUN/` first") or one is not a cmx metrics.json (naming it).
std::vector<ReportRow> LoadReportRows(const std::vector<std::string>& dirs);
/// Gives each row the default (`defaults`: {stage: {key: value}}) of every parameter it lacks:
/// a run made before an option existed ran with what became its default.
void FillMissingParameters(std::vector<ReportRow>& rows, const Json& defaults);
/// Parameters whose value differs between the rows (run identity keys aside): the sweep's axes.
std::vector<std::string> SweepAxesOf(const std::vector<ReportRow>& rows);

double MeanFinite(const std::vector<double>& v);
/// Fixed-point text, "" for non-finite, never "-0.000".
std::string Fixed(double v, int decimals);
/// Numbers in numeric order, then other text in lexicographic order.
bool LessNatural(const std::string& a, const std::string& b);
/// Numeric equality of two parameter texts ("1e-4" == "0.0001"), else text equality.
bool SameParameterValue(const std::string& a, const std::string& b);

}  // namespace cmx
