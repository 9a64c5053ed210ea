// cmx track SEQ/ --out RUN/: the non-rigid tracking alone (the frame-0 model and its
// trajectories, per-frame diagnostics) on any sequence of at least 2 frames, with the options,
// progress and atomic output of cmx run. RUN/ has no interaction and every label 0; cmx eval
// scores its tracking, cmx render draws it.
#include <memory>
#include <string>

#include "app/command.h"
#include "core/log.h"
#include "core/sequence.h"
#include "pipeline.h"

namespace cmx::app {

void AddTrackCommand(CLI::App& app) {
  struct Args {
    PipelineArgs pipeline;
    PipelineOptions options;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("track", "the non-rigid tracking alone: model, trajectories, diagnostics");
  AddPipelineArgs(sub, &args->pipeline,
                  "Writes RUN/result.json (analysis.status \"not run\"), model.ply, trajectories.npy and labels.npy\n"
                  "(all 0), as cmx run does (docs/formats.md); the stages after tracking do not run.");
  sub->callback([args] {
    const PipelineArgs& a = args->pipeline;
    ResolvePipelineOptions(a, &args->options);
    const RgbdSequenceReader seq(a.folder, args->options.input.ToOpenOptions());
    StagedOutputDir out(a.out, RunOutputSpec(a.folder, a.force));
    LogInfo("track: " + seq.folder() + " (" + std::to_string(seq.size()) + " frames) -> " + a.out);
    const FrameStore frames(seq, args->options.frames, 0);  // nothing after tracking: keep no frame
    const PipelineResult result = RunTracking(frames, args->options);
    WriteRunFolder(out, result, args->options);
    LogInfo("track: " + std::to_string(result.trajectories.frames) + " frames of " +
            std::to_string(result.trajectories.points) + " points in " + std::to_string(result.total_seconds) +
            " s; wrote " + a.out);
  });
}

}  // namespace cmx::app
