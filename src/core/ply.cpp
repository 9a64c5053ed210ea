#include "core/ply.h"

#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include "core/fs.h"

namespace cmx {

void WritePly(const std::string& path, const PointCloud& cloud, const std::vector<uint8_t>* labels) {
  cloud.CheckConsistent();
  const size_t n = cloud.size();
  if (labels && labels->size() != n) throw std::invalid_argument(path + ": one label per point expected");
  const bool has_normals = cloud.normals.size() == n && n > 0;
  const bool has_pixels = cloud.pixels.size() == n && n > 0;
  std::ostringstream h;
  h << "ply\nformat binary_little_endian 1.0\ncomment cmx frame-0 scene model (camera frame, metres)\n"
    << "element vertex " << n << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (has_normals) h << "property float nx\nproperty float ny\nproperty float nz\n";
  h << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (labels) h << "property uchar label\n";
  if (has_pixels) h << "property int u\nproperty int v\n";
  h << "end_header\n";
  std::string out = h.str();
  auto put = [&out](const void* p, size_t bytes) { out.append(static_cast<const char*>(p), bytes); };
  for (size_t i = 0; i < n; ++i) {
    put(cloud.points[i].data(), 12);
    if (has_normals) put(cloud.normals[i].data(), 12);
    Eigen::Vector3f c = cloud.colors.size() == n ? cloud.colors[i] : Eigen::Vector3f(0.5f, 0.5f, 0.5f);
    for (int k = 0; k < 3; ++k) {
      const uint8_t b = static_cast<uint8_t>(std::lround(std::clamp(c[k], 0.f, 1.f) * 255));
      put(&b, 1);
    }
    if (labels) put(&(*labels)[i], 1);
    if (has_pixels) put(cloud.pixels[i].data(), 8);
  }
  WriteTextFile(path, out);
}

PointCloud ReadPly(const std::string& path, std::vector<uint8_t>* labels) {
  const std::string bytes = ReadTextFile(path);
  const auto end = bytes.find("end_header\n");
  if (bytes.compare(0, 4, "ply\n") != 0 || end == std::string::npos) throw std::runtime_error(path + ": not a PLY file");
  std::istringstream header(bytes.substr(0, end));
  std::string line;
  size_t n = 0;
  std::vector<std::pair<std::string, std::string>> props;  // type, name
  while (std::getline(header, line)) {
    std::istringstream s(line);
    std::string word;
    s >> word;
    if (word == "format" && line.find("binary_little_endian") == std::string::npos)
      throw std::runtime_error(path + ": only binary little-endian PLY is supported");
    if (word == "element") {
      std::string name;
      s >> name >> n;
    }
    if (word == "property") {
      std::string type, name;
      s >> type >> name;
      props.emplace_back(type, name);
    }
  }
  size_t stride = 0;
  std::vector<size_t> offset;
  for (const auto& [type, name] : props) {
    offset.push_back(stride);
    stride += (type == "float" || type == "int") ? 4 : 1;
  }
  const size_t data = end + 11;
  if (bytes.size() < data + n * stride) throw std::runtime_error(path + ": truncated PLY data");
  auto find = [&](const char* name) -> int {
    for (size_t k = 0; k < props.size(); ++k)
      if (props[k].second == name) return static_cast<int>(k);
    return -1;
  };
  const int ix = find("x"), inx = find("nx"), ir = find("red"), il = find("label"), iu = find("u");
  if (ix < 0) throw std::runtime_error(path + ": PLY has no x y z");
  PointCloud cloud;
  cloud.reserve(n);
  if (labels) labels->clear();
  for (size_t i = 0; i < n; ++i) {
    const char* p = bytes.data() + data + i * stride;
    Eigen::Vector3f v;
    std::memcpy(v.data(), p + offset[ix], 12);
    cloud.points.push_back(v);
    if (inx >= 0) {
      std::memcpy(v.data(), p + offset[inx], 12);
      cloud.normals.push_back(v);
    }
    if (ir >= 0) {
      const auto* c = reinterpret_cast<const uint8_t*>(p + offset[ir]);
      cloud.colors.emplace_back(c[0] / 255.f, c[1] / 255.f, c[2] / 255.f);
    }
    if (il >= 0 && labels) labels->push_back(static_cast<uint8_t>(p[offset[il]]));
    if (iu >= 0) {
      Eigen::Vector2i uv;
      std::memcpy(uv.data(), p + offset[iu], 8);
      cloud.pixels.push_back(uv);
    }
  }
  return cloud;
}

}  // namespace cmx
