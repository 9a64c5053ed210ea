#pragma once
// Plain row-major images, so headers need no OpenCV, libpng or OpenEXR.
#include <cstdint>
#include <vector>

namespace cmx {

template <class T, int Channels>
struct Image {
  int width = 0;
  int height = 0;
  std::vector<T> data;  ///< row-major, interleaved channels

  Image() = default;
  Image(int w, int h, T fill = T{}) : width(w), height(h), data(static_cast<size_t>(w) * h * Channels, fill) {}
  bool empty() const { return data.empty(); }
  T* at(int u, int v) { return &data[(static_cast<size_t>(v) * width + u) * Channels]; }
  const T* at(int u, int v) const { return &data[(static_cast<size_t>(v) * width + u) * Channels]; }
};

using DepthImage = Image<float, 1>;     ///< metres, 0 = missing
using ColorImage = Image<uint8_t, 3>;   ///< 8-bit RGB
using LabelImage = Image<uint16_t, 1>;  ///< 16-bit ids (0 = nothing)
using Depth16Image = Image<uint16_t, 1>;  ///< raw depth PNG units

}  // namespace cmx
