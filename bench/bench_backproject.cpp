// Back-projection plus normals of one 640x480 frame (issue 2 target: <= 5 ms on one core);
// `filter`: the bilateral depth filter's half-width in pixels (depth_filter_radius = filter / fx; 0 = off).
#include <benchmark/benchmark.h>
#include <omp.h>

#include <cmath>

#include "core/backproject.h"

namespace {

cmx::RgbdFrame SlantedPlaneFrame(const cmx::Camera& cam) {
  cmx::RgbdFrame f;
  f.depth = cmx::DepthImage(cam.width, cam.height);
  f.color = cmx::ColorImage(cam.width, cam.height, 128);
  // A plane tilted 30 degrees, 1.5 m away at the centre.
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const double x = (u - cam.cx) / cam.fx, y = (v - cam.cy) / cam.fy;
      const double nz = std::cos(0.5236), nx = std::sin(0.5236);
      *f.depth.at(u, v) = static_cast<float>(1.5 * nz / (nx * x + nz));
      (void)y;
    }
  return f;
}

void BM_BackProjectImageNormals(benchmark::State& state) {
  omp_set_num_threads(static_cast<int>(state.range(0)));
  const cmx::Camera cam;
  const cmx::RgbdFrame frame = SlantedPlaneFrame(cam);
  cmx::BackProjectOptions options;
  options.depth_filter_radius = static_cast<double>(state.range(1)) / cam.fx;
  options.depth_filter_min_noise = 0;  // the plane is noise-free: filter it anyway
  size_t n = 0;
  cmx::PointCloud cloud;  // reused across frames, as in tracking
  for (auto _ : state) {
    cmx::BackProjectFrameInto(frame, cam, options, &cloud);
    n = cloud.size();
    benchmark::DoNotOptimize(cloud.points.data());
  }
  state.counters["points"] = static_cast<double>(n);
}
BENCHMARK(BM_BackProjectImageNormals)
    ->ArgNames({"threads", "filter"})
    ->Args({1, 0})
    ->Args({2, 0})
    ->Args({1, 3})
    ->Args({2, 3})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
