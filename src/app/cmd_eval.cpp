// cmx eval SEQ/ RUN/: scores a run against the sequence's ground truth, writes RUN/metrics.json
// (and RUN/metrics_frames.json, the per-frame series for plots) and prints a short table. A folder
// without result.json holding another tool's results (poses.json, tracks.json, contacts.json) is
// scored for what it holds (eval/external.h).
#include <iostream>
#include <memory>

#include "app/command.h"
#include "core/log.h"
#include "core/fs.h"
#include "eval/evaluate.h"
#include "eval/external.h"

namespace cmx::app {

void AddEvalCommand(CLI::App& app) {
  struct Args {
    std::string seq, run;
    ConfigArgs config;
    EvalOptions eval;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("eval", "score a run against the sequence's ground truth: writes RUN/metrics.json");
  sub->add_option("SEQ", args->seq, "sequence folder with groundtruth/ (made by cmx synth)")->required()->check(CLI::ExistingDirectory);
  sub->add_option("RUN", args->run, "run folder (made by cmx run), or another tool's results (docs/formats.md)")->required()->check(CLI::ExistingDirectory);
  AddConfigArgs(sub, &args->config);
  sub->footer("Options (--set eval.KEY=VALUE):\n" + [] {
    OptionSet o;
    EvalOptions e;
    o.Add("eval", &e, "scoring");
    return o.Describe();
  }());
  sub->callback([args] {
    OptionSet options;
    options.Add("eval", &args->eval, "scoring");
    ResolveOptions(options, args->config);
    Stopwatch watch;
    if (!PathExists(args->run + "/result.json") && HasExternalResults(args->run)) {
      const Json m = EvaluateExternal(args->seq, args->run, args->eval);
      WriteJsonFile(args->run + "/metrics.json", m);
      std::cout << FormatExternalMetrics(m) << std::flush;
      LogInfo("wrote " + args->run + "/metrics.json (another tool's results)");
      return;
    }
    const EvaluationResult r = EvaluateRunDetailed(args->seq, args->run, args->eval);
    WriteEvaluation(args->run, r);
    std::cout << FormatMetricsTable(r.metrics) << std::flush;
    LogInfo("wrote " + args->run + "/metrics.json and metrics_frames.json (" + std::to_string(watch.seconds()).substr(0, 4) + " s)");
  });
}

}  // namespace cmx::app
