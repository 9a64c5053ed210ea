#include "core/npy.h"

#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "core/fs.h"

namespace cmx {
namespace {

std::string ShapeText(const std::vector<size_t>& shape) {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) s += std::to_string(shape[i]) + (shape.size() == 1 || i + 1 < shape.size() ? "," : "");
  return s + ")";
}

void WriteNpy(const std::string& path, const char* dtype, const void* data, size_t bytes, const std::vector<size_t>& shape) {
  std::string header = std::string("{'descr': '") + dtype + "', 'fortran_order': False, 'shape': " + ShapeText(shape) + ", }";
  // Magic (6) + version (2) + header length (2) + header, padded with spaces to 64 bytes, '\n' last.
  const size_t total = 10 + header.size() + 1;
  header += std::string((64 - total % 64) % 64, ' ') + "\n";
  std::string out = "\x93NUMPY";
  out += static_cast<char>(1);
  out += static_cast<char>(0);
  const uint16_t len = static_cast<uint16_t>(header.size());
  out += static_cast<char>(len & 0xff);
  out += static_cast<char>(len >> 8);
  out += header;
  WriteBinaryFile(path, out, data, bytes);  // the data from where it is: no copy of a large array
}

size_t Count(const std::vector<size_t>& shape) {
  size_t n = 1;
  for (size_t s : shape) n *= s;
  return n;
}

}  // namespace

void WriteNpyFloat32(const std::string& path, const std::vector<float>& data, const std::vector<size_t>& shape) {
  WriteNpyFloat32(path, data.data(), data.size(), shape);
}

void WriteNpyFloat32(const std::string& path, const float* data, size_t count, const std::vector<size_t>& shape) {
  if (Count(shape) != count) throw std::invalid_argument(path + ": npy shape does not match the data size");
  WriteNpy(path, "<f4", data, count * sizeof(float), shape);
}

void WriteNpyUint8(const std::string& path, const std::vector<uint8_t>& data, const std::vector<size_t>& shape) {
  if (Count(shape) != data.size()) throw std::invalid_argument(path + ": npy shape does not match the data size");
  WriteNpy(path, "|u1", data.data(), data.size(), shape);
}

void WriteNpyInt32(const std::string& path, const std::vector<int32_t>& data, const std::vector<size_t>& shape) {
  if (Count(shape) != data.size()) throw std::invalid_argument(path + ": npy shape does not match the data size");
  WriteNpy(path, "<i4", data.data(), data.size() * sizeof(int32_t), shape);
}

NpyArray ReadNpy(const std::string& path) {
  const std::string bytes = ReadTextFile(path);
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0) throw std::runtime_error(path + ": not a .npy file");
  const size_t len = static_cast<uint8_t>(bytes[8]) | (static_cast<size_t>(static_cast<uint8_t>(bytes[9])) << 8);
  if (bytes[6] != 1 || bytes.size() < 10 + len) throw std::runtime_error(path + ": unsupported or truncated .npy header");
  const std::string header = bytes.substr(10, len);
  NpyArray a;
  if (header.find("'<f4'") != std::string::npos) a.dtype = "<f4";
  else if (header.find("'<i4'") != std::string::npos) a.dtype = "<i4";
  else if (header.find("'|u1'") != std::string::npos) a.dtype = "|u1";
  else throw std::runtime_error(path + ": only float32, int32 and uint8 .npy arrays are supported");
  if (header.find("'fortran_order': False") == std::string::npos) throw std::runtime_error(path + ": Fortran order not supported");
  const auto open = header.find('(', header.find("'shape'"));
  const auto close = header.find(')', open);
  if (open == std::string::npos || close == std::string::npos) throw std::runtime_error(path + ": malformed .npy shape");
  // Each dimension: decimal digits only (std::stoul would accept "-1" and throw a bare "stoul"
  // on overflow); an empty item is allowed only after the last comma, as in "(4,)".
  const std::string dims = header.substr(open + 1, close - open - 1);
  const std::string shape_text = "(" + dims + ")";
  std::stringstream s(dims);
  std::string item;
  size_t n = 1;
  bool ended = false;  // an empty item was seen: nothing may follow it
  while (std::getline(s, item, ',')) {
    const size_t b = item.find_first_not_of(" \t"), e = item.find_last_not_of(" \t");
    if (b == std::string::npos) {
      ended = true;
      continue;
    }
    const std::string digits = item.substr(b, e - b + 1);
    if (ended || digits.size() > 18 || digits.find_first_not_of("0123456789") != std::string::npos)
      throw std::runtime_error(path + ": malformed .npy shape " + shape_text + " (dimensions must be non-negative integers)");
    const size_t d = std::stoull(digits);  // at most 18 digits: no overflow
    // The product must fit, and so must its byte count (checked against the file size below).
    if (d != 0 && n > std::numeric_limits<size_t>::max() / 8 / d)
      throw std::runtime_error(path + ": .npy shape " + shape_text + " is impossibly large");
    n *= d;
    a.shape.push_back(d);
  }
  if (a.shape.empty() && dims.find(',') != std::string::npos)
    throw std::runtime_error(path + ": malformed .npy shape " + shape_text);
  const size_t elem = a.dtype == "|u1" ? 1 : 4;
  if (bytes.size() - 10 - len != n * elem)
    throw std::runtime_error(path + ": data size does not match the shape " + shape_text + " (truncated?)");
  if (a.dtype == "<f4") {
    a.f32.resize(n);
    if (n > 0) std::memcpy(a.f32.data(), bytes.data() + 10 + len, n * 4);  // an empty array's data() may be null
  } else if (a.dtype == "<i4") {
    a.i32.resize(n);
    if (n > 0) std::memcpy(a.i32.data(), bytes.data() + 10 + len, n * 4);
  } else {
    a.u8.assign(bytes.begin() + 10 + static_cast<long>(len), bytes.end());
  }
  return a;
}

}  // namespace cmx
