// One frame's non-rigid registration (issue 4 target: 20k model points, 2 threads, <= 50 ms per
// frame at the door test's accuracy). Scene: a door opening 1.5 degrees per frame beside a static
// wall, floor and background, ray-cast analytically into a 640x480 Kinect frame. The model is
// the frame-0 render subsampled (stride 8 / 4 / 2: about 5k / 20k / 77k points). Each timed
// registration is the tracker's step for frame 2: model state after frame 1, from zero as
// `cmx run` tracks (`warm` 0) or started from frame 1's motion again (`warm` 1: a start near the
// solution, as a good initialization gives), with the camera set as the tracker sets it
// (visibility test). `icp` and `cg`: the
// solver's budget per frame (max_icp_iterations, max_cg_iterations; defaults 5 and 10), for the
// speed-accuracy trade-off; `node_mm`: nonrigid.node_spacing in mm (0: one transform per point,
// the paper; else the deformation graph).
#include <benchmark/benchmark.h>
#include <omp.h>

#include <cmath>
#include <map>
#include <memory>
#include <tuple>

#include "registration/nonrigid_icp.h"
#include "tests/registration_test_scene.h"

namespace {

using namespace cmx;
constexpr double kStep = 1.5 * M_PI / 180.0;

struct Setup {
  testscene::Rendered model;
  PointCloud frame2;
  PointCloud state1;
  std::vector<Vector6d> warm;
  std::unique_ptr<NonRigidIcp> icp;
};

// frame_stride: every pixel (307k points) or every 2nd, as `cmx run` back-projects its frames
// (frames.pixel_stride = 2, 77k points).
Setup& GetSetup(int stride, int frame_stride, int icp, int cg, int node_mm) {
  static std::map<std::tuple<int, int, int, int, int>, std::unique_ptr<Setup>> cache;
  auto& s = cache[{stride, frame_stride, icp, cg, node_mm}];
  if (s) return *s;
  s = std::make_unique<Setup>();
  const Camera cam;  // 640x480, fx 525
  s->model = testscene::Render(testscene::DoorScene(0.0), cam, stride);
  const PointCloud frame1 = testscene::Render(testscene::DoorScene(kStep), cam, frame_stride).cloud;
  s->frame2 = testscene::Render(testscene::DoorScene(2 * kStep), cam, frame_stride).cloud;
  NonRigidIcpOptions options;
  options.max_icp_iterations = icp;
  options.max_cg_iterations = cg;
  options.node_spacing = 1e-3 * node_mm;
  s->icp = std::make_unique<NonRigidIcp>(s->model.cloud, options);
  s->icp->SetCamera(cam, frame_stride);
  const NonRigidIcpResult r1 = s->icp->Register(s->model.cloud, frame1);
  s->state1 = s->model.cloud;
  for (size_t i = 0; i < s->state1.size(); ++i) {
    s->state1.points[i] = r1.warped_points[i];
    s->state1.normals[i] = r1.warped_normals[i];
  }
  // Frame 1's motion again (constant velocity): same rotation, displacement R d.
  s->warm = r1.parameters;
  for (auto& p : s->warm) p.tail<3>() = EulerToRotation(p[0], p[1], p[2]) * p.tail<3>();
  return *s;
}

void BM_NonRigidFrame(benchmark::State& state) {
  const int stride = static_cast<int>(state.range(0));
  omp_set_num_threads(static_cast<int>(state.range(1)));
  Setup& s = GetSetup(stride, static_cast<int>(state.range(2)), static_cast<int>(state.range(3)),
                      static_cast<int>(state.range(4)), static_cast<int>(state.range(6)));
  NonRigidIcpResult r;
  std::vector<double> t_index, t_corr, t_asm, t_coarse, t_cg;
  for (auto _ : state) {
    r = s.icp->Register(s.state1, s.frame2, state.range(5) ? s.warm : std::vector<Vector6d>{});
    t_index.push_back(r.seconds_index);
    t_corr.push_back(r.seconds_correspondences);
    t_asm.push_back(r.seconds_assembly);
    t_coarse.push_back(r.seconds_coarse);
    t_cg.push_back(r.seconds_cg);
  }
  // End-point error against the truth (door panel, wall), as in the door test.
  std::vector<double> door, wall;
  const Eigen::Isometry3d T = testscene::DoorMotion(2 * kStep);
  for (size_t i = 0; i < s.model.cloud.size(); ++i) {
    const Eigen::Vector3d p = s.model.cloud.points[i].cast<double>();
    if (s.model.ids[i] == testscene::kDoor) door.push_back(1e3 * (r.warped_points[i].cast<double>() - T * p).norm());
    if (s.model.ids[i] == testscene::kWall) wall.push_back(1e3 * (r.warped_points[i].cast<double>() - p).norm());
  }
  state.counters["points"] = static_cast<double>(s.model.cloud.size());
  state.counters["graph_vertices"] = static_cast<double>(s.icp->graph().points);
  state.counters["frame_points"] = static_cast<double>(s.frame2.size());
  state.counters["door_epe_median_mm"] = testscene::Median(door);
  state.counters["wall_drift_max_mm"] = testscene::Percentile(wall, 1.0);
  state.counters["gn"] = r.gauss_newton_iterations;
  state.counters["icp"] = r.icp_iterations;
  state.counters["cg"] = r.cg_iterations;
  state.counters["cg_rel"] = r.cg_relative_residual;
  state.counters["ms_index"] = 1e3 * testscene::Median(t_index);
  state.counters["ms_corr"] = 1e3 * testscene::Median(t_corr);
  state.counters["ms_assembly"] = 1e3 * testscene::Median(t_asm);
  state.counters["ms_coarse"] = 1e3 * testscene::Median(t_coarse);
  state.counters["ms_cg"] = 1e3 * testscene::Median(t_cg);
}
BENCHMARK(BM_NonRigidFrame)
    ->ArgNames({"stride", "threads", "frame_stride", "icp", "cg", "warm", "node_mm"})
    ->Args({8, 1, 1, 5, 10, 1, 0})
    ->Args({8, 2, 1, 5, 10, 1, 0})
    ->Args({4, 1, 1, 5, 10, 1, 0})
    ->Args({4, 2, 1, 5, 10, 1, 0})
    ->Args({4, 1, 2, 5, 10, 1, 0})
    ->Args({4, 2, 2, 5, 10, 1, 0})
    ->Args({2, 1, 1, 5, 10, 1, 0})
    ->Args({2, 2, 1, 5, 10, 1, 0})
    // As `cmx run` tracks: no warm start (frame_stride 2 with the scaling rows below).
    ->Args({4, 1, 1, 5, 10, 0, 0})
    ->Args({4, 2, 1, 5, 10, 0, 0})
    // The budget: fewer correspondence updates and CG iterations (20k points, 2 threads).
    ->Args({4, 2, 1, 3, 10, 1, 0})
    ->Args({4, 2, 1, 2, 10, 1, 0})
    ->Args({4, 2, 1, 5, 5, 1, 0})
    ->Args({4, 2, 1, 3, 5, 1, 0})
    ->Args({4, 2, 1, 2, 5, 1, 0})
    // As `cmx run` tracks (frames every 2nd pixel, no warm start): the scaling of both modes with
    // the model (5k, 20k, 77k, 307k points) and, at 20k, with the nodes (spacing 20, 30, 50 mm).
    ->Args({8, 2, 2, 5, 10, 0, 0})
    ->Args({4, 2, 2, 5, 10, 0, 0})
    ->Args({2, 2, 2, 5, 10, 0, 0})
    ->Args({1, 2, 2, 5, 10, 0, 0})
    ->Args({8, 2, 2, 5, 10, 0, 20})
    ->Args({4, 2, 2, 5, 10, 0, 20})
    ->Args({2, 2, 2, 5, 10, 0, 20})
    ->Args({1, 2, 2, 5, 10, 0, 20})
    ->Args({4, 2, 2, 5, 10, 0, 30})
    ->Args({4, 2, 2, 5, 10, 0, 50})
    ->Args({4, 1, 2, 5, 10, 0, 0})
    ->Args({4, 1, 2, 5, 10, 0, 20})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
