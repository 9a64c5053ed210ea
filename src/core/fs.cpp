#include "core/fs.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace fs = std::filesystem;

namespace cmx {

StagedOutputDir::StagedOutputDir(const std::string& final_dir) : final_(final_dir) {
  std::string base = final_dir;
  while (base.size() > 1 && base.back() == '/') base.pop_back();
  final_ = base;
  staging_ = base + ".tmp-" + std::to_string(::getpid());
  std::error_code ec;
  fs::remove_all(staging_, ec);
  fs::create_directories(staging_, ec);
  if (ec) throw std::runtime_error(staging_ + ": cannot create output folder: " + ec.message());
}

StagedOutputDir::~StagedOutputDir() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(staging_, ec);
  }
}

void StagedOutputDir::Commit() {
  std::error_code ec;
  if (fs::exists(final_)) {
    fs::remove_all(final_, ec);
    if (ec) throw std::runtime_error(final_ + ": cannot replace the existing output: " + ec.message());
  }
  fs::rename(staging_, final_, ec);
  if (ec) throw std::runtime_error(final_ + ": cannot move the finished output into place: " + ec.message());
  committed_ = true;
}

Json ReadJsonFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open (missing or unreadable)");
  try {
    return Json::parse(in);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": malformed JSON: " + e.what());
  }
}

void WriteTextFile(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw std::runtime_error(path + ": cannot write");
    out << text;
    if (!out.flush()) throw std::runtime_error(path + ": write failed");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error(path + ": cannot move into place");
  }
}

void WriteJsonFile(const std::string& path, const Json& json) { WriteTextFile(path, json.dump(2) + "\n"); }

std::string ReadTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open (missing or unreadable)");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

bool PathExists(const std::string& path) { return fs::exists(path); }
bool IsDirectory(const std::string& path) { return fs::is_directory(path); }

}  // namespace cmx
