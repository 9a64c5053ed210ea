// camera.json: JSON syntax, duplicate keys, types, integer ranges, intrinsics checks.
#include <exception>

#include "core/camera.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = cmx::fuzz::WriteInput("camera.json", data, size);
  try {
    cmx::ReadCameraJson(path);
  } catch (const std::exception&) {
  }
  return 0;
}
