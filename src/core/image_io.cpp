#include "core/image_io.h"

#include <OpenImageIO/imageio.h>

#include <filesystem>
#include <stdexcept>
#include <unistd.h>

namespace cmx {
namespace {

using OIIO::ImageInput;
using OIIO::ImageOutput;
using OIIO::ImageSpec;
using OIIO::TypeDesc;

[[noreturn]] void Fail(const std::string& path, const std::string& what) { throw std::runtime_error(path + ": " + what); }

std::unique_ptr<ImageInput> Open(const std::string& path) {
  if (!std::filesystem::exists(path)) Fail(path, "file is missing");
  auto in = ImageInput::open(path);
  if (!in) Fail(path, "cannot read image (corrupt or not an image): " + OIIO::geterror());
  return in;
}

template <class T, int C>
Image<T, C> ReadPixels(ImageInput& in, const std::string& path, TypeDesc type, int channels_in_file) {
  const ImageSpec& spec = in.spec();
  Image<T, C> image(spec.width, spec.height);
  std::vector<T> buffer(static_cast<size_t>(spec.width) * spec.height * channels_in_file);
  if (!in.read_image(0, 0, 0, channels_in_file, type, buffer.data()))
    Fail(path, "corrupt or truncated image data: " + in.geterror());
  for (size_t p = 0, n = static_cast<size_t>(spec.width) * spec.height; p < n; ++p)
    for (int c = 0; c < C; ++c) image.data[p * C + c] = buffer[p * channels_in_file + c];
  return image;
}

// Writes through a temporary name so a failed write leaves no half image.
template <class T>
void WritePixels(const std::string& path, int width, int height, int channels, TypeDesc type, const T* data) {
  const std::string ext = std::filesystem::path(path).extension().string();
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid()) + ext;
  auto out = ImageOutput::create(path);
  if (!out) Fail(path, "no image writer for this file type: " + OIIO::geterror());
  ImageSpec spec(width, height, channels, type);
  if (ext == ".png") spec.attribute("png:compressionLevel", 3);
  if (ext == ".exr") spec.attribute("compression", "zip");
  // A fixed stamp: the same image must give the same bytes (OpenImageIO would write the time).
  spec.attribute("DateTime", "2000:01:01 00:00:00");
  if (!out->open(tmp, spec)) Fail(path, "cannot open for writing: " + out->geterror());
  if (!out->write_image(type, data)) Fail(path, "write failed: " + out->geterror());
  out->close();
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) Fail(path, "cannot move into place: " + ec.message());
}

}  // namespace

ColorImage ReadColorPng(const std::string& path) {
  auto in = Open(path);
  const ImageSpec& spec = in->spec();
  if (spec.nchannels != 3 && spec.nchannels != 4)
    Fail(path, "color image must have 3 (RGB) or 4 (RGBA) channels, has " + std::to_string(spec.nchannels));
  if (spec.format != TypeDesc::UINT8) Fail(path, "color image must be 8-bit, is " + std::string(spec.format.c_str()));
  return ReadPixels<uint8_t, 3>(*in, path, TypeDesc::UINT8, spec.nchannels);
}

Depth16Image ReadUint16Png(const std::string& path) {
  auto in = Open(path);
  const ImageSpec& spec = in->spec();
  if (spec.nchannels != 1)
    Fail(path, "depth image must have 1 channel, has " + std::to_string(spec.nchannels));
  if (spec.format != TypeDesc::UINT16)
    Fail(path, "depth image must be 16-bit, is " + std::string(spec.format.c_str()));
  return ReadPixels<uint16_t, 1>(*in, path, TypeDesc::UINT16, 1);
}

DepthImage ReadFloatExr(const std::string& path) {
  auto in = Open(path);
  const ImageSpec& spec = in->spec();
  if (spec.nchannels != 1) Fail(path, "depth EXR must have 1 channel, has " + std::to_string(spec.nchannels));
  return ReadPixels<float, 1>(*in, path, TypeDesc::FLOAT, 1);
}

void WriteColorPng(const std::string& path, const ColorImage& image) {
  WritePixels(path, image.width, image.height, 3, TypeDesc::UINT8, image.data.data());
}
void WriteUint16Png(const std::string& path, const Depth16Image& image) {
  WritePixels(path, image.width, image.height, 1, TypeDesc::UINT16, image.data.data());
}
void WriteFloatExr(const std::string& path, const DepthImage& image) {
  WritePixels(path, image.width, image.height, 1, TypeDesc::FLOAT, image.data.data());
}

}  // namespace cmx
