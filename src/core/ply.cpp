#include "core/ply.h"

#include <cmath>
#include <cstring>
#include <initializer_list>
#include <sstream>
#include <stdexcept>

#include "core/fs.h"

namespace cmx {

void WritePly(const std::string& path, const PointCloud& cloud, const std::vector<uint8_t>* labels,
              const std::vector<int>* first_rows) {
  cloud.CheckConsistent();
  const size_t n = cloud.size();
  if (labels && labels->size() != n) throw std::invalid_argument(path + ": one label per point expected");
  if (first_rows && first_rows->size() != n) throw std::invalid_argument(path + ": one first row per point expected");
  const bool has_normals = cloud.normals.size() == n && n > 0;
  const bool has_pixels = cloud.pixels.size() == n && n > 0;
  std::ostringstream h;
  h << "ply\nformat binary_little_endian 1.0\ncomment cmx frame-0 scene model (camera frame, metres)\n"
    << "element vertex " << n << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (has_normals) h << "property float nx\nproperty float ny\nproperty float nz\n";
  h << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (labels) h << "property uchar label\n";
  if (has_pixels) h << "property int u\nproperty int v\n";
  if (first_rows) h << "property int first_row\n";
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
    if (first_rows) put(&(*first_rows)[i], 4);
  }
  WriteTextFile(path, out);
}

namespace {

struct PlyProperty {
  std::string type, name;  // type normalised: "float", "int", "uchar", ...
  size_t size = 0, offset = 0;
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> props;
  bool has_list = false;
  size_t stride = 0;
};

// Byte size of a PLY scalar type and its canonical name (aliases such as float32 map to float);
// 0 for an unknown type.
size_t PlyTypeSize(std::string& type) {
  static const std::pair<const char*, const char*> kAlias[] = {
      {"int8", "char"},   {"uint8", "uchar"}, {"int16", "short"},  {"uint16", "ushort"},
      {"int32", "int"},   {"uint32", "uint"}, {"float32", "float"}, {"float64", "double"}};
  for (const auto& [alias, name] : kAlias)
    if (type == alias) type = name;
  if (type == "char" || type == "uchar") return 1;
  if (type == "short" || type == "ushort") return 2;
  if (type == "int" || type == "uint" || type == "float") return 4;
  if (type == "double") return 8;
  return 0;
}

// A decimal count with no sign, no spaces and no overflow (stream extraction would accept
// "-1" as 2^64-1 and stop silently at the first non-digit).
bool ParseCount(const std::string& text, uint64_t& out) {
  if (text.empty() || text.size() > 19 || text.find_first_not_of("0123456789") != std::string::npos) return false;
  out = std::stoull(text);
  return true;
}

}  // namespace

PointCloud ReadPly(const std::string& path, std::vector<uint8_t>* labels, std::vector<int>* first_rows) {
  const std::string bytes = ReadTextFile(path);
  auto fail = [&](const std::string& what) { return std::runtime_error(path + ": " + what); };
  if (bytes.compare(0, 4, "ply\n") != 0 && bytes.compare(0, 5, "ply\r\n") != 0) throw fail("not a PLY file");

  // --- header: every line checked, elements with their properties in file order ------------
  std::vector<PlyElement> elements;
  bool has_format = false;
  size_t data = std::string::npos;  // first byte after "end_header\n"
  for (size_t pos = 0, line_no = 1; pos < bytes.size(); ++line_no) {
    const size_t eol = bytes.find('\n', pos);
    if (eol == std::string::npos) break;
    std::istringstream s(bytes.substr(pos, eol - pos));
    pos = eol + 1;
    std::vector<std::string> w;
    for (std::string t; s >> t;) w.push_back(t);
    const std::string where = "PLY header line " + std::to_string(line_no);
    if (w.empty()) continue;
    if (w[0] == "end_header") {
      data = pos;
      break;
    }
    if (line_no == 1 || w[0] == "comment" || w[0] == "obj_info") continue;  // line 1 is "ply"
    if (w[0] == "format") {
      if (w.size() < 2 || w[1] != "binary_little_endian") throw fail("only binary little-endian PLY is supported");
      has_format = true;
    } else if (w[0] == "element") {
      PlyElement e;
      if (w.size() != 3) throw fail(where + ": expected \"element NAME COUNT\"");
      e.name = w[1];
      if (!ParseCount(w[2], e.count))
        throw fail(where + ": element " + e.name + " count \"" + w[2] + "\" is not a non-negative integer");
      for (const PlyElement& other : elements)
        if (other.name == e.name) throw fail(where + ": element " + e.name + " appears twice");
      elements.push_back(e);
    } else if (w[0] == "property") {
      if (elements.empty()) throw fail(where + ": property before any element");
      PlyElement& e = elements.back();
      if (w.size() >= 2 && w[1] == "list") {
        e.has_list = true;  // refused below if the element must be read or skipped
        continue;
      }
      if (w.size() != 3) throw fail(where + ": expected \"property TYPE NAME\"");
      PlyProperty p{w[1], w[2], 0, e.stride};
      p.size = PlyTypeSize(p.type);
      if (p.size == 0) throw fail(where + ": unknown property type \"" + w[1] + "\" (property " + w[2] + ")");
      for (const PlyProperty& other : e.props)
        if (other.name == p.name) throw fail(where + ": property " + p.name + " appears twice in element " + e.name);
      e.stride += p.size;
      e.props.push_back(p);
    } else {
      throw fail(where + ": unexpected \"" + w[0] + "\"");
    }
  }
  if (data == std::string::npos) throw fail("not a PLY file (no end_header line)");
  if (!has_format) throw fail("PLY header has no format line");

  // --- the vertex element: where its data starts and what its properties are ---------------
  // Elements before it are skipped (fixed-size ones only); elements after it are not read.
  size_t offset = data;
  const PlyElement* vertex = nullptr;
  for (const PlyElement& e : elements) {
    if (e.has_list && (e.name == "vertex" || !vertex))
      throw fail("element " + e.name + " has a list property: list properties are not supported");
    if (vertex) break;
    const size_t available = bytes.size() - offset;
    if (e.stride > 0 && e.count > available / e.stride)
      throw fail("truncated PLY data: element " + e.name + " claims " + std::to_string(e.count) + " entries of " +
                 std::to_string(e.stride) + " bytes, the file holds " + std::to_string(available) + " bytes after the header");
    if (e.name == "vertex") vertex = &e;
    else offset += static_cast<size_t>(e.count) * e.stride;
  }
  if (!vertex) throw fail("PLY has no vertex element");
  const std::vector<PlyProperty>& props = vertex->props;
  auto find = [&](const char* name) -> int {
    for (size_t k = 0; k < props.size(); ++k)
      if (props[k].name == name) return static_cast<int>(k);
    return -1;
  };
  // Properties read as one block (x y z, nx ny nz, red green blue, u v) must be adjacent and of
  // the type the copy assumes; otherwise the fixed-size copies below would read past them.
  auto group = [&](std::initializer_list<const char*> names, const char* type, bool required) -> int {
    const int first = find(*names.begin());
    std::string list;
    for (const char* n : names) list += (list.empty() ? "" : " ") + std::string(n);
    bool any = false;
    for (const char* n : names) any |= find(n) >= 0;
    if (!any) {
      if (required) throw fail("PLY vertex has no " + list);
      return -1;
    }
    int k = first;
    for (const char* n : names) {
      if (k < 0 || k >= static_cast<int>(props.size()) || props[static_cast<size_t>(k)].name != n ||
          props[static_cast<size_t>(k)].type != type)
        throw fail(names.size() == 1 ? "PLY vertex property " + list + " must be " + type
                                     : "PLY vertex properties " + list + " must be consecutive " + type + " properties");
      ++k;
    }
    return first;
  };
  const int ix = group({"x", "y", "z"}, "float", true);
  const int inx = group({"nx", "ny", "nz"}, "float", false);
  const int ir = group({"red", "green", "blue"}, "uchar", false);
  const int il = group({"label"}, "uchar", false);
  const int iu = group({"u", "v"}, "int", false);
  const int iff = group({"first_row"}, "int", false);

  const size_t n = static_cast<size_t>(vertex->count), stride = vertex->stride;
  auto at = [&](int k) { return props[static_cast<size_t>(k)].offset; };
  PointCloud cloud;
  cloud.reserve(n);  // n * stride bytes are known to be in the file (checked above)
  if (labels) labels->clear();
  if (first_rows) first_rows->clear();
  for (size_t i = 0; i < n; ++i) {
    const char* p = bytes.data() + offset + i * stride;
    Eigen::Vector3f v;
    std::memcpy(v.data(), p + at(ix), 12);
    cloud.points.push_back(v);
    if (inx >= 0) {
      std::memcpy(v.data(), p + at(inx), 12);
      cloud.normals.push_back(v);
    }
    if (ir >= 0) {
      const auto* c = reinterpret_cast<const uint8_t*>(p + at(ir));
      cloud.colors.emplace_back(c[0] / 255.f, c[1] / 255.f, c[2] / 255.f);
    }
    if (il >= 0 && labels) labels->push_back(static_cast<uint8_t>(p[at(il)]));
    if (iu >= 0) {
      Eigen::Vector2i uv;
      std::memcpy(uv.data(), p + at(iu), 8);
      cloud.pixels.push_back(uv);
    }
    if (iff >= 0 && first_rows) {
      int32_t r;
      std::memcpy(&r, p + at(iff), 4);
      first_rows->push_back(r);
    }
  }
  return cloud;
}

}  // namespace cmx
