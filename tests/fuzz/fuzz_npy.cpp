// .npy arrays (trajectories.npy, labels.npy): magic, header length, dtype, shape, data size.
#include <exception>

#include "core/npy.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = cmx::fuzz::WriteInput("array.npy", data, size);
  try {
    cmx::ReadNpy(path);
  } catch (const std::exception&) {
  }
  return 0;
}
