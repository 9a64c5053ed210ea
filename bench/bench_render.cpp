// cmx render on a standard-size scene: 640 x 480, ~20k model points (every 4th pixel),
// 120 frames, one interaction; all figures plus the 120-frame overlay sequence.
// Target: under 10 s on 2 cores (quote the median of the repetitions).
//   build/bench/bench_render --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// CMX_BENCH_RENDER_DIR=folder keeps the scene and the figures there for a look.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "render/figures.h"
#include "support/synthetic_run.h"

namespace {

struct Scene {
  std::string dir;
  bool keep = false;
  cmx::SyntheticRun truth;
  Scene() {
    if (const char* d = std::getenv("CMX_BENCH_RENDER_DIR")) {
      dir = d, keep = true;
      std::filesystem::create_directories(dir);
    } else {
      char pattern[] = "/tmp/cmx-bench-render-XXXXXX";
      dir = ::mkdtemp(pattern);
    }
    cmx::SyntheticRunSpec spec;
    spec.width = 640;
    spec.height = 480;
    spec.frames = 120;
    spec.pixel_stride = 4;
    spec.onset = 40;
    spec.offset = 80;
    truth = cmx::WriteSyntheticRun(dir + "/run", dir + "/seq", spec);
  }
  ~Scene() {
    if (!keep) std::filesystem::remove_all(dir);
  }
};

Scene& GetScene() {
  static Scene scene;
  return scene;
}

void BM_RenderRunStandardScene(benchmark::State& state) {
  Scene& s = GetScene();
  cmx::RenderOptions options;
  for (auto _ : state) {
    const cmx::RenderRunResult r = cmx::RenderRun(s.dir + "/run", s.dir + "/seq", s.dir + "/fig", options);
    benchmark::DoNotOptimize(r.files.size());
  }
  state.counters["points"] = s.truth.model_points;
  state.counters["frames"] = s.truth.frames;
}
BENCHMARK(BM_RenderRunStandardScene)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

void BM_RenderFiguresOnly(benchmark::State& state) {
  Scene& s = GetScene();
  cmx::RenderOptions options;
  options.overlay = false;
  for (auto _ : state) {
    const cmx::RenderRunResult r = cmx::RenderRun(s.dir + "/run", s.dir + "/seq", s.dir + "/fig_only", options);
    benchmark::DoNotOptimize(r.files.size());
  }
}
BENCHMARK(BM_RenderFiguresOnly)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
