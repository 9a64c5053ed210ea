#include "app/command.h"

#include <stdexcept>

#include "pipeline.h"

namespace cmx::app {

namespace {

// "A:B" (B exclusive), "A:" (to the end) or "A" (from A to the end).
void ParseFrames(const std::string& text, RunOptions* run) {
  const size_t colon = text.find(':');
  try {
    size_t used = 0;
    const std::string a = text.substr(0, colon);
    run->first_frame = a.empty() ? 0 : std::stoi(a, &used);
    if (!a.empty() && used != a.size()) throw std::invalid_argument("");
    run->end_frame = -1;
    if (colon != std::string::npos) {
      const std::string b = text.substr(colon + 1);
      if (!b.empty()) {
        run->end_frame = std::stoi(b, &used);
        if (used != b.size()) throw std::invalid_argument("");
      }
    }
  } catch (const std::exception&) {
    throw std::invalid_argument("--frames must be A:B, A: or :B with integer frame indices (got \"" + text + "\")");
  }
}

}  // namespace

void AddConfigArgs(CLI::App* sub, ConfigArgs* args) {
  sub->add_option("--config", args->config_file, "JSON file of options {\"stage\": {\"key\": value}}")->check(CLI::ExistingFile);
  sub->add_option("--set", args->sets, "override one option: stage.key=value (repeatable)")->take_all();
}

void ResolveOptions(OptionSet& options, const ConfigArgs& args) {
  if (!args.config_file.empty()) options.ApplyFile(args.config_file);
  for (const std::string& s : args.sets) options.Set(s);
  options.Check();
}

void AddPipelineArgs(CLI::App* sub, PipelineArgs* args, const std::string& writes) {
  sub->add_option("SEQ", args->folder, "sequence folder (TUM layout)")->required();
  sub->add_option("--out", args->out, "output folder RUN/ (an earlier one there is replaced atomically)")->required();
  sub->add_option("--threads", args->threads, "OpenMP threads, in [0, hardware threads] (0 = all cores; default: run.threads)");
  sub->add_flag("--force", args->force, "replace --out even when it is a non-empty folder that cmx did not write");
  sub->add_option("--frames", args->frames, "frame range A:B (B exclusive; A: to the end)");
  AddConfigArgs(sub, &args->config);
  // The footer lists the keys a user sets, with their defaults; `cmx options` lists all.
  PipelineOptions defaults;
  OptionSet set;
  BindOptions(set, defaults);
  sub->footer(writes + "\n\nOptions (--set stage.key=value, --config FILE.json; [paper]: the paper's parameters):\n" +
              set.Describe(false) + "and " + std::to_string(set.LimitCount()) +
              " engineering limits and solver internals: cmx options");
}

Json DefaultPipelineParameters() {
  PipelineOptions defaults;
  OptionSet set;
  BindOptions(set, defaults);
  return set.ToJson();
}

void ResolvePipelineOptions(const PipelineArgs& args, PipelineOptions* options) {
  OptionSet set;
  BindOptions(set, *options);
  ResolveOptions(set, args.config);
  if (args.threads != -1) options->run.threads = args.threads;
  if (!args.frames.empty()) ParseFrames(args.frames, &options->run);
  set.Check();
}

}  // namespace cmx::app
