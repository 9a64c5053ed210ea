// cmx synth SCENE.json --out SEQ/: ray-casts a scene file into a TUM RGBD sequence plus ground
// truth (synth/synth.h). `--set scene.<field>=value` overrides a field of the scene file (nested
// fields with dots: scene.camera.position=0,-1,1.2; scene.image_scale=0.25 for a reduced
// resolution with scaled intrinsics); other --set / --config keys are the "synth" stage options.
#include <iostream>
#include <memory>

#include "app/command.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/threads.h"
#include "synth/synth.h"

namespace cmx::app {

void AddSynthCommand(CLI::App& app) {
  struct Args {
    std::string scene_file, out;
    int threads = -1;  // -1: not given
    bool force = false;
    ConfigArgs config;
    synth::SynthOptions options;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("synth", "ray-cast a scene file (scenes/*.json) into an RGBD sequence with ground truth");
  sub->add_option("SCENE", args->scene_file, "scene file (JSON, see scenes/README.md)")->required()->check(CLI::ExistingFile);
  sub->add_option("--out", args->out, "output sequence folder (an earlier cmx sequence there is replaced atomically)")->required();
  sub->add_option("--threads", args->threads, "rendering threads, in [0, hardware threads] (0 = all cores; default: synth.threads)");
  sub->add_flag("--force", args->force, "replace --out even when it is a non-empty folder that cmx did not write");
  AddConfigArgs(sub, &args->config);
  sub->footer("Scene fields can be overridden with --set scene.<field>=<value>, e.g.\n"
              "  --set scene.seed=3 --set scene.noise=kinect --set scene.frames=40 --set scene.image_scale=0.25");
  sub->callback([args] {
    // Split the --set list: scene.* edits the scene JSON, the rest are stage options.
    ConfigArgs stage_args = args->config;
    stage_args.sets.clear();
    Json scene = synth::LoadSceneFile(args->scene_file);
    for (const std::string& s : args->config.sets) {
      if (s.rfind("scene.", 0) == 0)
        synth::ApplySceneOverride(scene, s.substr(6));
      else
        stage_args.sets.push_back(s);
    }
    OptionSet options;
    options.Add("synth", &args->options, "the generator (the scene is its own file)");
    ResolveOptions(options, stage_args);
    if (args->threads != -1) {
      CheckThreadCount("--threads", args->threads, 0);
      args->options.threads = args->threads;
    }
    const int threads = ResolveThreadCount(args->options.threads);
    const synth::SynthSummary s = synth::SynthesizeScene(scene, args->out, threads, args->scene_file, args->options, args->force);
    std::string contacts;
    for (const auto& c : s.contacts) contacts += " [" + std::to_string(c.first) + ", " + std::to_string(c.second) + "]";
    LogInfo("synth: " + std::to_string(s.frames) + " frames in " + std::to_string(s.seconds) + " s -> " + args->out +
            " (contact frames" + (contacts.empty() ? std::string(" none") : contacts) + ")");
  });
}

}  // namespace cmx::app
