// model.ply: the header (format, elements, property types and order) and the vertex data.
#include <exception>

#include "core/ply.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = cmx::fuzz::WriteInput("model.ply", data, size);
  std::vector<uint8_t> labels;
  try {
    cmx::ReadPly(path, &labels);
  } catch (const std::exception&) {
  }
  return 0;
}
