#include "app/command.h"

namespace cmx::app {

void AddConfigArgs(CLI::App* sub, ConfigArgs* args) {
  sub->add_option("--config", args->config_file, "JSON file of options {\"stage\": {\"key\": value}}")->check(CLI::ExistingFile);
  sub->add_option("--set", args->sets, "override one option: stage.key=value (repeatable)")->take_all();
}

void ResolveOptions(OptionSet& options, const ConfigArgs& args) {
  if (!args.config_file.empty()) options.ApplyFile(args.config_file);
  for (const std::string& s : args.sets) options.Set(s);
  options.Check();
}

}  // namespace cmx::app
