// cmx options: every option key of `cmx run` / `cmx track` by stage, with its value, its role
// ([paper] / [limit]) and its unit; --json prints them as a config file that --config reads.
#include <iostream>

#include "app/command.h"
#include "pipeline.h"

namespace cmx::app {

void AddOptionsCommand(CLI::App& app) {
  struct Args {
    bool json = false;
    ConfigArgs config;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("options", "list every option of cmx run and cmx track, grouped by stage");
  sub->add_flag("--json", args->json, "print the effective options as JSON (a file for --config)");
  AddConfigArgs(sub, &args->config);
  sub->footer("With --config and --set, the values shown are the effective ones.");
  sub->callback([args] {
    PipelineOptions options;
    OptionSet set;
    BindOptions(set, options);
    ResolveOptions(set, args->config);
    if (args->json) {
      std::cout << set.ToJson().dump(2) << "\n";
      return;
    }
    std::cout << "Options of cmx run and cmx track (--set stage.key=value, --config FILE.json).\n"
              << "[paper]: a parameter of the paper's method; [limit]: an engineering limit or solver internal\n"
              << "(only here, not in cmx run --help); unmarked: a setting to tune. " << set.KeyCount() << " keys, "
              << set.LimitCount() << " of them limits.\n\n"
              << set.Describe(true);
  });
}

}  // namespace cmx::app
