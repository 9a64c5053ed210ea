#pragma once
// NumPy .npy files (format version 1.0, little endian, C order): what Python users load with
// numpy.load. trajectories.npy is float32 [frames, points, 3]; labels.npy uint8 [points].
#include <cstdint>
#include <string>
#include <vector>

namespace cmx {

void WriteNpyFloat32(const std::string& path, const std::vector<float>& data, const std::vector<size_t>& shape);
/// The same from `count` floats at `data` (e.g. a vector of Eigen::Vector3f, without a copy).
void WriteNpyFloat32(const std::string& path, const float* data, size_t count, const std::vector<size_t>& shape);
void WriteNpyUint8(const std::string& path, const std::vector<uint8_t>& data, const std::vector<size_t>& shape);
void WriteNpyInt32(const std::string& path, const std::vector<int32_t>& data, const std::vector<size_t>& shape);

struct NpyArray {
  std::string dtype;  ///< "<f4", "<i4" or "|u1"
  std::vector<size_t> shape;
  std::vector<float> f32;
  std::vector<int32_t> i32;
  std::vector<uint8_t> u8;
};
/// Reads float32, int32 or uint8 arrays written as above; throws naming the file otherwise.
NpyArray ReadNpy(const std::string& path);

}  // namespace cmx
