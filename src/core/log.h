#pragma once
// Logging to stderr with levels, and progress for long work: a live line (frames done,
// frames/s, ETA) when stderr is a terminal, one summary line per stage otherwise.
#include <chrono>
#include <sstream>
#include <string>

namespace cmx {

enum class LogLevel { kQuiet = 0, kInfo = 1, kVerbose = 2 };
void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();

void LogInfo(const std::string& message);     ///< shown unless -q
void LogVerbose(const std::string& message);  ///< shown with -v
void LogWarning(const std::string& message);  ///< always shown
void LogError(const std::string& message);    ///< always shown

class Progress {
 public:
  Progress(std::string stage, int total);
  ~Progress();  ///< calls Finish() if not done
  void Step(int done);  ///< `done` units out of total are complete
  void Finish();
  double elapsed_s() const;

 private:
  std::string stage_;
  int total_, done_ = 0;
  bool tty_, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_print_;
};

/// Wall-clock stopwatch.
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  void reset() { start_ = std::chrono::steady_clock::now(); }

 private:
  std::chrono::steady_clock::time_point start_;
};

/// Peak resident set size of this process [MB] (VmHWM).
double PeakRssMb();

/// Version and commit this binary was built from.
std::string CmxVersion();
std::string CmxGitCommit();

}  // namespace cmx
