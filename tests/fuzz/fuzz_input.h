#pragma once
// Shared by the fuzz targets: cmx's readers take paths, so each input is written to a file in a
// per-process folder first. Every reader must either return or throw a std::exception; a crash,
// a sanitizer report, a hang or another exception type is a finding.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

namespace cmx::fuzz {

inline const std::string& Folder() {
  static const std::string dir = [] {
    const std::string d = std::filesystem::temp_directory_path().string() + "/cmx-fuzz-" + std::to_string(::getpid());
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

/// Writes the input to Folder()/name and returns the path.
inline std::string WriteInput(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = Folder() + "/" + name;
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

}  // namespace cmx::fuzz
