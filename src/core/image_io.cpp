#include "core/image_io.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <unistd.h>

#include "core/fs.h"

namespace cmx {
namespace {

using OIIO::ImageInput;
using OIIO::ImageOutput;
using OIIO::ImageSpec;
using OIIO::TypeDesc;

[[noreturn]] void Fail(const std::string& path, const std::string& what) { throw std::runtime_error(path + ": " + what); }

// Walks the chunk structure of a PNG (length, type, data, CRC) up to IEND without decoding.
// libpng prints "libpng error: ..." on stderr itself before OpenImageIO reports a truncated
// file (OIIO 2.4's error handler returns to libpng's default one); finding the truncation here
// gives cmx's own message instead. Files that do not start with the PNG signature are left to
// OpenImageIO.
void CheckPngChunks(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char b[8];
  if (!in.read(reinterpret_cast<char*>(b), 8) || std::memcmp(b, "\x89PNG\r\n\x1a\n", 8) != 0) return;
  std::error_code ec;
  const uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) return;
  uintmax_t at = 8;
  while (true) {
    if (!in.seekg(static_cast<std::streamoff>(at)) || !in.read(reinterpret_cast<char*>(b), 8))
      Fail(path, "corrupt or truncated PNG: the file ends at byte " + std::to_string(size) + " before its IEND chunk");
    const uintmax_t length = (uintmax_t{b[0]} << 24) | (uintmax_t{b[1]} << 16) | (uintmax_t{b[2]} << 8) | b[3];
    if (length > 0x7fffffffu) Fail(path, "corrupt PNG: chunk at byte " + std::to_string(at) + " has an impossible length");
    if (at + 12 + length > size)
      Fail(path, "corrupt or truncated PNG: chunk at byte " + std::to_string(at) + " runs past the end of the file (" +
                     std::to_string(size) + " bytes)");
    if (std::memcmp(b + 4, "IEND", 4) == 0) return;
    at += 12 + length;
  }
}

// Walks the attributes of an OpenEXR header (name, type, int32 size, value) without decoding.
// OpenEXR allocates each attribute's stated size before reading it, so a 2 KB file claiming a
// 1.6 GB attribute would allocate that much; every size must fit in the file. Files that do not
// start with the EXR magic number are left to OpenImageIO.
void CheckExrHeader(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char b[8];
  if (!in.read(reinterpret_cast<char*>(b), 8) || std::memcmp(b, "\x76\x2f\x31\x01", 4) != 0) return;
  std::error_code ec;
  const uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) return;
  const bool multipart = (b[5] & 0x10) != 0;  // version flag bit 12
  // A null-terminated name of at most 255 characters; "" ends a header.
  auto word = [&](const char* what) {
    std::string w;
    for (char c; w.size() < 256;) {
      if (!in.get(c)) Fail(path, "corrupt or truncated EXR header (in an attribute " + std::string(what) + ")");
      if (c == '\0') return w;
      w += c;
    }
    Fail(path, "corrupt EXR header: an attribute " + std::string(what) + " longer than 255 characters");
  };
  for (int header = 0;; ++header) {
    bool empty = true;
    for (std::string name; !(name = word("name")).empty();) {
      empty = false;
      const std::string type = word("type");
      unsigned char n[4];
      if (!in.read(reinterpret_cast<char*>(n), 4)) Fail(path, "corrupt or truncated EXR header (attribute " + name + ")");
      const int32_t bytes = static_cast<int32_t>(uint32_t{n[0]} | (uint32_t{n[1]} << 8) | (uint32_t{n[2]} << 16) | (uint32_t{n[3]} << 24));
      const uintmax_t at = static_cast<uintmax_t>(in.tellg());
      if (bytes < 0 || at + static_cast<uintmax_t>(bytes) > size)
        Fail(path, "corrupt EXR header: attribute " + name + " claims " + std::to_string(bytes) + " bytes, the file has " +
                       std::to_string(size));
      if (name == "dataWindow" && type == "box2i" && bytes == 16) {
        // OpenEXR allocates its line buffers from the data window when it opens the file.
        unsigned char w[16];
        if (!in.read(reinterpret_cast<char*>(w), 16)) Fail(path, "corrupt or truncated EXR header (dataWindow)");
        auto i32 = [&](int k) {
          return static_cast<int64_t>(static_cast<int32_t>(uint32_t{w[k]} | (uint32_t{w[k + 1]} << 8) |
                                                           (uint32_t{w[k + 2]} << 16) | (uint32_t{w[k + 3]} << 24)));
        };
        const int64_t width = i32(8) - i32(0) + 1, height = i32(12) - i32(4) + 1;
        if (width <= 0 || height <= 0 || width > kMaxImageSide || height > kMaxImageSide || width * height > kMaxImagePixels)
          Fail(path, "EXR header claims " + std::to_string(width) + "x" + std::to_string(height) +
                         " pixels, more than cmx reads (at most " + std::to_string(kMaxImageSide) + " per side and " +
                         std::to_string(kMaxImagePixels) + " pixels): corrupt or not a depth image");
        continue;
      }
      in.seekg(bytes, std::ios::cur);
    }
    if (!multipart || (empty && header > 0)) return;
  }
}

std::unique_ptr<ImageInput> Open(const std::string& path, const ExpectedSize& expected) {
  RequireRegularFile(path);  // a FIFO would block the decoder forever
  CheckPngChunks(path);
  CheckExrHeader(path);
  auto in = ImageInput::open(path);  // reads the header only
  if (!in) Fail(path, "cannot read image (corrupt or not an image): " + OIIO::geterror());
  const ImageSpec& spec = in->spec();
  if (spec.depth > 1 || spec.deep) Fail(path, "volume and deep images are not supported");
  const std::string size = std::to_string(spec.width) + "x" + std::to_string(spec.height);
  if (spec.width <= 0 || spec.height <= 0) Fail(path, "image has no pixels (" + size + ")");
  // Checked before any buffer is allocated: the header alone can claim any size.
  if (spec.width > kMaxImageSide || spec.height > kMaxImageSide ||
      static_cast<long long>(spec.width) * spec.height > kMaxImagePixels)
    Fail(path, "image header claims " + size + " pixels, more than cmx reads (at most " + std::to_string(kMaxImageSide) +
                   " per side and " + std::to_string(kMaxImagePixels) + " pixels): corrupt or not a camera image");
  if (expected.width > 0 && (spec.width != expected.width || spec.height != expected.height))
    Fail(path, expected.image + " is " + size + " but " + expected.source + " is " + std::to_string(expected.width) + "x" +
                   std::to_string(expected.height));
  return in;
}

template <class T, int C>
Image<T, C> ReadPixels(ImageInput& in, const std::string& path, TypeDesc type, int channels_in_file) {
  const ImageSpec& spec = in.spec();
  Image<T, C> image(spec.width, spec.height);
  std::vector<T> buffer(static_cast<size_t>(spec.width) * spec.height * channels_in_file);
  // Stored as requested (cmx's own files): the native scanlines straight into the buffer.
  // read_image would convert through a 64 MiB chunk per call, whatever the image's size.
  const bool native = spec.format == type && spec.channelformats.empty() && !spec.tile_width;
  const bool ok = native ? in.read_native_scanlines(0, 0, 0, spec.height, 0, 0, channels_in_file, buffer.data())
                         : in.read_image(0, 0, 0, channels_in_file, type, buffer.data());
  if (!ok) Fail(path, "corrupt or truncated image data: " + in.geterror());
  for (size_t p = 0, n = static_cast<size_t>(spec.width) * spec.height; p < n; ++p)
    for (int c = 0; c < C; ++c) image.data[p * C + c] = buffer[p * channels_in_file + c];
  return image;
}

// Encodes in memory, then writes the bytes with a checked write through a temporary name: a
// full disk or a failed close is an error naming the file, never a short image.
template <class T>
void WritePixels(const std::string& path, int width, int height, int channels, TypeDesc type, const T* data) {
  const std::string ext = std::filesystem::path(path).extension().string();
  std::vector<unsigned char> bytes;
  OIIO::Filesystem::IOVecOutput proxy(bytes);
  auto out = ImageOutput::create(path, &proxy);
  if (!out) Fail(path, "no image writer for this file type: " + OIIO::geterror());
  ImageSpec spec(width, height, channels, type);
  if (ext == ".png") spec.attribute("png:compressionLevel", 3);
  if (ext == ".exr") spec.attribute("compression", "zip");
  // A fixed stamp: the same image must give the same bytes (OpenImageIO would write the time).
  spec.attribute("DateTime", "2000:01:01 00:00:00");
  if (!out->open(path, spec)) Fail(path, "cannot encode: " + out->geterror());
  if (!out->write_image(type, data)) Fail(path, "cannot encode: " + out->geterror());
  if (!out->close()) Fail(path, "cannot encode: " + out->geterror());
  WriteBinaryFile(path, bytes.data(), bytes.size());
}

}  // namespace

ColorImage ReadColorPng(const std::string& path, const ExpectedSize& expected) {
  auto in = Open(path, expected);
  const ImageSpec& spec = in->spec();
  if (spec.nchannels != 3 && spec.nchannels != 4)
    Fail(path, "color image must have 3 (RGB) or 4 (RGBA) channels, has " + std::to_string(spec.nchannels));
  if (spec.format != TypeDesc::UINT8) Fail(path, "color image must be 8-bit, is " + std::string(spec.format.c_str()));
  return ReadPixels<uint8_t, 3>(*in, path, TypeDesc::UINT8, spec.nchannels);
}

Depth16Image ReadUint16Png(const std::string& path, const ExpectedSize& expected) {
  auto in = Open(path, expected);
  const ImageSpec& spec = in->spec();
  if (spec.nchannels != 1)
    Fail(path, "depth image must have 1 channel, has " + std::to_string(spec.nchannels));
  if (spec.format != TypeDesc::UINT16)
    Fail(path, "depth image must be 16-bit, is " + std::string(spec.format.c_str()));
  return ReadPixels<uint16_t, 1>(*in, path, TypeDesc::UINT16, 1);
}

DepthImage ReadFloatExr(const std::string& path, const ExpectedSize& expected) {
  auto in = Open(path, expected);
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
