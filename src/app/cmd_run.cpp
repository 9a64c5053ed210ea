// cmx run SEQ/ --out RUN/: the pipeline of the paper on any TUM-layout RGBD sequence. Never
// reads ground truth. RUN/ is built in a staging folder and renamed at the end.
#include <iostream>
#include <memory>
#include <stdexcept>

#include "app/command.h"
#include "core/log.h"
#include "core/sequence.h"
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

void AddRunCommand(CLI::App& app) {
  struct Args {
    std::string folder, out, frames;
    int threads = -1;  // -1: not given
    bool force = false;
    ConfigArgs config;
    PipelineOptions options;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("run", "run the pipeline on an RGBD sequence: tracking, actor, contact, object poses");
  sub->add_option("SEQ", args->folder, "sequence folder (TUM layout)")->required();
  sub->add_option("--out", args->out, "output folder RUN/ (an earlier cmx run there is replaced atomically)")->required();
  sub->add_option("--threads", args->threads, "OpenMP threads, in [0, hardware threads] (0 = all cores; default: run.threads)");
  sub->add_flag("--force", args->force, "replace --out even when it is a non-empty folder that cmx did not write");
  sub->add_option("--frames", args->frames, "frame range A:B (B exclusive; A: to the end)");
  AddConfigArgs(sub, &args->config);
  {
    // The footer lists every key with its default (docs/pipeline.md explains the stages).
    PipelineOptions defaults;
    OptionSet set;
    BindOptions(set, defaults);
    sub->footer("Writes RUN/result.json, model.ply, trajectories.npy, labels.npy and, per interaction K, contact_K.txt,\n"
                "object_K_poses.txt, object_K_cluster.npy and the robot files (docs/formats.md).\n\n"
                "Options (--set stage.key=value, --config FILE.json):\n" + set.Describe());
  }
  sub->callback([args] {
    OptionSet set;
    BindOptions(set, args->options);
    ResolveOptions(set, args->config);
    if (args->threads != -1) args->options.run.threads = args->threads;
    if (!args->frames.empty()) ParseFrames(args->frames, &args->options.run);
    set.Check();
    const RgbdSequenceReader seq(args->folder, args->options.input.ToOpenOptions());
    // The output is checked (and locked) before the work, not after it.
    StagedOutputDir out(args->out, RunOutputSpec(args->folder, args->force));
    LogInfo("run: " + seq.folder() + " (" + std::to_string(seq.size()) + " frames) -> " + args->out);
    const PipelineResult result = RunPipeline(seq, args->options);
    WriteRunFolder(out, result, args->options);
    const auto& a = result.analysis;
    if (a.interactions.empty()) {
      LogInfo("run: no interaction found (a valid result); wrote " + args->out);
    } else {
      for (size_t k = 0; k < a.interactions.size(); ++k) {
        const ContactInterval& ci = a.contact.interactions[a.interactions[k]];
        LogInfo("interaction " + std::to_string(k + 1) + ": frames " + std::to_string(result.first_frame + ci.onset) +
                ".." + std::to_string(result.first_frame + ci.offset) + ", object segment " +
                std::to_string(a.objects[k].segment.size()) + " points");
      }
      LogInfo("run: " + std::to_string(a.interactions.size()) + " interaction(s) in " +
              std::to_string(result.total_seconds) + " s; wrote " + args->out);
    }
  });
}

}  // namespace cmx::app
