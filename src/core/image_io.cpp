#include "core/image_io.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <png.h>

#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <unistd.h>
#include <utility>
#include <vector>

#include "core/fs.h"

namespace cmx {
namespace {

[[noreturn]] void Fail(const std::string& path, const std::string& what) { throw std::runtime_error(path + ": " + what); }

// Walks the chunk structure of a PNG (length, type, data, CRC) up to IEND without decoding.
// Finding a truncation here names where the file ends, before libpng decodes anything. Files
// that do not start with the PNG signature are refused by the reader.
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
// start with the EXR magic number are refused by OpenEXR.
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

// The header's size against the cap and the expected size, before any pixel buffer exists.
void CheckSize(const std::string& path, long long width, long long height, const ExpectedSize& expected) {
  const std::string size = std::to_string(width) + "x" + std::to_string(height);
  if (width <= 0 || height <= 0) Fail(path, "image has no pixels (" + size + ")");
  if (width > kMaxImageSide || height > kMaxImageSide || width * height > kMaxImagePixels)
    Fail(path, "image header claims " + size + " pixels, more than cmx reads (at most " + std::to_string(kMaxImageSide) +
                   " per side and " + std::to_string(kMaxImagePixels) + " pixels): corrupt or not a camera image");
  if (expected.width > 0 && (width != expected.width || height != expected.height))
    Fail(path, expected.image + " is " + size + " but " + expected.source + " is " + std::to_string(expected.width) + "x" +
                   std::to_string(expected.height));
}

// libpng reports errors through a callback that must not return: it jumps back to the setjmp in
// the function that called libpng, with the message kept here (no C++ object lives between).
struct PngError {
  std::jmp_buf jump;
  char message[256] = "";
};
void OnPngError(png_structp png, png_const_charp message) {
  auto* e = static_cast<PngError*>(png_get_error_ptr(png));
  std::snprintf(e->message, sizeof(e->message), "%s", message);
  std::longjmp(e->jump, 1);
}
void OnPngWarning(png_structp, png_const_charp) {}  // not on stderr: the reader decides

// What a decoded PNG holds: its size, channels after palette expansion, bit depth.
struct PngLayout {
  png_uint_32 width = 0, height = 0;
  int channels = 0, bit_depth = 0;
};

// Decodes `path` (a regular file whose chunks were checked) with libpng: the header, then
// check(layout) (which throws to refuse the image before any pixel is decoded), then the rows.
// 16-bit samples in host order, palette expanded to RGB, alpha dropped when `strip_alpha`.
template <class T, class Check>
std::vector<T> DecodePng(const std::string& path, bool strip_alpha, PngLayout* layout, Check check) {
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!file) Fail(path, "cannot open: " + std::string(std::strerror(errno)));
  unsigned char signature[8];
  if (std::fread(signature, 1, 8, file.get()) != 8 || png_sig_cmp(signature, 0, 8) != 0)
    Fail(path, "cannot read image (corrupt or not an image): not a PNG file");
  PngError error;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &error, OnPngError, OnPngWarning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!info) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    Fail(path, "cannot decode: out of memory");
  }
  std::vector<T> pixels;
  std::vector<png_bytep> rows;
  std::string refused;  // check()'s message, thrown once libpng's state is freed
  // Everything libpng may jump out of sits between setjmp and the end of this block; the
  // vectors above outlive the jump.
  if (setjmp(error.jump)) {
    png_destroy_read_struct(&png, &info, nullptr);
    Fail(path, std::string("corrupt or truncated image data: ") + error.message);
  }
  png_init_io(png, file.get());
  png_set_sig_bytes(png, 8);
  png_read_info(png, info);
  const int color_type = png_get_color_type(png, info);
  layout->width = png_get_image_width(png, info);
  layout->height = png_get_image_height(png, info);
  layout->bit_depth = color_type == PNG_COLOR_TYPE_PALETTE ? 8 : png_get_bit_depth(png, info);
  layout->channels = color_type == PNG_COLOR_TYPE_PALETTE ? 3 : png_get_channels(png, info);
  try {
    check(*layout);  // from the header alone: nothing is allocated for the pixels yet
  } catch (const std::exception& e) {
    refused = e.what();
  }
  if (refused.empty()) {
    if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
    if (strip_alpha && (color_type & PNG_COLOR_MASK_ALPHA)) png_set_strip_alpha(png);
    if (layout->bit_depth == 16) png_set_swap(png);
    png_set_interlace_handling(png);
    png_read_update_info(png, info);
    const size_t row_bytes = png_get_rowbytes(png, info);
    pixels.resize(row_bytes / sizeof(T) * layout->height);
    rows.resize(layout->height);
    for (png_uint_32 y = 0; y < layout->height; ++y)
      rows[y] = reinterpret_cast<png_bytep>(pixels.data()) + static_cast<size_t>(y) * row_bytes;
    png_read_image(png, rows.data());
    png_read_end(png, nullptr);
  }
  png_destroy_read_struct(&png, &info, nullptr);
  if (!refused.empty()) throw std::runtime_error(refused);
  return pixels;
}

// Encodes rows of `channels` samples of T (8 or 16 bits) as PNG in memory, then writes the bytes
// with a checked write through a temporary name: a full disk or a failed close is an error
// naming the file, never a short image. No time chunk: the same image gives the same bytes.
template <class T>
void EncodePng(const std::string& path, int width, int height, int channels, const T* data) {
  std::vector<unsigned char> bytes;
  PngError error;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, OnPngError, OnPngWarning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    Fail(path, "cannot encode: out of memory");
  }
  std::vector<png_bytep> rows(height);
  if (setjmp(error.jump)) {
    png_destroy_write_struct(&png, &info);
    Fail(path, std::string("cannot encode: ") + error.message);
  }
  png_set_write_fn(
      png, &bytes,
      [](png_structp p, png_bytep b, png_size_t n) {
        auto* out = static_cast<std::vector<unsigned char>*>(png_get_io_ptr(p));
        out->insert(out->end(), b, b + n);
      },
      [](png_structp) {});
  png_set_IHDR(png, info, width, height, 8 * sizeof(T), channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 3);
  png_write_info(png, info);
  if (sizeof(T) == 2) png_set_swap(png);
  for (int y = 0; y < height; ++y)
    rows[y] = reinterpret_cast<png_bytep>(const_cast<T*>(data + static_cast<size_t>(y) * width * channels));
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  WriteBinaryFile(path, bytes.data(), bytes.size());
}

// OpenEXR's output to memory (the file is then written as the PNGs are).
class MemoryOStream : public Imf::OStream {
 public:
  MemoryOStream() : Imf::OStream("memory") {}
  void write(const char c[], int n) override {
    if (at_ + static_cast<size_t>(n) > bytes_.size()) bytes_.resize(at_ + n);
    std::memcpy(bytes_.data() + at_, c, n);
    at_ += n;
  }
  uint64_t tellp() override { return at_; }
  void seekp(uint64_t pos) override { at_ = pos; }
  const std::vector<char>& bytes() const { return bytes_; }

 private:
  std::vector<char> bytes_;
  size_t at_ = 0;
};

void OpenForReading(const std::string& path) {
  RequireRegularFile(path);  // a FIFO would block the decoder forever
  CheckPngChunks(path);
  CheckExrHeader(path);
}

}  // namespace

ColorImage ReadColorPng(const std::string& path, const ExpectedSize& expected) {
  OpenForReading(path);
  PngLayout layout;
  std::vector<uint8_t> rgb = DecodePng<uint8_t>(path, true, &layout, [&](const PngLayout& l) {
    CheckSize(path, l.width, l.height, expected);
    if (l.channels != 3 && l.channels != 4)
      Fail(path, "color image must have 3 (RGB) or 4 (RGBA) channels, has " + std::to_string(l.channels));
    if (l.bit_depth != 8) Fail(path, "color image must be 8-bit, is " + std::to_string(l.bit_depth) + "-bit");
  });
  ColorImage image;  // the decoded rows as they are: no second buffer
  image.width = static_cast<int>(layout.width);
  image.height = static_cast<int>(layout.height);
  image.data = std::move(rgb);
  return image;
}

Depth16Image ReadUint16Png(const std::string& path, const ExpectedSize& expected) {
  OpenForReading(path);
  PngLayout layout;
  std::vector<uint16_t> depth = DecodePng<uint16_t>(path, false, &layout, [&](const PngLayout& l) {
    CheckSize(path, l.width, l.height, expected);
    if (l.channels != 1) Fail(path, "depth image must have 1 channel, has " + std::to_string(l.channels));
    if (l.bit_depth != 16) Fail(path, "depth image must be 16-bit, is " + std::to_string(l.bit_depth) + "-bit");
  });
  Depth16Image image;
  image.width = static_cast<int>(layout.width);
  image.height = static_cast<int>(layout.height);
  image.data = std::move(depth);
  return image;
}

DepthImage ReadFloatExr(const std::string& path, const ExpectedSize& expected) {
  OpenForReading(path);
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i window = file.header().dataWindow();
    const long long width = static_cast<long long>(window.max.x) - window.min.x + 1;
    const long long height = static_cast<long long>(window.max.y) - window.min.y + 1;
    CheckSize(path, width, height, expected);
    const Imf::ChannelList& channels = file.header().channels();
    int count = 0;
    for (auto c = channels.begin(); c != channels.end(); ++c) ++count;
    if (count != 1) Fail(path, "depth EXR must have 1 channel, has " + std::to_string(count));
    DepthImage image(static_cast<int>(width), static_cast<int>(height));
    Imf::FrameBuffer frame;
    // The slice addresses pixels by their data-window coordinates (OpenEXR offsets the pointer).
    frame.insert(channels.begin().name(), Imf::Slice::Make(Imf::FLOAT, image.data.data(), window));
    file.setFrameBuffer(frame);
    file.readPixels(window.min.y, window.max.y);
    return image;
  } catch (const std::runtime_error& e) {
    if (std::string(e.what()).rfind(path + ": ", 0) == 0) throw;  // cmx's own message
    Fail(path, std::string("cannot read image (corrupt or not an image): ") + e.what());
  } catch (const std::exception& e) {
    Fail(path, std::string("cannot read image (corrupt or not an image): ") + e.what());
  }
}

void WriteColorPng(const std::string& path, const ColorImage& image) {
  EncodePng(path, image.width, image.height, 3, image.data.data());
}
void WriteUint16Png(const std::string& path, const Depth16Image& image) {
  EncodePng(path, image.width, image.height, 1, image.data.data());
}
void WriteFloatExr(const std::string& path, const DepthImage& image) {
  MemoryOStream stream;
  try {
    Imf::Header header(image.width, image.height);
    header.compression() = Imf::ZIP_COMPRESSION;
    header.channels().insert("Y", Imf::Channel(Imf::FLOAT));
    Imf::OutputFile out(stream, header);
    Imf::FrameBuffer frame;
    frame.insert("Y", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(image.data.data())), sizeof(float),
                                 static_cast<size_t>(image.width) * sizeof(float)));
    out.setFrameBuffer(frame);
    out.writePixels(image.height);
  } catch (const std::exception& e) {
    Fail(path, std::string("cannot encode: ") + e.what());
  }
  WriteBinaryFile(path, stream.bytes().data(), stream.bytes().size());
}

}  // namespace cmx
