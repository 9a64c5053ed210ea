#pragma once
// The decision of a sweep (`cmx report` over runs that differ in parameters): per scene and
// over all runs, the cells (one per combination of the axes' values) ranked on a declared
// objective, with the margin of the best to the runner-up and to the default parameters, the
// runs behind each cell and their spread over seeds, ties reported as ties.
#include <map>
#include <string>
#include <vector>

#include "core/options.h"
#include "eval/report_rows.h"

namespace cmx {

/// Report columns compared in order (the first that differs decides), each in its own direction
/// (HigherIsBetter). The default: the fraction of runs meeting every target, then mean ADD-S,
/// then segment IoU.
struct SweepObjective {
  std::vector<std::string> columns = {"targets_met", "adds_mm", "seg_iou"};
};
/// "col1,col2,...": report columns; throws std::invalid_argument naming an unknown column.
SweepObjective ParseObjective(const std::string& text);

struct SweepCellScore {
  std::vector<std::string> key;     ///< the axes' values
  std::vector<double> objective;    ///< mean over the cell's runs, per objective column
  std::vector<double> lowest, highest;  ///< over the cell's runs, per objective column
  int runs = 0, targets_met = 0;    ///< runs in the cell; of these, meeting every target
  bool is_default = false;          ///< the default parameters of cmx run
};

struct SweepScopeDecision {
  std::string scope;                    ///< "" = all runs, else a scene
  std::vector<SweepCellScore> ranked;   ///< best first
  std::vector<int> rank;                ///< per ranked cell, 1 = best; equal objectives share a rank
  int tied = 1;                         ///< the first `tied` cells share the best objective (at the report's decimals)
  int default_rank = -1;                ///< index of the default cell in `ranked`, -1 if not in the sweep
};

struct SweepDecision {
  std::vector<std::string> axes;
  SweepObjective objective;
  std::vector<SweepScopeDecision> scopes;  ///< all runs first, then per scene (when there are several)
  std::string sentence;                    ///< the answer a person can quote
};

/// `defaults`: the default pipeline options as {stage: {key: value}} (the default cell is the
/// one whose axis values equal them; none when empty). Values are compared at `decimals`.
SweepDecision DecideSweep(const std::vector<ReportRow>& rows, const std::vector<std::string>& axes,
                          const SweepObjective& objective, const Json& defaults, int decimals);

/// The decision as Markdown (sentence, then a ranked table per scope) and as JSON.
std::string SweepDecisionMarkdown(const SweepDecision& d, int decimals);
Json SweepDecisionJson(const SweepDecision& d, int decimals);

}  // namespace cmx
