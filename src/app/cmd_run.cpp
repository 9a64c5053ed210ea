// cmx run SEQ/ --out RUN/: the pipeline of the paper on any TUM-layout RGBD sequence. Never
// reads ground truth. RUN/ is built in a staging folder and renamed at the end; when a stage
// after the tracking fails, RUN/ still gets the tracking (result.json says what failed).
#include <memory>
#include <stdexcept>
#include <string>

#include "app/command.h"
#include "core/log.h"
#include "core/sequence.h"
#include "pipeline.h"

namespace cmx::app {

void AddRunCommand(CLI::App& app) {
  struct Args {
    PipelineArgs pipeline;
    PipelineOptions options;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("run", "run the pipeline on an RGBD sequence: tracking, actor, contact, object poses");
  AddPipelineArgs(sub, &args->pipeline,
                  "Writes RUN/result.json, model.ply, trajectories.npy, labels.npy and, per interaction K, contact_K.txt,\n"
                  "object_K_poses.txt, object_K_cluster.npy and the robot files (docs/formats.md). When a stage after\n"
                  "the tracking fails, RUN/ holds the tracking and result.json names the stage (exit code 1).");
  sub->callback([args] {
    const PipelineArgs& a = args->pipeline;
    ResolvePipelineOptions(a, &args->options);
    const RgbdSequenceReader seq(a.folder, args->options.input.ToOpenOptions());
    // The output is checked (and locked) before the work, not after it.
    StagedOutputDir out(a.out, RunOutputSpec(a.folder, a.force));
    LogInfo("run: " + seq.folder() + " (" + std::to_string(seq.size()) + " frames) -> " + a.out);
    // Read once, for tracking and analysis.
    const FrameStore frames(seq, args->options.frames, static_cast<size_t>(args->options.run.frame_memory_mb) << 20);
    PipelineResult result = RunTracking(frames, args->options);
    try {
      RunAnalysis(frames, args->options, &result);
    } catch (const std::exception& e) {
      WriteRunFolder(out, result, args->options);  // finished work is never lost
      throw std::runtime_error("the " + result.failed_stage + " stage failed: " + e.what() + "; the tracking is in " + a.out);
    }
    WriteRunFolder(out, result, args->options);
    const InteractionAnalysis& an = result.analysis;
    if (!an.no_actor.empty()) {
      LogInfo("run: no actor found, so no interaction (a valid result); wrote " + a.out);
    } else if (an.interactions.empty()) {
      LogInfo("run: no interaction found (a valid result); wrote " + a.out);
    } else {
      for (size_t k = 0; k < an.interactions.size(); ++k) {
        const ContactInterval& ci = an.contact.interactions[an.interactions[k]];
        LogInfo("interaction " + std::to_string(k + 1) + ": frames " + std::to_string(result.first_frame + ci.onset) +
                ".." + std::to_string(result.first_frame + ci.offset) + ", object segment " +
                std::to_string(an.objects[k].segment.size()) + " points");
      }
      LogInfo("run: " + std::to_string(an.interactions.size()) + " interaction(s) in " +
              std::to_string(result.total_seconds) + " s; wrote " + a.out);
    }
  });
}

}  // namespace cmx::app
