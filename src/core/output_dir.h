#pragma once
// Output folders that cannot destroy anything (docs/outputs.md). A command's output folder is
// checked before any work, built in a staging sibling, and swapped into place atomically:
// - it must not be, contain or lie inside one of the command's inputs, nor be or contain the
//   current folder (so never "." or "/");
// - an existing target must be an empty folder or an earlier output of the same kind (the marker
//   file `.cmx-output` says which); anything else needs `force`;
// - a lock file in the parent refuses a concurrent writer and names it;
// - staging folders left by killed processes are removed by the next writer into that path;
// - SIGINT/SIGTERM (with InstallInterruptCleanup) remove the staging folders and say so.
#include <string>
#include <vector>

namespace cmx {

/// What a command writes and what it reads, for the checks above.
struct OutputSpec {
  std::string kind;                 ///< "run", "sequence", "figures": written into the marker
  std::vector<std::string> inputs;  ///< files or folders the command reads
  /// Inputs the output may lie inside (cmx render's default RUN/figures); it still may not be
  /// or contain them.
  std::vector<std::string> hosts;
  bool force = false;  ///< replace an existing folder that is not an output of this kind
};

/// Name of the marker file in every output folder.
inline constexpr const char* kOutputMarker = ".cmx-output";

class StagedOutputDir {
 public:
  /// Validates `final_dir` against `spec`, takes the lock and creates `<final>.tmp-<pid>`.
  /// Throws std::runtime_error naming the folder and the problem; nothing is changed then.
  StagedOutputDir(const std::string& final_dir, const OutputSpec& spec);
  ~StagedOutputDir();  ///< removes the staging folder unless Commit() succeeded, releases the lock
  StagedOutputDir(const StagedOutputDir&) = delete;
  StagedOutputDir& operator=(const StagedOutputDir&) = delete;

  const std::string& path() const { return staging_; }
  const std::string& final_path() const { return final_; }
  std::string file(const std::string& name) const { return staging_ + "/" + name; }
  /// Swaps the staging folder into place (the older output, if any, is removed after the swap):
  /// a kill at any instant leaves either the old or the new output complete at `final`.
  void Commit();

 private:
  void RemoveCreatedParents() const;

  std::string final_, staging_, lock_file_, kind_;
  std::string parent_;       ///< absolute parent folder of `final_`
  std::string created_top_;  ///< the highest parent folder this writer created, if any
  int lock_fd_ = -1;
  bool force_ = false;
  bool committed_ = false;
  bool keep_staging_ = false;  ///< a finished output that could not be moved into place
};

/// Installs SIGINT/SIGTERM/SIGHUP handling for a command-line program: on a signal, one line
/// "interrupted" (", nothing written" when an output was being staged) on stderr, the staging
/// folders and locks of every live StagedOutputDir removed, exit 128 + signal. Idempotent.
void InstallInterruptCleanup();

}  // namespace cmx
