// Scene-flow files (.sflow): header (width, height, channels) and the data size it implies.
#include <exception>

#include "core/scene_flow.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = cmx::fuzz::WriteInput("flow.sflow", data, size);
  try {
    cmx::ReadSceneFlow(path);
  } catch (const std::exception&) {
  }
  return 0;
}
