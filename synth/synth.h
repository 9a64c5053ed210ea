#pragma once
// The synthetic RGBD generator's entry points (used by `cmx synth`, `cmx demo`, tests, benches).
//   Json scene = LoadSceneFile("scenes/drawer_open.json");
//   ApplySceneOverride(scene, "image_scale=0.25");   // optional, as `--set scene.image_scale=0.25`
//   SynthesizeScene(scene, "SEQ", 2, "scenes/drawer_open.json");
// SEQ/ is a TUM RGB-D sequence plus SEQ/groundtruth/ (parts.json, labels/, depth/, camera.json,
// interactions.json, scene.json = the effective scene), written atomically.
#include <string>
#include <vector>

#include "core/options.h"
#include "synth/scene.h"

namespace cmx::synth {

/// Options of the generator itself (stage "synth"); the scene is a separate file.
struct SynthOptions {
  int threads = 0;              ///< OpenMP threads for rendering (0 = all cores)
  bool groundtruth = true;      ///< write SEQ/groundtruth/
  /// Also write SEQ/groundtruth/scene_flow/NNNNNN.sflow: each pixel's motion from frame N to N+1
  /// (core/scene_flow.h; 3.7 MB a frame at 640x480, so only on request).
  bool scene_flow = false;
  /// Also the scene flow between chosen frames: pairs a,b,c,d,... write
  /// SEQ/groundtruth/scene_flow/AAAAAA_BBBBBB.sflow (a -> b, c -> d, ...).
  std::vector<int> scene_flow_pairs;

  template <class F>
  void ForEachField(F&& f) {
    f("threads", threads, "OpenMP threads for rendering, in [0, hardware threads] (0 = all cores)");
    f("groundtruth", groundtruth, "write SEQ/groundtruth/ (labels, exact depth, poses, interactions)");
    f("scene_flow", scene_flow, "with groundtruth: also the true scene flow from each frame to the next (groundtruth/scene_flow/)");
    f("scene_flow_pairs", scene_flow_pairs, "with groundtruth: the true scene flow between frame pairs a,b,c,d,... (a -> b, c -> d)");
  }
  void Check() const;
};

/// Reads a scene file as JSON; a key that appears twice in one object (e.g. two "seed"s) is an
/// error naming the file. Validation happens in BuildScene / SynthesizeScene.
Json LoadSceneFile(const std::string& path);

/// Applies one override "path.to.field=value" (as given after `--set scene.`): the value is
/// parsed like the existing field (number, bool, string, [x,y,z] or "x,y,z" lists) or as JSON.
/// Array elements are addressed by index ("clutter.0.position=0.1,0.2,0").
void ApplySceneOverride(Json& scene, const std::string& assignment);

struct SynthSummary {
  int frames = 0;
  double seconds = 0;         ///< wall time of the whole synthesis
  double render_seconds = 0;  ///< of which ray casting + noise
  double max_step_m = 0;      ///< largest per-frame vertex displacement
  double start_clearance_m = 0;
  std::vector<std::pair<int, int>> contacts;  ///< [onset, offset] per interaction
};

/// Builds, renders and writes the scene into out_dir (core/output_dir.h: checked before the
/// rendering, swapped in atomically; `force` replaces a folder that is not a cmx sequence).
/// Throws naming `source` on an invalid scene.
SynthSummary SynthesizeScene(const Json& scene, const std::string& out_dir, int threads,
                             const std::string& source = "scene", const SynthOptions& options = {}, bool force = false);

/// SEQ/groundtruth/poses/part_<id>_<name>.txt: the TUM trajectory of a part in the camera frame
/// (T_cam_part per frame), written beside parts.json; characters of the name other than letters,
/// digits, '_' and '-' become '_'. `groundtruth`: the SEQ/groundtruth folder.
std::string PartPosesPath(const std::string& groundtruth, int id, const std::string& name);

/// LoadSceneFile(path), then ApplySceneOverride for each override ("frames=40", ...), then
/// SynthesizeScene. The convenience entry point for tests, `cmx demo` and the pipeline tests.
SynthSummary SynthesizeSceneFile(const std::string& path, const std::string& out_dir, int threads,
                                 const std::vector<std::string>& overrides = {}, const SynthOptions& options = {});

}  // namespace cmx::synth
