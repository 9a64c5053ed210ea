// Generator speed: one 640x480 frame (depth, color, labels) of a standard scene, and a whole
// standard scene through SynthesizeScene (render + PNG/EXR writing). Targets: >= 60 frames/s
// on 2 threads for the frame; < 10 s for `cmx synth` of a standard scene.
//   build/bench/bench_synth --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <filesystem>

#include "synth/noise.h"
#include "synth/raycaster.h"
#include "synth/synth.h"

namespace {

using namespace cmx::synth;

std::string ScenePath(const std::string& name) { return std::string(CMX_SOURCE_DIR) + "/scenes/" + name + ".json"; }

const SceneModel& Model(const std::string& name) {
  static std::map<std::string, SceneModel> cache;
  auto it = cache.find(name);
  if (it == cache.end()) it = cache.emplace(name, BuildScene(LoadSceneFile(ScenePath(name)), name)).first;
  return it->second;
}

// One frame: ray casting, labels, exact depth, shaded color. Alternates frames so the instance
// transforms are updated and the top-level BVH rebuilt each time, as in a sequence.
void BM_RenderFrame(benchmark::State& state, const std::string& scene, bool kinect) {
  const SceneModel& m = Model(scene);
  const RayCaster caster(m);
  const int threads = static_cast<int>(state.range(0));
  int frame = 0;
  for (auto _ : state) {
    FrameRender r = caster.Render(frame, threads);
    if (kinect) {
      cmx::DepthImage d = ApplyKinectDepthNoise(r.depth, r.cos_incidence, m.camera, m.seed, frame, threads);
      ApplyColorNoise(r.color, m.seed, frame, threads, 2.0);
      benchmark::DoNotOptimize(d.data.data());
    }
    benchmark::DoNotOptimize(r.depth.data.data());
    frame = (frame + 1) % m.frames;
  }
  state.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK_CAPTURE(BM_RenderFrame, drawer, std::string("drawer_open"), false)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderFrame, door, std::string("door_open"), false)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderFrame, pitcher, std::string("pitcher_flip"), false)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderFrame, drawer_kinect, std::string("drawer_open"), true)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// The scene model: parsing, meshes, poses, contact truth (hand-handle distances per frame).
void BM_BuildScene(benchmark::State& state) {
  const cmx::Json scene = LoadSceneFile(ScenePath("pitcher_flip"));
  for (auto _ : state) benchmark::DoNotOptimize(BuildScene(scene, "pitcher_flip").frames);
}
BENCHMARK(BM_BuildScene)->Unit(benchmark::kMillisecond)->UseRealTime();

// The whole `cmx synth` of a standard scene (2 threads), files included.
void BM_SynthesizeScene(benchmark::State& state, const std::string& scene) {
  const cmx::Json j = LoadSceneFile(ScenePath(scene));
  const std::string out = std::filesystem::temp_directory_path().string() + "/cmx_bench_synth_" + scene;
  for (auto _ : state) benchmark::DoNotOptimize(SynthesizeScene(j, out, 2, scene).frames);
  std::filesystem::remove_all(out);
}
BENCHMARK_CAPTURE(BM_SynthesizeScene, drawer, std::string("drawer_open"))->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);
BENCHMARK_CAPTURE(BM_SynthesizeScene, pitcher, std::string("pitcher_flip"))->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
