// cmx render RUN/ --seq SEQ/ --out FIG/: the paper's figures of a run (PNG), off-screen.
#include <iostream>

#include "app/command.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/run_folder.h"
#include "render/figures.h"

namespace cmx::app {

void AddRenderCommand(CLI::App& app) {
  struct Args {
    std::string run, seq, out;
    bool force = false;
    ConfigArgs config;
    RenderOptions render;
    SequenceInputOptions input;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("render", "paper-style figures of a run (tracking, segmentation, pose, overlay), PNG, off-screen");
  sub->add_option("RUN", args->run, "run folder (written by cmx run)")->required();
  sub->add_option("--seq", args->seq, "the run's sequence folder (default: sequence.folder in RUN/result.json)");
  sub->add_option("--out", args->out, "output folder for the figures (default: RUN/figures)");
  sub->add_flag("--force", args->force, "replace --out even when it is a non-empty folder that cmx did not write");
  AddConfigArgs(sub, &args->config);
  sub->footer("Options (--set render.KEY=VALUE):\n" + [] {
    OptionSet s;
    RenderOptions o;
    s.Add("render", &o);
    return s.Describe();
  }());
  sub->callback([args] {
    OptionSet options;
    options.Add("render", &args->render, "figures: views, sizes, colors");
    options.Add("input", &args->input, "intrinsics for sequences without camera.json");
    ResolveOptions(options, args->config);
    std::string seq = args->seq;
    if (seq.empty()) {
      const std::string result = args->run + "/" + run_file::kResult;
      if (!PathExists(result)) throw std::runtime_error(result + ": missing (and no --seq given)");
      const Json j = ReadJsonFile(result);
      if (!j.contains("sequence") || !j["sequence"].contains("folder") || !j["sequence"]["folder"].is_string())
        throw std::runtime_error(result + ": no sequence.folder; pass --seq SEQ/");
      seq = j["sequence"]["folder"].get<std::string>();
    }
    const std::string out = args->out.empty() ? args->run + "/figures" : args->out;
    const RenderRunResult r = RenderRun(args->run, seq, out, args->render, args->input.ToOpenOptions(), args->force);
    LogInfo("render: " + std::to_string(r.files.size()) + " files in " + out + " (" + std::to_string(r.seconds) + " s)");
  });
}

}  // namespace cmx::app
