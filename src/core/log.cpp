#include "core/log.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <fstream>
#include <mutex>

#ifndef CMX_VERSION
#define CMX_VERSION "0.0.0"
#endif
#include "cmx_commit.h"  // generated at build time: CMX_GIT_COMMIT

namespace cmx {
namespace {
std::atomic<int> g_level{static_cast<int>(LogLevel::kInfo)};
std::mutex g_mutex;
void Print(const char* prefix, const std::string& message) {
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fprintf(stderr, "%s%s\n", prefix, message.c_str());
}
}  // namespace

void SetLogLevel(LogLevel level) { g_level = static_cast<int>(level); }
LogLevel GetLogLevel() { return static_cast<LogLevel>(g_level.load()); }
void LogInfo(const std::string& m) {
  if (g_level >= static_cast<int>(LogLevel::kInfo)) Print("", m);
}
void LogVerbose(const std::string& m) {
  if (g_level >= static_cast<int>(LogLevel::kVerbose)) Print("", m);
}
void LogWarning(const std::string& m) { Print("warning: ", m); }
void LogError(const std::string& m) { Print("error: ", m); }

Progress::Progress(std::string stage, int total)
    : stage_(std::move(stage)), total_(total), tty_(::isatty(2) != 0), start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

Progress::~Progress() { Finish(); }

double Progress::elapsed_s() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(); }

void Progress::Step(int done) {
  done_ = done;
  if (!tty_ || GetLogLevel() == LogLevel::kQuiet) return;
  const auto now = std::chrono::steady_clock::now();
  if (done < total_ && now - last_print_ < std::chrono::milliseconds(200)) return;
  last_print_ = now;
  const double t = elapsed_s();
  const double rate = t > 0 ? done / t : 0;
  const double eta = rate > 0 ? (total_ - done) / rate : 0;
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fprintf(stderr, "\r%s: %d/%d frames, %.1f frames/s, ETA %.0f s   ", stage_.c_str(), done, total_, rate, eta);
  std::fflush(stderr);
}

void Progress::Finish() {
  if (finished_) return;
  finished_ = true;
  if (GetLogLevel() == LogLevel::kQuiet) return;
  const double t = elapsed_s();
  std::lock_guard<std::mutex> lock(g_mutex);
  if (tty_) std::fprintf(stderr, "\r");
  std::fprintf(stderr, "%s: %d/%d frames in %.2f s (%.1f frames/s)%s\n", stage_.c_str(), done_, total_, t,
               t > 0 ? done_ / t : 0.0, tty_ ? "          " : "");
}

double PeakRssMb() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
}

std::string CmxVersion() { return CMX_VERSION; }
std::string CmxGitCommit() { return CMX_GIT_COMMIT; }

}  // namespace cmx
