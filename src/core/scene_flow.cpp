#include "core/scene_flow.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "core/fs.h"

namespace cmx {

void SceneFlow::Resize(int w, int h) {
  width = w;
  height = h;
  data.assign(3 * static_cast<size_t>(w) * h, -std::numeric_limits<float>::infinity());
}

bool SceneFlow::Valid(int u, int v) const {
  const size_t plane = static_cast<size_t>(width) * height, at = static_cast<size_t>(v) * width + u;
  return std::isfinite(data[at]) && std::isfinite(data[plane + at]) && std::isfinite(data[2 * plane + at]);
}

Eigen::Vector3f SceneFlow::At(int u, int v) const {
  const size_t plane = static_cast<size_t>(width) * height, at = static_cast<size_t>(v) * width + u;
  return {data[at], data[plane + at], data[2 * plane + at]};
}

void SceneFlow::Set(int u, int v, const Eigen::Vector3f& flow) {
  const size_t plane = static_cast<size_t>(width) * height, at = static_cast<size_t>(v) * width + u;
  for (int c = 0; c < 3; ++c) data[c * plane + at] = flow[c];
}

void WriteSceneFlow(const std::string& path, const SceneFlow& flow) {
  if (flow.data.size() != 3 * static_cast<size_t>(flow.width) * flow.height)
    throw std::invalid_argument(path + ": scene flow data does not match its size");
  const uint32_t header[3] = {static_cast<uint32_t>(flow.width), static_cast<uint32_t>(flow.height), 3u};
  std::string bytes(sizeof header + flow.data.size() * sizeof(float), '\0');
  std::memcpy(bytes.data(), header, sizeof header);
  if (!flow.data.empty()) std::memcpy(bytes.data() + sizeof header, flow.data.data(), flow.data.size() * sizeof(float));
  WriteBinaryFile(path, bytes.data(), bytes.size());
}

SceneFlow ReadSceneFlow(const std::string& path) {
  const std::string bytes = ReadTextFile(path);
  uint32_t header[3];
  if (bytes.size() < sizeof header) throw std::runtime_error(path + ": not a scene-flow file (shorter than its header)");
  std::memcpy(header, bytes.data(), sizeof header);
  if (header[2] != 3) throw std::runtime_error(path + ": scene flow must have 3 channels (got " + std::to_string(header[2]) + ")");
  if (header[0] < 1 || header[0] > 16384 || header[1] < 1 || header[1] > 16384)
    throw std::runtime_error(path + ": scene-flow size " + std::to_string(header[0]) + "x" + std::to_string(header[1]) +
                             " is outside 1..16384");
  SceneFlow f;
  f.width = static_cast<int>(header[0]);
  f.height = static_cast<int>(header[1]);
  const size_t n = 3 * static_cast<size_t>(f.width) * f.height;
  if (bytes.size() != sizeof header + n * sizeof(float))
    throw std::runtime_error(path + ": " + std::to_string(bytes.size()) + " bytes, a " + std::to_string(f.width) + "x" +
                             std::to_string(f.height) + " scene flow has " + std::to_string(sizeof header + n * sizeof(float)));
  f.data.resize(n);
  std::memcpy(f.data.data(), bytes.data() + sizeof header, n * sizeof(float));
  return f;
}

}  // namespace cmx
