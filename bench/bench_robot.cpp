// Robot stage: handle detection on a ray-cast door (640x480, image normals) and the articulation
// fit of a hinge pose series. Medians: --benchmark_repetitions=5 --benchmark_report_aggregates_only.
#include <benchmark/benchmark.h>

#include "robot/articulation.h"
#include "robot/grasp_primitive.h"
#include "tests/robot_render_scene.h"

namespace {

void BM_DetectHandleRenderedDoor(benchmark::State& state) {
  const cmx::robot_test::RenderedDoor d = cmx::robot_test::RenderDoor(state.range(0) != 0);
  for (auto _ : state) {
    benchmark::DoNotOptimize(cmx::DetectHandle(d.points, d.normals, d.contact, cmx::RobotOptions{}));
  }
  state.counters["points"] = static_cast<double>(d.points.size());
}
BENCHMARK(BM_DetectHandleRenderedDoor)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_FitArticulationHinge(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const Eigen::Vector3d w = Eigen::Vector3d(0.1, -1, 0.05).normalized(), c(0.4, 0.1, 1.6);
  std::vector<Eigen::Isometry3d> motions;
  for (int t = 0; t < n; ++t) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(0.8 * t / (n - 1.0), w).toRotationMatrix();
    T.translation() = c - T.linear() * c;
    motions.push_back(T);
  }
  const Eigen::Vector3d ref = c + 0.7 * w.unitOrthogonal();
  for (auto _ : state) benchmark::DoNotOptimize(cmx::FitArticulation(motions, ref, cmx::RobotOptions{}));
}
BENCHMARK(BM_FitArticulationHinge)->Arg(60)->Arg(300)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
