#include "core/fs.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <vector>
#include <sstream>
#include <stdexcept>

namespace fs = std::filesystem;

namespace cmx {

void RequireRegularFile(const std::string& path) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) throw std::runtime_error(path + ": file is missing");
  if (!fs::is_regular_file(st))
    throw std::runtime_error(path + ": not a regular file (" +
                             std::string(fs::is_directory(st) ? "a folder" : fs::is_fifo(st) ? "a FIFO" : "a device or socket") + ")");
}

Json ReadJsonFile(const std::string& path) {
  RequireRegularFile(path);
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open (missing or unreadable)");
  // One set of keys per open object: a key given twice would silently keep the last value.
  std::vector<std::set<std::string>> keys;
  std::string duplicate;
  const auto reject_duplicates = [&](int, Json::parse_event_t event, Json& parsed) {
    if (event == Json::parse_event_t::object_start) keys.emplace_back();
    if (event == Json::parse_event_t::object_end && !keys.empty()) keys.pop_back();
    if (event == Json::parse_event_t::key && !keys.empty() && !keys.back().insert(parsed.get<std::string>()).second &&
        duplicate.empty())
      duplicate = parsed.get<std::string>();
    return true;
  };
  Json j;
  try {
    j = Json::parse(in, reject_duplicates);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": malformed JSON: " + e.what());
  }
  if (!duplicate.empty()) throw std::runtime_error(path + ": field '" + duplicate + "' appears more than once in one object");
  return j;
}

void WriteBinaryFile(const std::string& path, const void* data, size_t size) { WriteBinaryFile(path, "", data, size); }

void WriteBinaryFile(const std::string& path, const std::string& head, const void* data, size_t size) {
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  std::error_code ec;
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw std::runtime_error(path + ": cannot create the file");
    out.write(head.data(), static_cast<std::streamsize>(head.size()));
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    out.close();
    if (!out) {
      fs::remove(tmp, ec);
      throw std::runtime_error(path + ": write failed (disk full or file size limit?)");
    }
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error(path + ": cannot move into place");
  }
}

void WriteTextFile(const std::string& path, const std::string& text) { WriteBinaryFile(path, text.data(), text.size()); }

void WriteJsonFile(const std::string& path, const Json& json) { WriteTextFile(path, json.dump(2) + "\n"); }

std::string ReadTextFile(const std::string& path) {
  RequireRegularFile(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open (missing or unreadable)");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

bool PathExists(const std::string& path) { return fs::exists(path); }
bool IsDirectory(const std::string& path) { return fs::is_directory(path); }

}  // namespace cmx
