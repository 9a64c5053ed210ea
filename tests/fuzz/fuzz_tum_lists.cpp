// The TUM list files of a sequence (associations.txt, or rgb.txt + depth.txt paired by time):
// a folder with a valid camera.json and two tiny frames, the fuzzed text as the list. The first
// byte picks which list it is.
#include <exception>
#include <filesystem>

#include "core/camera.h"
#include "core/image_io.h"
#include "core/sequence.h"
#include "fuzz_input.h"

namespace {

const std::string& Sequence() {
  static const std::string dir = [] {
    const std::string d = cmx::fuzz::Folder() + "/seq";
    std::filesystem::create_directories(d + "/rgb");
    std::filesystem::create_directories(d + "/depth");
    cmx::Camera c;
    c.width = 4, c.height = 3, c.fx = c.fy = 5, c.cx = 1.5, c.cy = 1, c.depth_scale = 1000;
    cmx::WriteCameraJson(d + "/camera.json", c);
    for (const char* stem : {"1.000000", "2.000000"}) {
      cmx::WriteColorPng(d + "/rgb/" + stem + ".png", cmx::ColorImage(4, 3));
      cmx::WriteUint16Png(d + "/depth/" + stem + ".png", cmx::Depth16Image(4, 3));
    }
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string& seq = Sequence();
  std::error_code ec;
  for (const char* f : {"associations.txt", "rgb.txt", "depth.txt"}) std::filesystem::remove(seq + "/" + f, ec);
  if (data[0] & 1) {
    cmx::fuzz::WriteInput("seq/associations.txt", data + 1, size - 1);
  } else {
    // The same text as both lists: timestamps pair with themselves, names must exist.
    cmx::fuzz::WriteInput("seq/rgb.txt", data + 1, size - 1);
    cmx::fuzz::WriteInput("seq/depth.txt", data + 1, size - 1);
  }
  try {
    const cmx::RgbdSequenceReader reader(seq);
    if (reader.size() > 0) reader.ReadFrame(0);
  } catch (const std::exception&) {
  }
  return 0;
}
