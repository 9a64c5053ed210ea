// cmx bench [SCENES...]: the standard scenes end to end (cmx run as a separate process, so peak
// memory is per run) on N threads, several repetitions; prints the median per-stage and total
// time, fps and peak memory with the machine's context, in Google Benchmark's JSON style.
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>

#include "app/command.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/threads.h"
#include "eval/sweep.h"

namespace cmx::app {

void AddBenchCommand(CLI::App& app) {
  struct Args {
    std::vector<std::string> scenes, synth_sets, run_sets;
    std::string out = "bench_out", cmx, json;
    int threads = 2, repetitions = 3;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("bench", "end-to-end runtime of the standard scenes (median of repetitions), Google Benchmark JSON");
  sub->add_option("SCENES", args->scenes, "scene files (default: scenes/drawer_open.json scenes/door_open.json scenes/pitcher_flip.json)")
      ->check(CLI::ExistingFile);
  sub->add_option("--threads", args->threads, "threads of each run")->capture_default_str()->check(CLI::PositiveNumber);
  sub->add_option("--repetitions", args->repetitions, "runs per scene")->capture_default_str()->check(CLI::PositiveNumber);
  sub->add_option("--out", args->out, "working folder (sequences and runs)")->capture_default_str();
  sub->add_option("--json", args->json, "also write the JSON here (default: OUT/bench.json)");
  sub->add_option("--synth-set", args->synth_sets, "extra --set for cmx synth (e.g. scene.image_scale=0.5)")->allow_extra_args(false);
  sub->add_option("--run-set", args->run_sets, "extra --set for cmx run")->allow_extra_args(false);
  sub->add_option("--cmx", args->cmx, "cmx binary (default: this one)");
  sub->callback([args] {
    if (args->scenes.empty()) {
      for (const char* s : {"scenes/drawer_open.json", "scenes/door_open.json", "scenes/pitcher_flip.json"}) {
        if (!PathExists(s)) throw std::runtime_error(std::string(s) + " not found: run cmx bench from the repository root or name the scene files");
        args->scenes.push_back(s);
      }
    }
    SweepOptions o;
    o.out_dir = args->out;
    CheckThreadCount("--threads", args->threads, 1);
    o.threads = args->threads;
    std::error_code ec;
    o.cmx = args->cmx.empty() ? std::filesystem::read_symlink("/proc/self/exe", ec).string() : args->cmx;
    if (o.cmx.empty()) o.cmx = "cmx";
    o.synth_sets = args->synth_sets;
    o.run_sets = args->run_sets;
    const std::vector<SweepCell> cells = PlanSweep(args->scenes, {}, o);
    std::vector<std::pair<std::string, std::vector<std::string>>> runs;
    Progress progress("bench", static_cast<int>(cells.size()) * args->repetitions);
    int done = 0;
    for (const SweepCell& c : cells) {
      const std::string log = c.dir + "/log.txt";
      if (!PathExists(c.seq_dir + "/groundtruth/interactions.json") && RunProcess(c.synth_cmd, log) != 0)
        throw std::runtime_error("bench: cmx synth failed for " + c.scene_file + " (see " + log + ")");
      std::vector<std::string> dirs;
      for (int r = 0; r < args->repetitions; ++r) {
        std::vector<std::string> cmd = c.run_cmd;
        const std::string run = c.dir + "/run_" + std::to_string(r + 1);
        for (size_t k = 0; k + 1 < cmd.size(); ++k)
          if (cmd[k] == "--out") cmd[k + 1] = run;
        if (RunProcess(cmd, log) != 0) throw std::runtime_error("bench: cmx run failed for " + c.scene_file + " (see " + log + ")");
        dirs.push_back(run);
        progress.Step(++done);
      }
      runs.emplace_back(c.scene, dirs);
    }
    progress.Finish();
    const Json j = SummarizeBenchRuns(runs, args->threads);
    const std::string path = args->json.empty() ? args->out + "/bench.json" : args->json;
    WriteJsonFile(path, j);
    std::cout << j.dump(2) << "\n";
    std::cerr << std::left << std::setw(36) << "benchmark" << std::right << std::setw(10) << "total s" << std::setw(8) << "fps" << std::setw(10)
              << "RSS MB" << "\n";
    for (const Json& b : j["benchmarks"])
      std::cerr << std::left << std::setw(36) << b["name"].get<std::string>() << std::right << std::fixed << std::setprecision(2) << std::setw(10)
                << b["real_time"].get<double>() << std::setw(8) << (b["fps"].is_number() ? b["fps"].get<double>() : 0.0) << std::setw(10)
                << (b["peak_rss_mb"].is_number() ? b["peak_rss_mb"].get<double>() : 0.0) << "\n";
    LogInfo("bench: wrote " + path);
  });
}

}  // namespace cmx::app
