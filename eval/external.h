#pragma once
// Scoring of another tool's results against the generator's ground truth (`cmx eval SEQ/ EXT/`
// on a folder without result.json): object poses as TUM trajectories (poses.json), dense point
// tracks (tracks.npy, tracks_pixels.npy, tracks.json), contact intervals (contacts.json) and
// scene flow (scene_flow/NNNNNN.sflow), each scored where present. The layouts: docs/formats.md
// §4 ("Results of other tools"); the metrics: docs/eval.md.
#include <string>

#include "core/options.h"
#include "eval/evaluate.h"

namespace cmx {

/// True when `folder` holds at least one of the files above.
bool HasExternalResults(const std::string& folder);

/// Scores what `folder` holds against SEQ/groundtruth/. The metrics name what was scored
/// ("scored") and what was not and why ("not_scored"). Throws std::runtime_error naming the file
/// and the problem on malformed input, and when the folder holds none of the files.
Json EvaluateExternal(const std::string& seq_dir, const std::string& folder, const EvalOptions& options = {});

/// A short table of what EvaluateExternal scored (what `cmx eval` prints).
std::string FormatExternalMetrics(const Json& metrics);

}  // namespace cmx
