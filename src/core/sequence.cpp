#include "core/sequence.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "core/fs.h"
#include "core/image_io.h"
#include "core/log.h"

namespace fs = std::filesystem;

namespace cmx {
namespace {

struct ListEntry {
  double time;
  std::string file;
};

[[noreturn]] void Fail(const std::string& path, const std::string& what) { throw std::runtime_error(path + ": " + what); }

// Reads a TUM list ("timestamp file" per line, '#' comments); checks that timestamps increase
// and that every named image exists.
std::vector<ListEntry> ReadList(const std::string& folder, const std::string& name) {
  const std::string path = folder + "/" + name;
  if (!fs::exists(path)) Fail(path, "missing list file");
  RequireRegularFile(path);  // a FIFO would block the reader forever
  std::ifstream in(path);
  if (!in) Fail(path, "cannot open list file (unreadable)");
  std::vector<ListEntry> entries;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#' || line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream s(line);
    ListEntry e;
    if (!(s >> e.time >> e.file) || !std::isfinite(e.time))
      Fail(path, "line " + std::to_string(line_no) + " is not \"timestamp file\": " + line);
    if (!entries.empty() && !(e.time > entries.back().time))
      Fail(path, "timestamps are not increasing at line " + std::to_string(line_no));
    if (!fs::exists(folder + "/" + e.file))
      Fail(path, "line " + std::to_string(line_no) + " names a missing image " + e.file);
    entries.push_back(e);
  }
  if (entries.empty()) Fail(path, "lists no frames");
  return entries;
}

std::string FormatNumber(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

std::string TumStamp(double seconds) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.6f", seconds);
  return buffer;
}

RgbdSequenceReader::RgbdSequenceReader(const std::string& folder, const SequenceOpenOptions& options) : folder_(folder) {
  while (folder_.size() > 1 && folder_.back() == '/') folder_.pop_back();
  if (!fs::is_directory(folder_)) Fail(folder_, "sequence folder is missing");

  const std::string camera_path = folder_ + "/camera.json";
  if (fs::exists(camera_path) && !options.force_camera_override) {
    camera_ = ReadCameraJson(camera_path);
    has_camera_json_ = true;
  } else {
    camera_ = options.camera_override ? *options.camera_override : TumDefaultCamera();
  }

  const std::string assoc_path = folder_ + "/associations.txt";
  if (fs::exists(assoc_path)) {
    RequireRegularFile(assoc_path);  // a FIFO would block the reader forever
    std::ifstream in(assoc_path);
    if (!in) Fail(assoc_path, "cannot open (unreadable)");
    std::string line;
    int line_no = 0;
    while (std::getline(in, line)) {
      ++line_no;
      if (line.empty() || line[0] == '#' || line.find_first_not_of(" \t\r") == std::string::npos) continue;
      std::istringstream s(line);
      Entry e;
      if (!(s >> e.rgb_time >> e.rgb_file >> e.depth_time >> e.depth_file) || !std::isfinite(e.rgb_time) ||
          !std::isfinite(e.depth_time))
        Fail(assoc_path, "line " + std::to_string(line_no) + " is not \"t_rgb rgb_file t_depth depth_file\": " + line);
      // TUM's associate.py writes "rgb depth" order; accept "depth rgb" as well.
      if (e.rgb_file.rfind("depth", 0) == 0 && e.depth_file.rfind("rgb", 0) == 0) {
        std::swap(e.rgb_file, e.depth_file);
        std::swap(e.rgb_time, e.depth_time);
      }
      if (!entries_.empty() && !(e.depth_time > entries_.back().depth_time))
        Fail(assoc_path, "timestamps are not increasing at line " + std::to_string(line_no));
      for (const std::string* f : {&e.rgb_file, &e.depth_file})
        if (!fs::exists(folder_ + "/" + *f))
          Fail(assoc_path, "line " + std::to_string(line_no) + " names a missing image " + *f);
      entries_.push_back(e);
    }
    if (entries_.empty()) Fail(assoc_path, "lists no frames");
  } else {
    // No associations: pair each depth frame with the nearest rgb frame (as TUM's associate.py,
    // within 20 ms).
    const auto rgb = ReadList(folder_, "rgb.txt");
    const auto depth = ReadList(folder_, "depth.txt");
    size_t j = 0;
    for (const auto& d : depth) {
      while (j + 1 < rgb.size() && std::abs(rgb[j + 1].time - d.time) <= std::abs(rgb[j].time - d.time)) ++j;
      if (std::abs(rgb[j].time - d.time) > 0.02) continue;
      entries_.push_back({rgb[j].time, d.time, rgb[j].file, d.file});
    }
    if (entries_.empty()) Fail(folder_, "no depth frame of depth.txt has an rgb frame within 20 ms in rgb.txt");
  }
  if (!has_camera_json_) {
    // Without camera.json the image size comes from the first depth image.
    const Depth16Image first = ReadUint16Png(depth_path(0));
    camera_.width = first.width;
    camera_.height = first.height;
    try {
      camera_.Check();
    } catch (const std::exception& e) {
      Fail(folder_, std::string("no camera.json and the given intrinsics do not fit the images: ") + e.what());
    }
    const std::string used = "fx " + FormatNumber(camera_.fx) + " fy " + FormatNumber(camera_.fy) + " cx " +
                             FormatNumber(camera_.cx) + " cy " + FormatNumber(camera_.cy) + ", depth scale " +
                             FormatNumber(camera_.depth_scale);
    if (options.camera_override && options.intrinsics_given)
      LogVerbose(folder_ + ": no camera.json, using the given intrinsics " + used);
    else
      LogWarning(folder_ + ": no camera.json and no input.intrinsics: using the TUM defaults " + used +
                 " (set --set input.intrinsics=fx,fy,cx,cy)");
  }
}

void SequenceInputOptions::Check() const {
  if (!intrinsics.empty() && intrinsics.size() != 4)
    throw std::invalid_argument("intrinsics must be fx,fy,cx,cy (4 numbers, got " + std::to_string(intrinsics.size()) + ")");
  if (intrinsics.size() == 4 && (!(intrinsics[0] > 0) || !(intrinsics[1] > 0)))
    throw std::invalid_argument("intrinsics fx and fy must be > 0");
  if (!(depth_scale > 0 && depth_scale <= 1e6))
    throw std::invalid_argument("depth_scale must be in (0, 1e6] (got " + std::to_string(depth_scale) + ")");
}

SequenceOpenOptions SequenceInputOptions::ToOpenOptions() const {
  SequenceOpenOptions o;
  Camera c = TumDefaultCamera();
  c.depth_scale = depth_scale;
  if (intrinsics.size() == 4) {
    c.fx = intrinsics[0];
    c.fy = intrinsics[1];
    c.cx = intrinsics[2];
    c.cy = intrinsics[3];
  }
  o.camera_override = c;
  o.intrinsics_given = intrinsics.size() == 4;
  o.force_camera_override = override_camera_json && intrinsics.size() == 4;
  return o;
}

RgbdFrame RgbdSequenceReader::ReadFrame(int i) const {
  RgbdFrame frame;
  frame.depth = ReadDepth(i);  // checks the index and the depth image's size
  const Entry& e = entries_[i];
  frame.index = i;
  frame.timestamp = e.depth_time;
  const std::string rgb_file = folder_ + "/" + e.rgb_file;
  // The size is checked from the header, before the pixels are decoded.
  frame.color = ReadColorPng(rgb_file, {frame.depth.width, frame.depth.height, "color image", "its depth image"});
  return frame;
}

DepthImage RgbdSequenceReader::ReadDepth(int i) const {
  if (i < 0 || i >= size())
    throw std::out_of_range(folder_ + ": frame " + std::to_string(i) + " out of range [0, " + std::to_string(size()) + ")");
  const std::string depth_file = folder_ + "/" + entries_[i].depth_file;
  // The camera's size is checked from the header, before any pixel buffer is allocated.
  const Depth16Image raw = ReadUint16Png(depth_file, {camera_.width, camera_.height, "depth image", "the camera"});
  DepthImage depth(raw.width, raw.height);
  for (size_t p = 0; p < raw.data.size(); ++p) depth.data[p] = static_cast<float>(raw.data[p] / camera_.depth_scale);
  return depth;
}

namespace {
const Camera& Checked(const Camera& camera) {
  camera.Check();
  return camera;
}
}  // namespace

RgbdSequenceWriter::RgbdSequenceWriter(const std::string& folder, const Camera& camera, const OutputSpec& spec)
    : folder_(folder), camera_(Checked(camera)), out_(folder, spec) {
  std::error_code ec;
  fs::create_directories(out_.file("rgb"), ec);
  fs::create_directories(out_.file("depth"), ec);
  if (ec) Fail(out_.path(), "cannot create sequence folder: " + ec.message());
}

void RgbdSequenceWriter::Write(const RgbdFrame& frame) {
  if (frame.depth.width != camera_.width || frame.depth.height != camera_.height || frame.color.width != camera_.width ||
      frame.color.height != camera_.height)
    Fail(folder_, "frame " + std::to_string(frame.index) + " size does not match the camera");
  if (!names_.empty() && !(frame.timestamp > names_.back().first))
    Fail(folder_, "frame " + std::to_string(frame.index) + " timestamp is not increasing");
  const std::string stem = TumStamp(frame.timestamp);
  Depth16Image raw(frame.depth.width, frame.depth.height);
  for (size_t p = 0; p < raw.data.size(); ++p) {
    const double v = std::round(frame.depth.data[p] * camera_.depth_scale);
    raw.data[p] = (std::isfinite(v) && v > 0) ? static_cast<uint16_t>(std::min(v, 65535.0)) : 0;
  }
  WriteColorPng(out_.file("rgb/" + stem + ".png"), frame.color);
  WriteUint16Png(out_.file("depth/" + stem + ".png"), raw);
  names_.emplace_back(frame.timestamp, stem);
}

void RgbdSequenceWriter::Finish() {
  std::ostringstream rgb, depth, assoc;
  rgb << "# color images\n# timestamp filename\n";
  depth << "# depth maps\n# timestamp filename\n";
  for (const auto& [t, stem] : names_) {
    rgb << stem << " rgb/" << stem << ".png\n";
    depth << stem << " depth/" << stem << ".png\n";
    assoc << stem << " rgb/" << stem << ".png " << stem << " depth/" << stem << ".png\n";
  }
  WriteTextFile(out_.file("rgb.txt"), rgb.str());
  WriteTextFile(out_.file("depth.txt"), depth.str());
  WriteTextFile(out_.file("associations.txt"), assoc.str());
  WriteCameraJson(out_.file("camera.json"), camera_);
  out_.Commit();
}

}  // namespace cmx
