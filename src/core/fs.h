#pragma once
// File-system helpers. Outputs are built in a staging folder and renamed into place at the end,
// so a failed or interrupted command never leaves an output that looks complete.
#include <string>

#include "core/options.h"

namespace cmx {

class StagedOutputDir {
 public:
  /// Creates `<final>.tmp-<pid>` next to `final` (parents are created).
  explicit StagedOutputDir(const std::string& final_dir);
  ~StagedOutputDir();  ///< removes the staging folder unless Commit() succeeded
  StagedOutputDir(const StagedOutputDir&) = delete;
  StagedOutputDir& operator=(const StagedOutputDir&) = delete;

  const std::string& path() const { return staging_; }
  std::string file(const std::string& name) const { return staging_ + "/" + name; }
  /// Replaces `final` (removing an older output there) by the staging folder.
  void Commit();

 private:
  std::string final_, staging_;
  bool committed_ = false;
};

/// Reads a whole JSON file; throws naming the file on missing or malformed content.
Json ReadJsonFile(const std::string& path);
/// Writes JSON (pretty, 2 spaces) via a temporary file + rename.
void WriteJsonFile(const std::string& path, const Json& json);
/// Writes text via a temporary file + rename.
void WriteTextFile(const std::string& path, const std::string& text);
std::string ReadTextFile(const std::string& path);
bool PathExists(const std::string& path);
bool IsDirectory(const std::string& path);

}  // namespace cmx
