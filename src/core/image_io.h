#pragma once
// Image files through OpenImageIO: 8-bit RGB PNG, 16-bit single-channel PNG, float EXR.
// Every reader throws std::runtime_error naming the file and the problem (missing, corrupt,
// wrong channel count or bit depth).
#include <string>

#include "core/image.h"

namespace cmx {

ColorImage ReadColorPng(const std::string& path);
Depth16Image ReadUint16Png(const std::string& path);
DepthImage ReadFloatExr(const std::string& path);

void WriteColorPng(const std::string& path, const ColorImage& image);
void WriteUint16Png(const std::string& path, const Depth16Image& image);
void WriteFloatExr(const std::string& path, const DepthImage& image);

}  // namespace cmx
