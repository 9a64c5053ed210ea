// cmx sweep --grid stage.key=v1,v2 ... SCENES...: one RUN per grid cell (synth + run + eval as
// separate cmx processes), then a report with the best cell per metric. --emit-jobs FILE writes
// the same cells as self-contained shell lines for GNU parallel or a Slurm array
// (scripts/sweep.sbatch) instead of running them.
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>

#include "app/command.h"
#include "core/fs.h"
#include "core/log.h"
#include "eval/report.h"
#include "eval/sweep.h"
#include "eval/sweep_decision.h"

namespace cmx::app {

namespace {
std::string SelfBinary() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("cmx") : p.string();
}
}  // namespace

void AddSweepCommand(CLI::App& app) {
  struct Args {
    std::vector<std::string> scenes, grid, synth_sets, run_sets;
    std::string seeds, noise, emit_jobs, cmx, objective;
    bool drop_sequences = false;
    SweepOptions options;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("sweep", "run a parameter grid over scenes: one RUN per cell, then a report with the best cell per metric");
  sub->add_option("SCENES", args->scenes, "scene files (scenes/*.json)")->required()->check(CLI::ExistingFile);
  sub->add_option("--grid", args->grid, "an axis: stage.key=v1,v2,... (repeatable; scene.* keys edit the scene)")->allow_extra_args(false);
  sub->add_option("--seeds", args->seeds, "shorthand for --grid scene.seed=...");
  sub->add_option("--noise", args->noise, "shorthand for --grid scene.noise=... (none,kinect)");
  sub->add_option("--out", args->options.out_dir, "output folder: OUT/<scene>/<cell>/run")->capture_default_str();
  sub->add_option("--threads", args->options.threads, "threads of each synth and run")->capture_default_str();
  sub->add_option("--synth-set", args->synth_sets, "extra --set for every cmx synth (e.g. scene.image_scale=0.25)")->allow_extra_args(false);
  sub->add_option("--run-set", args->run_sets, "extra --set for every cmx run")->allow_extra_args(false);
  sub->add_option("--emit-jobs", args->emit_jobs, "write one self-contained command line per cell to this file instead of running");
  sub->add_flag("--drop-sequences", args->drop_sequences, "delete each synthesized SEQ once its cells are scored");
  sub->add_option("--cmx", args->cmx, "cmx binary used in the commands (default: this one)");
  sub->add_flag("--force", args->options.force, "redo cells whose RUN/metrics.json exists (by default they are skipped)");
  sub->add_option("--objective", args->objective,
                  "report columns the best cell is chosen on, in order (default targets_met,adds_mm,seg_iou)");
  sub->footer(
      "Examples:\n"
      "  cmx sweep --grid nonrigid.stiffness_weight=50,100,200,400 --grid nonrigid.huber_delta=1e-5,1e-4,1e-3 scenes/*.json\n"
      "  cmx sweep --grid nonrigid.stiffness_weight=100,200 --seeds 1,2,3 scenes/drawer_open.json --emit-jobs jobs.txt\n"
      "  parallel --jobs 2 < jobs.txt            # or: sbatch --array=1-$(wc -l < jobs.txt) scripts/sweep.sbatch jobs.txt\n"
      "  cmx report sweep/ --out reports/sweep");
  sub->callback([args] {
    std::vector<SweepAxis> axes;
    for (const auto& g : args->grid) axes.push_back(ParseGridArgument(g));
    if (!args->seeds.empty()) axes.push_back(ParseGridArgument("scene.seed=" + args->seeds));
    if (!args->noise.empty()) axes.push_back(ParseGridArgument("scene.noise=" + args->noise));
    SweepOptions& o = args->options;
    if (!args->objective.empty()) ParseObjective(args->objective);  // a bad objective fails before any work
    // Absolute paths, so that emitted jobs run from any folder and on any host sharing it.
    const std::string out_given = o.out_dir;
    o.out_dir = std::filesystem::absolute(o.out_dir).lexically_normal().string();
    std::vector<std::string> scenes;
    for (const auto& s : args->scenes) scenes.push_back(std::filesystem::absolute(s).lexically_normal().string());
    o.cmx = args->cmx.empty() ? SelfBinary() : args->cmx;
    if (o.cmx.find('/') != std::string::npos) o.cmx = std::filesystem::absolute(o.cmx).lexically_normal().string();
    o.synth_sets = args->synth_sets;
    o.run_sets = args->run_sets;
    o.keep_sequences = !args->drop_sequences;
    const std::vector<SweepCell> cells = PlanSweep(scenes, axes, o);

    if (!args->emit_jobs.empty()) {
      const int n = WriteJobsFile(args->emit_jobs, cells, o);
      std::cout << "wrote " << n << " jobs to " << args->emit_jobs << "\n"
                << "  local:  parallel --jobs 2 < " << args->emit_jobs << "\n"
                << "  hosts:  parallel --sshloginfile HOSTS --jobs 1 < " << args->emit_jobs << "\n"
                << "  Slurm:  sbatch --array=1-" << n << " scripts/sweep.sbatch " << args->emit_jobs << "\n"
                << "then:     cmx report " << out_given << " --out " << out_given << "/report\n";
      return;
    }

    std::map<std::string, int> uses;  // seq_key -> cells still to run on it
    for (const auto& c : cells) ++uses[c.seq_key];
    std::map<std::string, bool> seq_ok;
    int failed = 0, skipped = 0;
    Progress progress("sweep", static_cast<int>(cells.size()));
    for (size_t i = 0; i < cells.size(); ++i) {
      const SweepCell& c = cells[i];
      const std::string log = c.dir + "/log.txt";
      if (!o.force && CellScored(c)) {  // finished by an earlier sweep or job: kept
        ++skipped;
        if (--uses[c.seq_key] == 0 && !o.keep_sequences) std::filesystem::remove_all(c.seq_dir);
        progress.Step(static_cast<int>(i + 1));
        continue;
      }
      std::filesystem::create_directories(c.dir);
      if (!seq_ok.count(c.seq_key)) {
        // A complete sequence (groundtruth written last) is reused: reruns skip synthesis.
        const bool have = PathExists(c.seq_dir + "/groundtruth/interactions.json");
        seq_ok[c.seq_key] = have || RunProcess(c.synth_cmd, log) == 0;
        if (!seq_ok[c.seq_key]) LogError("sweep: synth failed for " + c.dir + " (see " + log + ")");
      }
      bool ok = seq_ok[c.seq_key] && RunProcess(c.run_cmd, log) == 0 && RunProcess(c.eval_cmd, log) == 0;
      if (!ok) {
        ++failed;
        LogError("sweep: cell " + c.scene + "/" + c.name + " failed (see " + log + ")");
      }
      if (--uses[c.seq_key] == 0 && !o.keep_sequences) std::filesystem::remove_all(c.seq_dir);
      progress.Step(static_cast<int>(i + 1));
    }
    progress.Finish();
    LogInfo("sweep: " + std::to_string(cells.size() - skipped) + " cells run, " + std::to_string(skipped) +
            " already scored" + (skipped ? " (--force redoes them)" : ""));
    std::string cmd = "cmx sweep";
    for (const auto& g : args->grid) cmd += " --grid " + g;
    if (!args->seeds.empty()) cmd += " --seeds " + args->seeds;
    if (!args->noise.empty()) cmd += " --noise " + args->noise;
    for (const auto& s : args->synth_sets) cmd += " --synth-set " + s;
    for (const auto& s : args->run_sets) cmd += " --run-set " + s;
    for (const auto& s : args->scenes) cmd += " " + s;
    cmd += " --out " + out_given;
    if (!args->objective.empty()) cmd += " --objective " + args->objective;
    ReportOptions ro;
    ro.out_dir = o.out_dir + "/report";
    ro.command = cmd;
    ro.objective = args->objective;
    ro.defaults = DefaultPipelineParameters();
    if (failed < static_cast<int>(cells.size())) {
      const ReportResult r = WriteReport({o.out_dir}, ro);
      std::cout << r.summary;
      LogInfo("sweep: " + std::to_string(cells.size() - failed) + " of " + std::to_string(cells.size()) + " cells scored; report in " +
              out_given + "/report");
    }
    if (failed) throw std::runtime_error("sweep: " + std::to_string(failed) + " of " + std::to_string(cells.size()) + " cells failed");
  });
}

}  // namespace cmx::app
