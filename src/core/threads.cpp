#include "core/threads.h"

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

}  // namespace cmx
