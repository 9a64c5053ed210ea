#pragma once
// Image files: 8-bit RGB PNG and 16-bit single-channel PNG (libpng), float EXR (OpenEXR).
// Every reader throws std::runtime_error naming the file and the problem (missing, not a regular
// file, corrupt, too large, wrong size, channel count or bit depth).
#include <string>

#include "core/image.h"

namespace cmx {

/// The largest image cmx reads (a 16-bit depth map of that many pixels is 256 MB): checked from
/// the header before any allocation, so a crafted 68-byte header cannot demand gigabytes.
inline constexpr int kMaxImageSide = 16384;
inline constexpr long long kMaxImagePixels = 1LL << 27;

/// The size an image must have, checked from its header before any pixel is decoded. A zero
/// width means any size (within the cap above). The error reads
/// "PATH: <image> is WxH but <source> is WxH".
struct ExpectedSize {
  int width = 0, height = 0;
  std::string image = "image";           ///< what the file is, e.g. "depth image"
  std::string source = "expected size";  ///< where the size comes from, e.g. "the camera"
};

ColorImage ReadColorPng(const std::string& path, const ExpectedSize& expected = {});
Depth16Image ReadUint16Png(const std::string& path, const ExpectedSize& expected = {});
DepthImage ReadFloatExr(const std::string& path, const ExpectedSize& expected = {});

void WriteColorPng(const std::string& path, const ColorImage& image);
void WriteUint16Png(const std::string& path, const Depth16Image& image);
void WriteFloatExr(const std::string& path, const DepthImage& image);

}  // namespace cmx
