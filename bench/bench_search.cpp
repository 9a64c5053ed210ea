// Nearest-point searches of the registrations on one 640x480 frame (every 2nd pixel, as the
// pipeline back-projects): the frame's pixel grid (`PixelGridNearest`, what the non-rigid pairs
// and the object ICP use) against the kd-tree. Queries are frame points moved 1-5 mm in random
// directions (a model near its frame's surface), within 3 cm (the non-rigid gate); `k` 1 is
// Nearest, 8 the candidates the pair search falls back to when the nearest faces away.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "core/backproject.h"
#include "core/point_kdtree.h"
#include "registration/pixel_grid_nearest.h"

namespace {

constexpr float kGate = 0.03f;

// A plane tilted 30 degrees, 1.5 m away at the centre, with 3 mm of depth noise (fixed seed).
struct SearchScene {
  cmx::Camera camera;
  cmx::PointCloud frame;
  std::vector<Eigen::Vector3f> queries;
  SearchScene() {
    cmx::RgbdFrame f;
    f.depth = cmx::DepthImage(camera.width, camera.height);
    f.color = cmx::ColorImage(camera.width, camera.height, 128);
    std::mt19937 rng(7);
    std::normal_distribution<float> noise(0.f, 0.003f);
    for (int v = 0; v < camera.height; ++v)
      for (int u = 0; u < camera.width; ++u) {
        const double x = (u - camera.cx) / camera.fx;
        const double nz = std::cos(0.5236), nx = std::sin(0.5236);
        *f.depth.at(u, v) = static_cast<float>(1.5 * nz / (nx * x + nz)) + noise(rng);
      }
    cmx::BackProjectOptions options;
    options.pixel_stride = 2;
    options.depth_filter_radius = 0;
    frame = cmx::BackProjectFrame(f, camera, options);
    std::uniform_real_distribution<float> unit(-1.f, 1.f), length(0.001f, 0.005f);
    for (size_t i = 0; i < frame.size(); i += 4) {
      const Eigen::Vector3f d(unit(rng), unit(rng), unit(rng));
      queries.push_back(frame.points[i] + length(rng) * d.normalized());
    }
  }
};

const SearchScene& Scene() {
  static const SearchScene scene;
  return scene;
}

template <class Search>
void RunQueries(benchmark::State& state, const Search& search) {
  const SearchScene& s = Scene();
  const int k = static_cast<int>(state.range(0));
  int idx[8];
  float d2[8];
  long found = 0;
  for (auto _ : state) {
    found = 0;
    for (const Eigen::Vector3f& q : s.queries) {
      if (k == 1) {
        found += search.Nearest(q, kGate * kGate) >= 0;
      } else {
        const int n = search.Knn(q, k, idx, d2);
        for (int c = 0; c < n && d2[c] < kGate * kGate; ++c) ++found;
      }
    }
    benchmark::DoNotOptimize(found);
  }
  state.counters["queries"] = static_cast<double>(s.queries.size());
  state.counters["found"] = static_cast<double>(found);
  state.counters["s_per_query"] = benchmark::Counter(static_cast<double>(s.queries.size()),
                                                      benchmark::Counter::kIsIterationInvariantRate |
                                                          benchmark::Counter::kInvert);
}

// The grid's Knn takes the gate as its bound; the kd-tree's is filtered after (as the pair
// search does), so both count the same pairs.
struct GridSearch {
  const cmx::PixelGridNearest& grid;
  int Nearest(const Eigen::Vector3f& q, float max_d2) const { return grid.Nearest(q, max_d2); }
  int Knn(const Eigen::Vector3f& q, int k, int* idx, float* d2) const { return grid.Knn(q, k, kGate * kGate, idx, d2); }
};

void BM_PixelGridSearch(benchmark::State& state) {
  const cmx::PixelGridNearest grid(Scene().frame, Scene().camera);
  RunQueries(state, GridSearch{grid});
}
BENCHMARK(BM_PixelGridSearch)->ArgName("k")->Arg(1)->Arg(8)->Unit(benchmark::kMillisecond);

void BM_KdTreeSearch(benchmark::State& state) {
  const cmx::PointKdTree tree(Scene().frame.points);
  RunQueries(state, tree);
}
BENCHMARK(BM_KdTreeSearch)->ArgName("k")->Arg(1)->Arg(8)->Unit(benchmark::kMillisecond);

// Building the grid for a frame (once per frame and registration).
void BM_PixelGridBuild(benchmark::State& state) {
  for (auto _ : state) {
    const cmx::PixelGridNearest grid(Scene().frame, Scene().camera);
    benchmark::DoNotOptimize(&grid);
  }
}
BENCHMARK(BM_PixelGridBuild)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
