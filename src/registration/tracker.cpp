#include "registration/tracker.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "core/check.h"
#include "core/log.h"
#include "core/point_kdtree.h"
#include "core/proximity.h"
#include "registration/coarse_level.h"
#include "registration/correspondence.h"
#include "registration/image_flow.h"
#include "registration/rigid_estimation.h"
#include "registration/rigid_icp.h"

namespace cmx {

void TrackerOptions::Check() const {
  CheckRange("tracker.tear_distance", tear_distance, 0.0, 1.0);
  CheckRange("tracker.rigid_start_proximity", rigid_start_proximity, 1e-4, 1.0);
  CheckRange("tracker.rigid_start_min_points", rigid_start_min_points, 3, 100000000);
  CheckRange("tracker.rigid_start_iterations", rigid_start_iterations, 1, 1000);
  CheckRange("tracker.rigid_start_gain", rigid_start_gain, 0.0, 1.0);
  CheckRange("tracker.rigid_start_clearance", rigid_start_clearance, 0.0, 10.0);
  CheckRange("tracker.flow_min_motion", flow_min_motion, 0.0, 10.0);
  CheckRange("tracker.flow_scene_fraction", flow_scene_fraction, 0.0, 1.0);
  CheckRange("tracker.flow_min_texture", flow_min_texture, 0.0, 255.0);
  if (coarse_spacing != 0) CheckRange("tracker.coarse_spacing", coarse_spacing, 0.005, 0.5);
  CheckRange("tracker.coarse_max_distance", coarse_max_distance, 1e-3, 1.0);
  CheckRange("tracker.coarse_min_motion", coarse_min_motion, 0.0, 1.0);
}

namespace {

// Rigid start groups: the frame-0 model's proximity components but the largest (the scene the
// others stand apart from: the hand and arm start clear of everything), by decreasing size.
std::vector<std::vector<int>> RigidStartGroups(const PointCloud& model, const TrackerOptions& o) {
  std::vector<std::vector<int>> groups;
  if (!o.rigid_start) return groups;
  std::vector<int> sizes;
  const std::vector<int> component = ProximityComponents(model.points, o.rigid_start_proximity, &sizes);
  for (size_t c = 1; c < sizes.size() && sizes[c] >= o.rigid_start_min_points; ++c) groups.emplace_back();
  for (int i = 0; i < static_cast<int>(model.size()); ++i)
    if (component[i] >= 1 && component[i] <= static_cast<int>(groups.size())) groups[component[i] - 1].push_back(i);
  return groups;
}

// Registers each group clear of the rest of the model (rigid_start_clearance) rigidly from its
// state to the frame and, where that lowers the group's truncated point-to-point residual (each
// point's squared distance to the nearest frame point, at most max_distance^2) by at least
// rigid_start_gain, starts the group's points from it in `initial` (sized to the model when
// first needed). Returns the groups started so.
int RigidStart(const PointCloud& state, const PointCloud& frame, const std::vector<std::vector<int>>& groups,
               const NonRigidIcpOptions& o, const TrackerOptions& t, std::vector<Vector6d>* initial) {
  if (groups.empty() || frame.size() < 3) return 0;
  const PointKdTree tree(frame.points);
  RigidIcpOptions ro;
  ro.max_iterations = t.rigid_start_iterations;
  ro.point_to_point_weight = o.point_to_point_weight;
  ro.max_distance = o.max_distance;
  ro.max_normal_angle_deg = o.max_normal_angle_deg;
  if (o.color_space == "chromaticity" && o.max_color_difference < 1.8) ro.max_chromaticity_difference = o.max_color_difference;
  const float tau_sq = static_cast<float>(o.max_distance * o.max_distance);
  auto residual = [&](const std::vector<int>& g, const Eigen::Isometry3d& T) {
    double sum = 0;
    for (int i : g) {
      float d_sq = tau_sq;
      if (tree.Nearest((T * state.points[i].cast<double>()).cast<float>(), tau_sq, &d_sq) < 0) d_sq = tau_sq;
      sum += d_sq;
    }
    return sum;
  };
  int started = 0;
  std::vector<char> in_group(state.size(), 0);
  for (const std::vector<int>& g : groups) {
    if (t.rigid_start_clearance > 0) {
      // Clear of the rest of the model? The nearest point outside the group, per group point.
      std::vector<Eigen::Vector3f> others;
      for (int i : g) in_group[i] = 1;
      for (size_t i = 0; i < state.size(); ++i)
        if (!in_group[i]) others.push_back(state.points[i]);
      for (int i : g) in_group[i] = 0;
      const PointKdTree others_tree(others);
      const float clearance_sq = static_cast<float>(t.rigid_start_clearance * t.rigid_start_clearance);
      bool clear = true;
      for (size_t k = 0; k < g.size() && clear; ++k) clear = others_tree.Nearest(state.points[g[k]], clearance_sq) < 0;
      if (!clear) continue;
    }
    RigidIcpResult fit;
    try {
      fit = RegisterRigidIcp(state.Select(g), frame, ro, Eigen::Isometry3d::Identity(), &tree);
    } catch (const std::invalid_argument&) {
      continue;  // a degenerate group (collinear in this state): the non-rigid ICP alone moves it
    }
    const double before = residual(g, Eigen::Isometry3d::Identity()), after = residual(g, fit.T_target_source);
    if (!(after < (1 - t.rigid_start_gain) * before)) continue;
    if (initial->empty()) initial->assign(state.size(), Vector6d::Zero());
    for (int i : g) (*initial)[i] = IsometryToWarpParams(fit.T_target_source, state.points[i].cast<double>());
    ++started;
  }
  return started;
}

// One frame as the tracker reads it: its cloud and, from a sequence, its images (for the flow).
struct TrackedFrame {
  PointCloud cloud;
  RgbdFrame images;  // empty without a sequence
  double seconds = 0;
};

// The flow pairs of one frame (TrackerOptions::flow_pairs): the model's state at the previous
// frame, whose images `earlier` holds, to the frame `later`.
class FlowPairing {
 public:
  FlowPairing(const TrackerOptions& t, const NonRigidIcpOptions& o, const Camera* camera, int pixel_stride)
      : enabled_(t.flow_pairs && camera != nullptr),
        camera_(camera ? *camera : Camera{}),
        min_motion_(static_cast<float>(t.flow_min_motion)),
        scene_fraction_(t.flow_scene_fraction) {
    options_.visibility_margin = static_cast<float>(o.occlusion_margin > 0 ? o.occlusion_margin : 0.02);
    options_.min_texture = static_cast<float>(t.flow_min_texture);
    options_.max_normal_angle_deg = static_cast<float>(o.max_normal_angle_deg);
    if (o.color_space == "chromaticity") options_.max_chromaticity_difference = static_cast<float>(o.max_color_difference);
    scene_ransac_.inlier_threshold = 0.01;
    grid_.SetCamera(camera_, pixel_stride);
  }
  bool enabled() const { return enabled_; }

  // Flow pairs for `state` (at `earlier`) into `later` (frame f), appended to its cloud; false
  // when there are none. Where one rigid motion carries at least scene_fraction of the targets'
  // points to them and moves them (the camera moved), every point starts from it (*initial). Warns
  // once when too few pixels carry texture for the flow: those frames rely on geometry alone.
  bool Pair(const PointCloud& state, const RgbdFrame& earlier, TrackedFrame& later, int f,
            std::vector<Vector6d>* initial, std::vector<int>* pairs, FrameDiagnostics* d) {
    if (!enabled_ || earlier.color.empty() || later.images.color.empty()) return false;
    flow_.Compute(earlier.color, later.images.color);
    grid_.Build(later.cloud);
    int consistent = 0;
    const int count = FlowTargets(flow_, state, camera_, earlier.depth, later.images.depth, grid_, later.cloud, options_,
                                  &targets_, &consistent);
    const int n = static_cast<int>(state.size());
    const int needed = std::max(kMinPairs, n / 100);
    if (consistent < needed && !warned_) {
      LogWarning("tracking frame " + std::to_string(f) + ": optical flow is consistent at " + std::to_string(consistent) +
                 " model points (fewer than " + std::to_string(needed) +
                 ": too little texture); such frames are tracked by geometry alone (said once)");
      warned_ = true;
    }
    if (scene_fraction_ > 0 && count >= kMinPairs) {
      std::vector<Eigen::Vector3f> src, dst;
      size_t still = 0;  // targets within RANSAC's threshold of their point
      for (int i = 0; i < n; ++i)
        if (targets_[i].frame_point >= 0) {
          src.push_back(state.points[i]);
          dst.push_back(targets_[i].position);
          still += (dst.back() - src.back()).norm() < scene_ransac_.inlier_threshold ? 1 : 0;
        }
      // A camera motion leaves hardly any target standing still (a door that swings across
      // much of the view moves most targets, but its wall stays); checked first, as it is
      // cheaper than the fit and decides most frames of a static camera.
      if (still < kMaxStillFraction * src.size()) {
        const RansacRigidResult fit = EstimateRigidRansac(src, dst, scene_ransac_);
        // Taken when it carries the median point by at least min_motion (the camera moved,
        // not only the flow's noise about a static scene).
        std::vector<float> moved(src.size());
        for (size_t k = 0; k < src.size(); ++k)
          moved[k] = ((fit.T_dst_src * src[k].cast<double>()).cast<float>() - src[k]).norm();
        std::nth_element(moved.begin(), moved.begin() + moved.size() / 2, moved.end());
        if (fit.success && fit.inliers.size() >= scene_fraction_ * src.size() && moved[moved.size() / 2] >= min_motion_) {
          initial->resize(n);
          for (int i = 0; i < n; ++i) (*initial)[i] = IsometryToWarpParams(fit.T_dst_src, state.points[i].cast<double>());
          d->scene_motion = true;
        }
      }
    }
    // Each point's position at the registration's start: a target closer than min_motion to it
    // is left to the search.
    start_.resize(n);
    for (int i = 0; i < n; ++i)
      start_[i] = initial->empty() ? state.points[i] : (state.points[i].cast<double>() + (*initial)[i].tail<3>()).cast<float>();
    d->flow_pairs = AppendFlowPairs(targets_, start_, min_motion_, &later.cloud, pairs);
    return d->flow_pairs > 0;
  }

 private:
  static constexpr int kMinPairs = 30;
  static constexpr double kMaxStillFraction = 0.1;  // of the targets, for a camera motion
  bool enabled_;
  Camera camera_;
  float min_motion_;
  double scene_fraction_;
  FlowPairOptions options_;
  RigidRansacOptions scene_ransac_;
  FrameGrid grid_;
  ImageFlow flow_;
  std::vector<FlowTarget> targets_;
  std::vector<Eigen::Vector3f> start_;
  bool warned_ = false;
};

TrackingResult Track(const std::function<TrackedFrame(int)>& next, int first_frame, int last_frame,
                     const PointCloud& model, const NonRigidIcpOptions& options, const TrackerOptions& tracking,
                     const TrackingCallback& callback, const Camera* camera = nullptr, int pixel_stride = 1) {
  options.Check();
  tracking.Check();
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
  const std::vector<std::vector<int>> rigid_start_groups = RigidStartGroups(model, tracking);
  FlowPairing flow(tracking, options, camera, pixel_stride);
  CoarseLevel coarse(model, options, tracking.coarse_spacing, tracking.coarse_max_distance, tracking.coarse_min_motion,
                     camera, pixel_stride);
  RgbdFrame earlier;  // the previous frame's images, for the flow
  if (flow.enabled()) earlier = next(first_frame).images;
  std::vector<int> flow_pairs;
  for (int f = first_frame + 1; f <= last_frame; ++f) {
    FrameDiagnostics d;
    d.frame = f;
    TrackedFrame tracked = next(f);
    const PointCloud& frame = tracked.cloud;  // with the flow's targets appended, if any
    d.timestamp = tracked.images.timestamp;
    d.seconds_frame = tracked.seconds;
    d.frame_points = static_cast<int>(frame.size());
    if (frame.size() < 3) {
      // No valid depth: nothing to register to. The model stays (no motion), and the next
      // frame's flow starts from the last frame that had depth.
      LogWarning("tracking frame " + std::to_string(f) + ": " + std::to_string(frame.size()) +
                 " points with valid depth; the model does not move in this frame");
      for (int i = 0; i < n; ++i) out.trajectories.at(f - first_frame, i) = state.points[i];
      last_params.clear();
      out.frames.push_back(d);
      if (callback) callback(out.frames.back(), f - first_frame, frames - 1);
      continue;
    }
    // Warm start: the previous frame's motion again (constant velocity). The same transform
    // T(p) = R (p - x_old) + x_old + d about the new state point x_new = x_old + d has
    // displacement R d.
    initial.clear();
    if (tracking.warm_start && !last_params.empty()) {
      initial.resize(n);
      for (int i = 0; i < n; ++i) {
        const Eigen::Matrix3d R = EulerToRotation(last_params[i][0], last_params[i][1], last_params[i][2]);
        initial[i] = last_params[i];
        initial[i].tail<3>() = R * last_params[i].tail<3>();
      }
    }
    d.rigid_starts = RigidStart(state, frame, rigid_start_groups, options, tracking, &initial);
    Stopwatch flow_time;
    const bool from_flow = flow.Pair(state, earlier, tracked, f, &initial, &flow_pairs, &d);
    d.seconds_flow = flow_time.seconds();
    if (flow.enabled()) earlier = std::move(tracked.images);
    if (coarse.enabled()) {
      Stopwatch coarse_time;
      d.coarse_correspondences = coarse.Start(state, frame, &initial);
      d.seconds_coarse_level = coarse_time.seconds();
    }
    NonRigidIcpResult r;
    try {
      r = from_flow ? icp.RegisterWithPairs(state, frame, flow_pairs, initial) : icp.Register(state, frame, initial);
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
    if (tracking.tear_distance > 0) {
      // Where the motion so far tears the model (a panel swinging away from its wall), the
      // edges across the tear go for good (once torn, always torn).
      const StiffnessGraph& g = icp.graph();
      const std::vector<int>& vertex = icp.graph_points();
      const double limit = tracking.tear_distance;
#pragma omp parallel for schedule(static)
      for (int e = 0; e < static_cast<int>(g.edges()); ++e) {
        if (edge_cut[e]) continue;  // once torn, always torn
        const int a = vertex[g.edge_i[e]], b = vertex[g.edge_j[e]];
        const Eigen::Vector3d mid = 0.5 * (model.points[a] + model.points[b]).cast<double>();
        if ((T_acc[a] * mid - T_acc[b] * mid).norm() > limit) edge_cut[e] = 1;
      }
      icp.TearEdges(edge_cut);
      coarse.Tear(T_acc, limit);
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
                             const NonRigidIcpOptions& options, const TrackerOptions& tracking,
                             const BackProjectOptions& frame_options, const TrackingCallback& callback) {
  const FrameStore frames(sequence, frame_options, 0);  // keeps nothing
  return TrackSequence(frames, first_frame, last_frame, model, options, tracking, callback);
}

TrackingResult TrackSequence(const FrameStore& frames, int first_frame, int last_frame, const PointCloud& model,
                             const NonRigidIcpOptions& options, const TrackerOptions& tracking,
                             const TrackingCallback& callback) {
  if (last_frame >= frames.sequence().size()) {
    throw std::invalid_argument("tracking: last frame " + std::to_string(last_frame) + " beyond the sequence (" +
                                std::to_string(frames.sequence().size()) + " frames in " + frames.sequence().folder() +
                                ")");
  }
  auto next = [&](int f) {
    Stopwatch sw;
    TrackedFrame out;
    FrameStore::Frame read = frames.Read(f);
    out.images = std::move(read.images);
    out.cloud = std::move(read.cloud);  // the flow appends its targets to it
    out.seconds = sw.seconds();
    return out;
  };
  return Track(next, first_frame, last_frame, model, options, tracking, callback, &frames.camera(),
               frames.cloud_options().pixel_stride);
}

TrackingResult TrackSequence(const std::function<RgbdFrame(int)>& frames, const Camera& camera, int first_frame,
                             int last_frame, const PointCloud& model, const NonRigidIcpOptions& options,
                             const TrackerOptions& tracking, const BackProjectOptions& frame_options,
                             const TrackingCallback& callback) {
  frame_options.Check();
  auto next = [&](int f) {
    Stopwatch sw;
    TrackedFrame out;
    out.images = frames(f);
    out.cloud = BackProjectFrame(out.images, camera, frame_options);
    out.seconds = sw.seconds();
    return out;
  };
  return Track(next, first_frame, last_frame, model, options, tracking, callback, &camera, frame_options.pixel_stride);
}

TrackingResult TrackSequence(const std::function<PointCloud(int)>& frame_cloud, int first_frame, int last_frame,
                             const PointCloud& model, const NonRigidIcpOptions& options,
                             const TrackerOptions& tracking, const TrackingCallback& callback) {
  auto next = [&](int f) {
    Stopwatch sw;
    TrackedFrame out;
    out.cloud = frame_cloud(f);
    out.seconds = sw.seconds();
    return out;
  };
  return Track(next, first_frame, last_frame, model, options, tracking, callback);
}

}  // namespace cmx
