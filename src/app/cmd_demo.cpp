// cmx demo: the main job on the built-in default scene. Grows with the stages that exist.
#include <iostream>

#include "app/command.h"

namespace cmx::app {

void AddDemoCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("demo", "synthesize the default scene, run the pipeline, score it");
  sub->callback([] {
    std::cout << "cmx demo: the generator, pipeline and scoring are not built yet; nothing to run.\n";
  });
}

}  // namespace cmx::app
