#pragma once
// Shared plumbing of the cmx subcommands: every subcommand takes --config FILE.json and
// --set stage.key=value (repeatable), resolves them into its OptionSet, checks them, and writes
// the effective parameters next to its outputs.
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "core/options.h"

namespace cmx {
struct PipelineOptions;
}

namespace cmx::app {

struct ConfigArgs {
  std::string config_file;
  std::vector<std::string> sets;
};

/// Adds --config and --set to a subcommand.
void AddConfigArgs(CLI::App* sub, ConfigArgs* args);
/// Applies --config then --set in order, then Check(); throws with a clear message.
void ResolveOptions(OptionSet& options, const ConfigArgs& args);

/// What the pipeline subcommands (run, track) take: SEQ, --out, --threads, --force, --frames,
/// --config and --set.
struct PipelineArgs {
  std::string folder, out, frames;
  int threads = -1;  // -1: not given
  bool force = false;
  ConfigArgs config;
};
/// Adds them to `sub` with a footer listing every option key and its default.
void AddPipelineArgs(CLI::App* sub, PipelineArgs* args, const std::string& writes);
/// The options of `args` (defaults, --config, --set, --threads, --frames), checked.
void ResolvePipelineOptions(const PipelineArgs& args, PipelineOptions* options);
/// The pipeline's default options as {stage: {key: value}} (a report marks a sweep's default cell).
Json DefaultPipelineParameters();

// One registration function per subcommand (src/app/cmd_<name>.cpp).
void AddInfoCommand(CLI::App& app);
void AddDemoCommand(CLI::App& app);
void AddRunCommand(CLI::App& app);
void AddTrackCommand(CLI::App& app);
void AddOptionsCommand(CLI::App& app);
void AddEvalCommand(CLI::App& app);
void AddReportCommand(CLI::App& app);
void AddSynthCommand(CLI::App& app);
void AddRenderCommand(CLI::App& app);
void AddSweepCommand(CLI::App& app);
void AddBenchCommand(CLI::App& app);

}  // namespace cmx::app
