#pragma once
// Parameter sweeps (`cmx sweep`) and the end-to-end benchmark (`cmx bench`) as plans of cmx
// command lines: every cell is `cmx synth` + `cmx run` + `cmx eval` in its own folder. Running
// cells as separate processes keeps them independent (a crash or a leak stays in its cell, peak
// memory is measured per run) and makes `--emit-jobs` trivial: the job file holds exactly the
// commands the local sweep runs, one self-contained line per cell, for GNU parallel or a Slurm
// job array (scripts/sweep.sbatch).
#include <string>
#include <utility>
#include <vector>

#include "core/options.h"

namespace cmx {

/// One grid axis: "stage.key=v1,v2,..." (keys starting with "scene." edit the scene file and go
/// to `cmx synth`; all others go to `cmx run` as --set).
struct SweepAxis {
  std::string key;
  std::vector<std::string> values;
};
/// Parses "key=v1,v2,..."; throws std::invalid_argument naming the argument when malformed
/// (no '=', empty key, no values, empty value, key without a stage "stage.key").
SweepAxis ParseGridArgument(const std::string& text);

struct SweepOptions {
  std::string out_dir = "sweep";   ///< one folder per scene and cell below it
  std::string cmx = "cmx";         ///< the cmx binary used in the commands
  int threads = 2;                 ///< --threads of cmx synth and cmx run
  bool keep_sequences = true;      ///< keep the SEQs (false: jobs synthesize a private SEQ per cell and delete it after eval)
  bool force = false;              ///< redo cells whose RUN/metrics.json exists (else they are skipped)
  std::vector<std::string> synth_sets;  ///< extra --set for every synth (e.g. scene.image_scale=0.25)
  std::vector<std::string> run_sets;    ///< extra --set for every run
};

struct SweepCell {
  std::string scene_file;
  std::string scene;  ///< file stem
  std::vector<std::pair<std::string, std::string>> assignment;  ///< key -> value of this cell
  std::string name;   ///< folder name made of the assignment ("stiffness_weight-50_huber_delta-1e-05")
  std::string dir;    ///< out_dir/scene/name
  std::string seq_dir, run_dir;
  std::string seq_key;  ///< cells with the same seq_key can share one synthesized sequence
  std::vector<std::string> synth_cmd, run_cmd, eval_cmd;  ///< argv of each step
};

/// Every scene x every combination of the axes (the first axis varies slowest). Throws
/// std::invalid_argument on no scenes, a duplicate axis key, or a folder-name collision.
std::vector<SweepCell> PlanSweep(const std::vector<std::string>& scene_files, const std::vector<SweepAxis>& axes,
                                 const SweepOptions& options);

/// POSIX-shell quoting of one argument (bare when safe, else single quotes).
std::string ShellQuote(const std::string& arg);
/// The self-contained shell line of a cell, with every path as planned (PlanSweep makes them
/// absolute when given absolute): unless the cell is scored already (and not options.force), the
/// scene's SEQ is synthesized once under a lock shared by the cells (flock; keep_sequences false:
/// a private SEQ, removed after eval), then run and eval, all output appended to the cell's
/// log.txt (with each command, `set -x`); `&&` so a failed step stops the line.
std::string CellJobLine(const SweepCell& cell, const SweepOptions& options);
/// Whether the cell's RUN/metrics.json exists (a finished cell).
bool CellScored(const SweepCell& cell);
/// Writes one CellJobLine per cell (atomically); returns the number of lines.
int WriteJobsFile(const std::string& path, const std::vector<SweepCell>& cells, const SweepOptions& options);

/// Runs argv as a child process (no shell), stdout/stderr appended to `log_file`; returns its exit status.
int RunProcess(const std::vector<std::string>& argv, const std::string& log_file);

/// Google-Benchmark-style summary of repeated end-to-end runs: per scene the median over the
/// repetitions of total and per-stage wall time, fps and peak RSS, read from each RUN/result.json.
/// `runs[scene]` = the RUN folders of that scene's repetitions.
Json SummarizeBenchRuns(const std::vector<std::pair<std::string, std::vector<std::string>>>& runs, int threads);
/// The machine and build context (CPU model, cores, MHz, build type, commit, date) as Google
/// Benchmark's "context" object.
Json BenchContext(int threads);

}  // namespace cmx
