#include "registration/tracker.h"

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <unordered_set>

#include "core/check.h"
#include "core/log.h"
#include "registration/active_region.h"
#include "registration/coarse_level.h"
#include "registration/correspondence.h"
#include "registration/image_flow.h"
#include "registration/model_growth.h"
#include "registration/rigid_estimation.h"
#include "registration/scene_motion.h"

namespace cmx {

void TrackerOptions::Check() const {
  CheckRange("tracker.tear_distance", tear_distance, 0.0, 1.0);
  CheckRange("tracker.flow_min_motion", flow_min_motion, 0.0, 10.0);
  CheckRange("tracker.flow_scene_fraction", flow_scene_fraction, 0.0, 1.0);
  CheckRange("tracker.flow_min_texture", flow_min_texture, 0.0, 255.0);
  CheckRange("tracker.flow_texture_noise_ratio", flow_texture_noise_ratio, 0.0, 1000.0);
  if (coarse_spacing != 0) CheckRange("tracker.coarse_spacing", coarse_spacing, 0.005, 0.5);
  CheckRange("tracker.coarse_max_distance", coarse_max_distance, 1e-3, 1.0);
  CheckRange("tracker.coarse_min_motion", coarse_min_motion, 0.0, 1.0);
  if (grow_distance != 0) CheckRange("tracker.grow_distance", grow_distance, 0.002, 1.0);
  CheckRange("tracker.grow_spacing", grow_spacing, 1e-3, 1.0);
  CheckRange("tracker.grow_min_points", grow_min_points, 1, 100000000);
  CheckRange("tracker.grow_every", grow_every, 1, 1000000);
  CheckRange("tracker.grow_max_color_difference", grow_max_color_difference, 0.0, 2.0);
  CheckRange("tracker.grow_max_fraction", grow_max_fraction, 0.0, 100.0);
  CheckRange("tracker.active_hops", active_hops, 0, 1000);
  CheckRange("tracker.active_depth_change", active_depth_change, 1e-4, 1.0);
  CheckRange("tracker.active_min_motion", active_min_motion, 0.0, 1.0);
  CheckRange("tracker.active_max_fraction", active_max_fraction, 0.0, 1.0);
}

namespace {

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
    options_.texture_noise_ratio = static_cast<float>(t.flow_texture_noise_ratio);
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
        if (fit.success && fit.inliers.size() >= scene_fraction_ * src.size() &&
            MedianDisplacement(fit.T_dst_src, src) >= min_motion_) {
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

// The model's growth (TrackerOptions::grow_distance): the points it gained, their first rows,
// anchors and rows so far. Points are indexed after the frame-0 model's.
class ModelGrowth {
 public:
  ModelGrowth(const TrackerOptions& t, int model_points, int frames)
      : enabled_(t.grow_distance > 0), every_(t.grow_every), n0_(model_points), frames_(frames) {
    options_.distance = t.grow_distance;
    options_.spacing = t.grow_spacing;
    options_.min_points = t.grow_min_points;
    options_.max_color_difference = t.grow_max_color_difference;
    cap_ = static_cast<int>(std::min(1e9, std::floor(t.grow_max_fraction * model_points)));
  }
  bool Due(int row) const { return enabled_ && row % every_ == 0; }
  int gained() const { return static_cast<int>(first_rows_.size()); }

  // The points of `frame` (its first frame_points) that `state` lacks, appended to the state
  // and to the canonical model (carried to frame 0 by their first anchor's motion so far, which
  // they take over); returns how many.
  int Grow(const PointCloud& frame, int frame_points, int row, int f, PointCloud* state,
           PointCloud* canonical, std::vector<Eigen::Isometry3d>* T_acc) {
    if (frame.pixels.size() != frame.size() || frame.normals.size() != frame.size()) {
      if (!warned_pixels_) LogWarning("tracking: frames without pixels or normals; the model does not grow (said once)");
      warned_pixels_ = true;
      return 0;
    }
    const int budget = cap_ - gained();
    if (budget <= 0) {
      if (!warned_cap_)
        LogWarning("tracking frame " + std::to_string(f) + ": the model has gained " + std::to_string(gained()) +
                   " points, tracker.grow_max_fraction's cap; it grows no further (said once)");
      warned_cap_ = true;
      return 0;
    }
    const UnexplainedPoints u = FindUnexplainedPoints(*state, frame, frame_points, options_, budget);
    for (size_t k = 0; k < u.frame_points.size(); ++k) {
      const int idx = u.frame_points[k];
      const Eigen::Isometry3d T = (*T_acc)[u.anchors[k][0]];
      state->points.push_back(frame.points[idx]);
      state->normals.push_back(frame.normals[idx]);
      const Eigen::Vector3f color = frame.colors.empty() ? Eigen::Vector3f::Zero() : frame.colors[idx];
      if (!state->colors.empty()) state->colors.push_back(color);
      if (!state->pixels.empty()) state->pixels.push_back(frame.pixels[idx]);
      canonical->points.push_back((T.inverse() * frame.points[idx].cast<double>()).cast<float>());
      canonical->normals.push_back((T.linear().transpose() * frame.normals[idx].cast<double>()).cast<float>());
      if (!canonical->colors.empty()) canonical->colors.push_back(color);
      if (!canonical->pixels.empty()) canonical->pixels.push_back(frame.pixels[idx]);
      T_acc->push_back(T);
      first_rows_.push_back(row);
      anchors_.push_back(u.anchors[k]);
      rows_.emplace_back(frames_, Eigen::Vector3f::Zero());
      born_.push_back_from(*state, state->size() - 1);
    }
    return static_cast<int>(u.frame_points.size());
  }
  void SetRow(int row, int i, const Eigen::Vector3f& p) { rows_[i - n0_][row] = p; }

  // The whole trajectories (frame-0 model's `model_rows` and the gained points' rows, carried
  // back before their first rows) into *out.
  void Finish(PointTrajectories&& model_rows, TrackingResult* out) {
    if (first_rows_.empty()) {
      out->trajectories = std::move(model_rows);
      return;
    }
    const int n = n0_ + gained();
    PointTrajectories all(frames_, n);
    for (int r = 0; r < frames_; ++r) {
      std::copy_n(&model_rows.at(r, 0), n0_, &all.at(r, 0));
      for (int g = 0; g < gained(); ++g) all.at(r, n0_ + g) = rows_[g][r];
    }
    out->first_rows.assign(n0_, 0);
    out->first_rows.insert(out->first_rows.end(), first_rows_.begin(), first_rows_.end());
    std::vector<Eigen::Vector3f> normals(n);
    for (int g = 0; g < gained(); ++g) normals[n0_ + g] = born_.normals[g];
    CarryBackGrownPoints(out->first_rows, n0_, anchors_, &all, &normals);
    static_assert(kGrowthAnchors == 6, "TrackingResult::grown_anchors holds 6 per point");
    out->grown_anchors = anchors_;
    out->grown = born_;
    for (int g = 0; g < gained(); ++g) {
      out->grown.points[g] = all.at(0, n0_ + g);
      out->grown.normals[g] = normals[n0_ + g];
    }
    out->trajectories = std::move(all);
  }

 private:
  bool enabled_;
  int every_, n0_, frames_, cap_ = 0;
  GrowthOptions options_;
  std::vector<int> first_rows_;
  std::vector<GrowthAnchors> anchors_;
  std::vector<std::vector<Eigen::Vector3f>> rows_;
  PointCloud born_;  // at their first rows
  bool warned_cap_ = false, warned_pixels_ = false;
};

// Flags the edges of `g` (vertices `vertex`: model indices) that tear: the motions so far
// (T_acc, about `canonical`) move the edge's midpoint apart by more than limit, or its ends are
// a pair in `cut` (torn in an earlier graph). Flagged edges stay flagged.
void FlagTornEdges(const StiffnessGraph& g, const std::vector<int>& vertex, const PointCloud& canonical,
                   const std::vector<Eigen::Isometry3d>& T_acc, double limit,
                   const std::unordered_set<uint64_t>* cut, std::vector<char>* edge_cut) {
#pragma omp parallel for schedule(static)
  for (int e = 0; e < static_cast<int>(g.edges()); ++e) {
    if ((*edge_cut)[e]) continue;  // once torn, always torn
    const int a = vertex[g.edge_i[e]], b = vertex[g.edge_j[e]];
    if (cut && cut->count((uint64_t(std::min(a, b)) << 32) | uint64_t(std::max(a, b)))) {
      (*edge_cut)[e] = 1;
      continue;
    }
    const Eigen::Vector3d mid = 0.5 * (canonical.points[a] + canonical.points[b]).cast<double>();
    if ((T_acc[a] * mid - T_acc[b] * mid).norm() > limit) (*edge_cut)[e] = 1;
  }
}

TrackingResult Track(const std::function<TrackedFrame(int)>& next, int first_frame, int last_frame,
                     const PointCloud& model, const NonRigidIcpOptions& options, const TrackerOptions& tracking,
                     const TrackingCallback& callback, const Camera* camera = nullptr, int pixel_stride = 1) {
  options.Check();
  tracking.Check();
  if (first_frame < 0 || last_frame < first_frame) {
    throw std::invalid_argument("tracking: bad frame range [" + std::to_string(first_frame) + ", " +
                                std::to_string(last_frame) + "]");
  }
  auto make_icp = [&](const PointCloud& m) {
    auto icp = std::make_unique<NonRigidIcp>(m, options);
    if (camera) icp->SetCamera(*camera, pixel_stride);
    return icp;
  };
  auto make_coarse = [&](const PointCloud& m) {
    return std::make_unique<CoarseLevel>(m, options, tracking.coarse_spacing, tracking.coarse_max_distance,
                                         tracking.coarse_min_motion, camera, pixel_stride);
  };
  std::unique_ptr<NonRigidIcp> icp = make_icp(model);
  const int n0 = static_cast<int>(model.size());
  int n = n0;  // grows with the model (TrackerOptions::grow_distance)
  const int frames = last_frame - first_frame + 1;
  TrackingResult out;
  out.first_frame = first_frame;
  out.last_frame = last_frame;
  PointTrajectories model_rows(frames, n0);  // the frame-0 model's points
  for (int i = 0; i < n0; ++i) model_rows.at(0, i) = model.points[i];
  std::vector<Eigen::Isometry3d> T_acc(n, Eigen::Isometry3d::Identity());
  ModelGrowth growth(tracking, n0, frames);
  // The model with its gained points carried to frame 0 (only when it grows).
  PointCloud canonical = tracking.grow_distance > 0 ? model : PointCloud{};
  const PointCloud* reference = &model;  // what the graph and tearing are about
  auto set_row = [&](int row, int i, const Eigen::Vector3f& p) {
    if (i < n0)
      model_rows.at(row, i) = p;
    else
      growth.SetRow(row, i, p);
  };

  PointCloud state = model;  // the model in its previous state (points, normals; colors stay)
  std::vector<Vector6d> initial;
  std::vector<char> edge_cut(icp->graph().edges(), 0);
  FlowPairing flow(tracking, options, camera, pixel_stride);
  std::unique_ptr<CoarseLevel> coarse = make_coarse(model);
  // Without flow pairs, a coarse flow of the whole image still tells when the camera moved.
  std::unique_ptr<SceneMotionEstimator> scene;
  if (!flow.enabled() && tracking.flow_scene_fraction > 0 && camera) {
    SceneMotionOptions so;
    so.scene_fraction = tracking.flow_scene_fraction;
    scene = std::make_unique<SceneMotionEstimator>(*camera, so);
  }
  const bool keep_images = flow.enabled() || scene;
  RgbdFrame earlier;  // the previous frame's images, for the flow
  if (keep_images) earlier = next(first_frame).images;
  std::vector<int> flow_pairs;
  ActiveRegionOptions region_options;
  region_options.hops = options.node_spacing > 0 ? 0 : tracking.active_hops;  // the paper's warp only
  region_options.depth_change = tracking.active_depth_change;
  region_options.min_motion = tracking.active_min_motion;
  region_options.max_fraction = tracking.active_max_fraction;
  ActiveRegion region(region_options, camera, pixel_stride);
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
      for (int i = 0; i < n; ++i) set_row(f - first_frame, i, state.points[i]);
      out.frames.push_back(d);
      if (callback) callback(out.frames.back(), f - first_frame, frames - 1);
      continue;
    }
    initial.clear();
    Stopwatch flow_time;
    const bool from_flow = flow.Pair(state, earlier, tracked, f, &initial, &flow_pairs, &d);
    if (scene && !earlier.color.empty() && !tracked.images.color.empty()) {
      const SceneMotion m = scene->Estimate(earlier.color, earlier.depth, tracked.images.color, tracked.images.depth);
      LogVerbose("tracking frame " + std::to_string(f) + ": camera motion " + (m.moved ? "found" : "none") + " (" +
                 std::to_string(m.samples) + " flow samples, " + std::to_string(m.still) + " still, " +
                 std::to_string(m.matches) + " matches, " + std::to_string(m.inliers) + " rigid inliers)");
      if (m.moved) {
        initial.resize(n);
        for (int i = 0; i < n; ++i) initial[i] = IsometryToWarpParams(m.T_later_earlier, state.points[i].cast<double>());
        d.scene_motion = true;
      }
    }
    d.seconds_flow = flow_time.seconds();
    if (keep_images) earlier = std::move(tracked.images);
    if (coarse->enabled()) {
      Stopwatch coarse_time;
      d.coarse_correspondences = coarse->Start(state, frame, &initial);
      d.seconds_coarse_level = coarse_time.seconds();
    }
    NonRigidIcpResult r;
    d.active_points = n;
    try {
      Stopwatch active_time;
      const bool part = !d.scene_motion && region.Register(*icp, edge_cut, state, frame, initial,
                                                           from_flow ? &flow_pairs : nullptr, &r, &d.active_points);
      if (part) d.seconds_active = active_time.seconds() - r.seconds_total;
      if (!part) r = from_flow ? icp->RegisterWithPairs(state, frame, flow_pairs, initial) : icp->Register(state, frame, initial);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("tracking frame " + std::to_string(f) + ": " + e.what());
    }
    if (region.enabled()) region.Remember(state.points);
    for (int i = 0; i < n; ++i) {
      state.points[i] = r.warped_points[i];
      state.normals[i] = r.warped_normals[i].normalized();
      T_acc[i] = r.transforms[i].cast<double>() * T_acc[i];
      set_row(f - first_frame, i, r.warped_points[i]);
    }
    if (tracking.tear_distance > 0) {
      // Where the motion so far tears the model (a panel swinging away from its wall), the
      // edges across the tear go for good (once torn, always torn).
      FlagTornEdges(icp->graph(), icp->graph_points(), *reference, T_acc, tracking.tear_distance, nullptr, &edge_cut);
      icp->TearEdges(edge_cut);
      coarse->Tear(T_acc, tracking.tear_distance);
    }
    if (growth.Due(f - first_frame)) {
      Stopwatch growth_time;
      const int added =
          growth.Grow(frame, d.frame_points, f - first_frame, f, &state, &canonical, &T_acc);
      if (added > 0) {
        // The graph of the grown model; edges torn before stay torn.
        reference = &canonical;
        n += added;
        std::unordered_set<uint64_t> cut;
        const StiffnessGraph& g = icp->graph();
        for (size_t e = 0; e < g.edges(); ++e)
          if (edge_cut[e]) {
            const int a = icp->graph_points()[g.edge_i[e]], b = icp->graph_points()[g.edge_j[e]];
            cut.insert((uint64_t(std::min(a, b)) << 32) | uint64_t(std::max(a, b)));
          }
        icp = make_icp(canonical);
        coarse = make_coarse(canonical);
        edge_cut.assign(icp->graph().edges(), 0);
        if (tracking.tear_distance > 0) {
          FlagTornEdges(icp->graph(), icp->graph_points(), canonical, T_acc, tracking.tear_distance, &cut, &edge_cut);
          icp->TearEdges(edge_cut);
          coarse->Tear(T_acc, tracking.tear_distance);
        }
        for (int i = n - added; i < n; ++i) set_row(f - first_frame, i, state.points[i]);
        d.grown_points = added;
        LogVerbose("tracking frame " + std::to_string(f) + ": the model gained " + std::to_string(added) + " points (" +
                   std::to_string(growth.gained()) + " in all)");
      }
      d.seconds_growth = growth_time.seconds();
    }
    d.correspondences = r.correspondences;
    d.icp_iterations = r.icp_iterations;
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
  out.T_last_first.resize(n);
  for (int i = 0; i < n; ++i) out.T_last_first[i] = T_acc[i].cast<float>();
  out.last_normals = state.normals;
  growth.Finish(std::move(model_rows), &out);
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
    if (f < last_frame) frames.ReadAhead(f + 1, FrameStore::Use::kRead);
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
