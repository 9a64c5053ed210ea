#include "core/threads.h"

#include <unistd.h>

#include <cstdlib>
#include <stdexcept>
#include <string>
#include <thread>

namespace cmx {

int HardwareThreads() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

void CheckThreadCount(const char* key, int threads, int lo) {
  const int hi = HardwareThreads();
  if (threads < lo || threads > hi)
    throw std::invalid_argument(std::string(key) + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                                "] (" + (lo == 0 ? "0 = all cores, " : "") + "this machine has " + std::to_string(hi) +
                                " hardware threads; got " + std::to_string(threads) + ")");
}

int ResolveThreadCount(int threads) { return threads == 0 ? HardwareThreads() : threads; }

void UsePassiveOpenMpWaits(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") != nullptr) return;
  ::setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
  ::execv("/proc/self/exe", argv);
  // execv failed (no /proc): carry on with OpenMP's default policy.
}

void UsePassiveOpenMpWaitsFor(int argc, char** argv) {
  bool computes = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help" || a == "--version") return;
    if (!computes && !a.empty() && a[0] != '-') {
      if (a == "version" || a == "help" || a == "info" || a == "report") return;
      computes = true;
    }
  }
  if (computes) UsePassiveOpenMpWaits(argv);
}

}  // namespace cmx
