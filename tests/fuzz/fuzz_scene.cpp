// Scene files (scenes/*.json): JSON, duplicate keys, then BuildScene's strict field reading
// (types, ranges, unknown keys, part references) up to the meshes; the timeline and the
// geometric checks (seconds per scene under the sanitizers) are left to the unit tests.
#include <exception>

#include "core/fs.h"
#include "fuzz_input.h"
#include "synth/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = cmx::fuzz::WriteInput("scene.json", data, size);
  try {
    const cmx::Json scene = cmx::ReadJsonFile(path);
    cmx::synth::BuildScene(scene, path, /*fields_only=*/true);
  } catch (const std::exception&) {
  }
  return 0;
}
