// cmx report DIR... [--out reports/]: merges every metrics.json found under the folders into
// Markdown, CSV and JSON tables (same numbers, headed by the command and the commit) and PNG plots.
#include <iostream>
#include <memory>

#include "app/command.h"
#include "core/fs.h"
#include "core/log.h"
#include "eval/report.h"

namespace cmx::app {

void AddReportCommand(CLI::App& app) {
  struct Args {
    std::vector<std::string> dirs;
    std::string check;
    ConfigArgs config;
    ReportOptions report;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("report", "merge metrics.json files (found recursively) into tables and plots");
  sub->add_option("DIR", args->dirs, "folders holding RUN/metrics.json (searched recursively)")->required();
  sub->add_option("--out", args->report.out_dir, "output folder")->capture_default_str();
  sub->add_option("--name", args->report.name, "file stem of the tables")->capture_default_str();
  sub->add_option("--check", args->check, "regression thresholds (e.g. tests/regression_thresholds.json): exit 1 and print what regressed")
      ->check(CLI::ExistingFile);
  sub->add_flag("--no-plots", [args](int64_t) { args->report.plots = false; }, "tables only");
  sub->add_option("--objective", args->report.objective,
                  "a sweep: report columns the best cell is chosen on, in order (default targets_met,adds_mm,seg_iou)");
  AddConfigArgs(sub, &args->config);
  sub->callback([args] {
    OptionSet options;
    options.Add("report", &args->report, "tables and plots");
    ResolveOptions(options, args->config);
    if (args->report.command.empty()) {
      std::string cmd = "cmx report";
      for (const auto& d : args->dirs) cmd += " " + d;
      cmd += " --out " + args->report.out_dir;
      if (args->report.name != "report") cmd += " --name " + args->report.name;
      if (!args->report.plots) cmd += " --no-plots";
      if (!args->report.objective.empty()) cmd += " --objective " + args->report.objective;
      if (!args->check.empty()) cmd += " --check " + args->check;
      args->report.command = cmd;
    }
    args->report.defaults = DefaultPipelineParameters();
    const ReportResult r = WriteReport(args->dirs, args->report);
    std::cout << r.summary << std::flush;
    if (!args->check.empty()) {
      const Json reg = CheckRegression(args->dirs, ReadJsonFile(args->check), args->check);
      WriteJsonFile(args->report.out_dir + "/regression.json", reg);
      std::cout << "\n" << FormatRegression(reg);
      if (!reg["passed"].get<bool>())
        throw std::runtime_error("regression: " + std::to_string(reg["failed"].get<int>()) + " checks failed (" + args->report.out_dir + "/regression.json)");
    }
  });
}

}  // namespace cmx::app
