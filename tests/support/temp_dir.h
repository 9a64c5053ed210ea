#pragma once
// A fresh temporary folder per test, removed afterwards.
#include <unistd.h>

#include <filesystem>
#include <string>

namespace cmx::testing {

class TempDir {
 public:
  TempDir() {
    char pattern[] = "/tmp/cmx-test-XXXXXX";
    path_ = ::mkdtemp(pattern);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

}  // namespace cmx::testing
