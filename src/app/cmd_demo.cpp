// cmx demo: the main job on the built-in default scene, no input needed: synthesize the scene
// (with ground truth), run the pipeline on it, score the run, render its figures, and print a
// metrics table with the paths of everything written.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include "app/command.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/threads.h"
#include "eval/evaluate.h"
#include "eval/report.h"
#include "pipeline.h"
#include "render/figures.h"
#include "synth/synth.h"

#ifndef CMX_SOURCE_DIR
#define CMX_SOURCE_DIR "."
#endif

namespace cmx::app {

void AddDemoCommand(CLI::App& app) {
  struct Args {
    std::string scene = std::string(CMX_SOURCE_DIR) + "/scenes/drawer_open.json";
    std::string out = "out/demo";
    int threads = 0;
    bool render = true;
    ConfigArgs config;
    PipelineOptions options;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("demo", "synthesize the default scene, run the pipeline, score it, render it");
  sub->add_option("--scene", args->scene, "scene file (default: scenes/drawer_open.json)")->capture_default_str();
  sub->add_option("--out", args->out, "output folder (seq/, run/, figures/, report/ inside)")->capture_default_str();
  sub->add_option("--threads", args->threads, "threads for every stage, in [0, hardware threads] (0 = all cores)")->capture_default_str();
  sub->add_flag("!--no-render", args->render, "skip the figures");
  AddConfigArgs(sub, &args->config);
  sub->footer("--set scene.<field>=value edits the scene (as in `cmx synth`); other --set keys are pipeline options.");
  sub->callback([args] {
    // Scene overrides go to the generator, everything else to the pipeline.
    ConfigArgs pipeline_config = args->config;
    pipeline_config.sets.clear();
    std::vector<std::string> scene_sets;
    for (const std::string& s : args->config.sets) {
      if (s.rfind("scene.", 0) == 0) scene_sets.push_back(s.substr(6));
      else pipeline_config.sets.push_back(s);
    }
    OptionSet set;
    BindOptions(set, args->options);
    ResolveOptions(set, pipeline_config);
    CheckThreadCount("--threads", args->threads, 0);
    args->options.run.threads = args->threads;

    const std::string seq = args->out + "/seq", run = args->out + "/run", figures = args->out + "/figures",
                      report = args->out + "/report";
    Stopwatch total;
    LogInfo("demo 1/5: synthesizing " + args->scene + " -> " + seq);
    const synth::SynthSummary s = synth::SynthesizeSceneFile(args->scene, seq, ResolveThreadCount(args->threads), scene_sets);

    LogInfo("demo 2/5: running the pipeline -> " + run);
    const RgbdSequenceReader reader(seq, args->options.input.ToOpenOptions());
    const PipelineResult result = RunPipeline(reader, args->options);
    WriteRunFolder(run, result, args->options);

    LogInfo("demo 3/5: scoring the run against the ground truth -> " + run + "/metrics.json");
    const EvaluationResult evaluation = EvaluateRunDetailed(seq, run);
    WriteEvaluation(run, evaluation);

    std::vector<std::string> figure_files;
    if (args->render) {
      LogInfo("demo 4/5: rendering figures -> " + figures);
      const RenderRunResult r = RenderRun(run, seq, figures);
      figure_files = r.files;  // RenderRun logs its own notes (what it skipped and why)
    } else {
      LogInfo("demo 4/5: figures skipped (--no-render)");
    }

    LogInfo("demo 5/5: report -> " + report);
    ReportOptions report_options;
    report_options.out_dir = report;
    WriteReport({run}, report_options);

    std::cout << "\ncmx demo: " << args->scene << " (" << s.frames << " frames), " << total.seconds() << " s in total\n\n"
              << FormatMetricsTable(evaluation.metrics) << "\n"
              << "sequence + ground truth  " << seq << "/\n"
              << "pipeline output          " << run << "/ (result.json, model.ply, trajectories.npy, contact_K.txt, object_K_poses.txt)\n"
              << "metrics                  " << run << "/metrics.json\n"
              << "report (tables, plots)   " << report << "/\n";
    if (!figure_files.empty()) std::cout << "figures                  " << figures << "/ (" << figure_files.size() << " files)\n";
    // Where these numbers stand in the committed tables: a standard scene with every default is a row of them.
    const std::string stem = std::filesystem::path(args->scene).stem().string();
    const bool standard = stem == "drawer_open" || stem == "door_open" || stem == "pitcher_flip";
    if (standard && args->config.sets.empty() && args->config.config_file.empty())
      std::cout << "\nThese are the row " << stem << " / none / seed 1 of reports/standard.md (640x480, default options;\n"
                << "run times there were measured on another machine).\n";
    else
      std::cout << "\nWith this scene or these settings the run is not a row of reports/standard.md (its rows: the\n"
                << "three standard scenes at 640x480 with default options).\n";
  });
}

}  // namespace cmx::app
