// A writer of one small output folder through StagedOutputDir, built with CMX_FAULT_INJECTION
// for core_output_dir_test: `output_fault_helper OUT TAG [--force]` writes five files holding TAG
// and commits. CMX_FAULT_AT=<step> kills it at that step of the swap; CMX_TEST_HOLD_MS=N makes
// it wait N ms before the commit (to test the lock and the interrupt cleanup).
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>

#include "core/output_dir.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: output_fault_helper OUT TAG [--force]\n";
    return 2;
  }
  cmx::InstallInterruptCleanup();
  try {
    cmx::StagedOutputDir out(argv[1], {"test", {}, {}, argc > 3 && std::strcmp(argv[3], "--force") == 0});
    for (const char* name : {"a.txt", "b.txt", "c.txt", "d.txt", "e.txt"}) std::ofstream(out.file(name)) << argv[2] << "\n";
    std::cout << "staged\n" << std::flush;
    // A signal cuts a sleep short: hold until the time is really up, as a busy command would.
    if (const char* hold = std::getenv("CMX_TEST_HOLD_MS")) {
      const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(std::atoi(hold));
      while (std::chrono::steady_clock::now() < end) std::this_thread::sleep_until(end);
    }
    out.Commit();
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
