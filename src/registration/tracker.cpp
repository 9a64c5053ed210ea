#include "registration/tracker.h"

#include <stdexcept>
#include <string>

#include "core/log.h"

namespace cmx {
namespace {

TrackingResult Track(const std::function<PointCloud(int, double*, double*)>& next, int first_frame, int last_frame,
                     const PointCloud& model, const NonRigidIcpOptions& options, const TrackingCallback& callback,
                     const Camera* camera = nullptr, int pixel_stride = 1) {
  options.Check();
  if (first_frame < 0 || last_frame < first_frame) {
    throw std::invalid_argument("tracking: bad frame range [" + std::to_string(first_frame) + ", " +
                                std::to_string(last_frame) + "]");
  }
  NonRigidIcp icp(model, options);
  if (camera) icp.SetCamera(*camera, pixel_stride);
  const int n = static_cast<int>(model.size());
  const int frames = last_frame - first_frame + 1;
  TrackingResult out;
  out.first_frame = first_frame;
  out.last_frame = last_frame;
  out.trajectories = PointTrajectories(frames, n);
  for (int i = 0; i < n; ++i) out.trajectories.at(0, i) = model.points[i];
  out.T_last_first.assign(n, Eigen::Isometry3f::Identity());
  std::vector<Eigen::Isometry3d> T_acc(n, Eigen::Isometry3d::Identity());

  PointCloud state = model;  // the model in its previous state (points, normals; colors stay)
  std::vector<Vector6d> initial;
  std::vector<Vector6d> last_params;
  std::vector<char> edge_cut(icp.graph().edges(), 0);
  for (int f = first_frame + 1; f <= last_frame; ++f) {
    FrameDiagnostics d;
    d.frame = f;
    Stopwatch sw;
    const PointCloud frame = next(f, &d.timestamp, &d.seconds_frame);
    d.frame_points = static_cast<int>(frame.size());
    // Warm start: the previous frame's motion again (constant velocity). The same transform
    // T(p) = R (p - x_old) + x_old + d about the new state point x_new = x_old + d has
    // displacement R d.
    initial.clear();
    if (options.warm_start && !last_params.empty()) {
      initial.resize(n);
      for (int i = 0; i < n; ++i) {
        const Eigen::Matrix3d R = EulerToRotation(last_params[i][0], last_params[i][1], last_params[i][2]);
        initial[i] = last_params[i];
        initial[i].tail<3>() = R * last_params[i].tail<3>();
      }
    }
    NonRigidIcpResult r;
    try {
      r = icp.Register(state, frame, initial);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("tracking frame " + std::to_string(f) + ": " + e.what());
    }
    for (int i = 0; i < n; ++i) {
      state.points[i] = r.warped_points[i];
      state.normals[i] = r.warped_normals[i].normalized();
      T_acc[i] = r.transforms[i].cast<double>() * T_acc[i];
      out.trajectories.at(f - first_frame, i) = r.warped_points[i];
    }
    last_params = r.parameters;
    if (options.tear_distance > 0) {
      // Where the motion so far tears the model (a panel swinging away from its wall), the
      // edges across the tear go for good (once torn, always torn).
      const StiffnessGraph& g = icp.graph();
      const double limit = options.tear_distance;
#pragma omp parallel for schedule(static)
      for (int e = 0; e < static_cast<int>(g.edges()); ++e) {
        if (edge_cut[e]) continue;  // once torn, always torn
        const int a = g.edge_i[e], b = g.edge_j[e];
        const Eigen::Vector3d mid = 0.5 * (model.points[a] + model.points[b]).cast<double>();
        if ((T_acc[a] * mid - T_acc[b] * mid).norm() > limit) edge_cut[e] = 1;
      }
      icp.TearEdges(edge_cut);
    }
    d.correspondences = r.correspondences;
    d.icp_iterations = r.icp_iterations;
    d.catch_up_iterations = r.catch_up_iterations;
    d.gauss_newton_iterations = r.gauss_newton_iterations;
    d.cg_iterations = r.cg_iterations;
    for (const auto& it : r.iterations) d.max_cg_iterations_step = std::max(d.max_cg_iterations_step, it.cg_iterations);
    d.cg_relative_residual = r.cg_relative_residual;
    d.energy_initial = r.energy.empty() ? 0 : r.energy.front();
    d.energy_final = r.energy.empty() ? 0 : r.energy.back();
    d.converged = r.converged;
    d.seconds_index = r.seconds_index;
    d.seconds_correspondences = r.seconds_correspondences;
    d.seconds_assembly = r.seconds_assembly;
    d.seconds_coarse = r.seconds_coarse;
    d.seconds_cg = r.seconds_cg;
    d.seconds_total = r.seconds_total;
    out.frames.push_back(d);
    LogVerbose("tracking frame " + std::to_string(f) + ": " + std::to_string(d.correspondences) + " pairs, " +
               std::to_string(d.gauss_newton_iterations) + " GN, " + std::to_string(d.cg_iterations) + " CG, E " +
               std::to_string(d.energy_initial) + " -> " + std::to_string(d.energy_final));
    if (callback) callback(out.frames.back(), f - first_frame, frames - 1);
  }
  for (int i = 0; i < n; ++i) out.T_last_first[i] = T_acc[i].cast<float>();
  out.last_normals = state.normals;
  return out;
}

}  // namespace

TrackingResult TrackSequence(const RgbdSequenceReader& sequence, int first_frame, int last_frame, const PointCloud& model,
                             const NonRigidIcpOptions& options, const BackProjectOptions& frame_options,
                             const TrackingCallback& callback) {
  frame_options.Check();
  if (last_frame >= sequence.size()) {
    throw std::invalid_argument("tracking: last frame " + std::to_string(last_frame) + " beyond the sequence (" +
                                std::to_string(sequence.size()) + " frames in " + sequence.folder() + ")");
  }
  auto next = [&](int f, double* timestamp, double* seconds) {
    Stopwatch sw;
    const RgbdFrame frame = sequence.ReadFrame(f);
    *timestamp = frame.timestamp;
    PointCloud cloud = BackProjectFrame(frame, sequence.camera(), frame_options);
    *seconds = sw.seconds();
    return cloud;
  };
  return Track(next, first_frame, last_frame, model, options, callback, &sequence.camera(), frame_options.pixel_stride);
}

TrackingResult TrackSequence(const std::function<PointCloud(int)>& frame_cloud, int first_frame, int last_frame,
                             const PointCloud& model, const NonRigidIcpOptions& options,
                             const TrackingCallback& callback) {
  auto next = [&](int f, double* timestamp, double* seconds) {
    Stopwatch sw;
    PointCloud cloud = frame_cloud(f);
    *timestamp = 0;
    *seconds = sw.seconds();
    return cloud;
  };
  return Track(next, first_frame, last_frame, model, options, callback);
}

}  // namespace cmx
