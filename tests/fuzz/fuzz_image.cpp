// The image readers (PNG through libpng, EXR through OpenEXR): header checks before allocation,
// channel and depth checks, truncated data. The first byte picks the reader and the expected size.
#include <exception>

#include "core/image_io.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string path = cmx::fuzz::WriteInput(data[0] & 4 ? "image.exr" : "image.png", data + 1, size - 1);
  cmx::ExpectedSize expected;
  if (data[0] & 8) expected.width = 64, expected.height = 48;  // as the sequence reader does
  try {
    switch (data[0] & 3) {
      case 0: cmx::ReadColorPng(path, expected); break;
      case 1: cmx::ReadUint16Png(path, expected); break;
      default: cmx::ReadFloatExr(path, expected); break;
    }
  } catch (const std::exception&) {
  }
  return 0;
}
