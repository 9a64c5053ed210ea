// cmx: one binary, a table of subcommands (README.md "The command"). The command is thin: it
// parses, calls the library, writes files. Errors print one clear line and exit non-zero.
#include <CLI/CLI.hpp>
#include <malloc.h>

#include <cstdio>
#include <exception>
#include <iostream>

#include "app/command.h"
#include "core/log.h"
#include "core/output_dir.h"
#include "core/threads.h"

int main(int argc, char** argv) {
  cmx::UsePassiveOpenMpWaitsFor(argc, argv);
  // Buffers freed and allocated again every frame (the active region's solver, the frames'
  // clouds) stay with the process instead of going back to the kernel and faulting in again.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  cmx::InstallInterruptCleanup();
  CLI::App app{"cmx: contact and motion extraction from RGBD manipulation videos"};
  app.require_subcommand(1);
  app.fallthrough();
  int verbosity = 0;
  bool quiet = false;
  app.add_flag("-v,--verbose", verbosity, "more log output on stderr");
  app.add_flag("-q,--quiet", quiet, "only warnings and errors on stderr");
  app.set_version_flag("--version", cmx::CmxVersion() + " (" + cmx::CmxGitCommit() + ")");

  app.add_subcommand("version", "print the version and the commit it was built from")->callback([] {
    std::cout << "cmx " << cmx::CmxVersion() << " (" << cmx::CmxGitCommit() << ")\n";
  });
  auto* help = app.add_subcommand("help", "list the subcommands");
  help->callback([&app] { std::cout << app.get_formatter()->make_help(&app, "cmx", CLI::AppFormatMode::Normal); });

  // The subcommand table: only what exists is listed.
  cmx::app::AddInfoCommand(app);
  cmx::app::AddDemoCommand(app);
  cmx::app::AddRunCommand(app);
  cmx::app::AddTrackCommand(app);
  cmx::app::AddOptionsCommand(app);
  cmx::app::AddEvalCommand(app);
  cmx::app::AddReportCommand(app);
  cmx::app::AddSynthCommand(app);
  cmx::app::AddRenderCommand(app);
  cmx::app::AddSweepCommand(app);
  cmx::app::AddBenchCommand(app);

  // CLI11 reads an unknown word as a stray positional; name it instead.
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    if (word.empty() || word[0] == '-') continue;
    bool known = false;
    for (const CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) known |= sub->check_name(word);
    if (!known) {
      std::cerr << "error: unknown subcommand \"" << word << "\" (see cmx help)\n";
      return 2;
    }
    break;
  }

  app.parse_complete_callback([&] {
    cmx::SetLogLevel(quiet ? cmx::LogLevel::kQuiet : verbosity > 0 ? cmx::LogLevel::kVerbose : cmx::LogLevel::kInfo);
  });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    cmx::LogError(e.what());
    return 1;
  }
  return 0;
}
