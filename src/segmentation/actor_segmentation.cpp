#include "segmentation/actor_segmentation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "core/check.h"
#include "core/log.h"
#include "core/point_kdtree.h"
#include "core/proximity.h"

namespace cmx {

void ActorSegmentationOptions::Check() const {
  CheckPositiveUpTo("proximity_threshold", proximity_threshold, 1.0);
  CheckRange("min_component_points", min_component_points, 0, 100000000);
  CheckOneOf("rule", rule, {"auto", "motion", "skin"});
  if (!seed_pixel.empty() && seed_pixel.size() != 2)
    throw std::invalid_argument("seed_pixel must be empty or two integers u,v (got " +
                                std::to_string(seed_pixel.size()) + " values)");
  CheckRange("seed_max_pixel_distance", seed_max_pixel_distance, 0.0, 100000.0);
  CheckPositiveUpTo("motion_threshold", motion_threshold, 10.0);
  CheckRange("motion_window_frames", motion_window_frames, 0, 1000);
  CheckRange("min_skin_fraction", min_skin_fraction, 0.0, 1.0);
  CheckRange("merge_frames", merge_frames, -1, 1000);
  CheckRange("merge_radius", merge_radius, 0.0, 10.0);
}

std::vector<float> SkinResponse(const std::vector<Eigen::Vector3f>& colors) {
  const int n = static_cast<int>(colors.size());
  std::vector<float> out(n, 0.f);
  if (n == 0) return out;
  cv::Mat rgb(1, n, CV_8UC3);
  for (int i = 0; i < n; ++i) {
    cv::Vec3b& px = rgb.at<cv::Vec3b>(0, i);
    for (int c = 0; c < 3; ++c)
      px[c] = static_cast<uint8_t>(std::lround(std::clamp(colors[i][c], 0.f, 1.f) * 255.f));
  }
  cv::Mat ycrcb, hsv;
  cv::cvtColor(rgb, ycrcb, cv::COLOR_RGB2YCrCb);
  cv::cvtColor(rgb, hsv, cv::COLOR_RGB2HSV);  // 8-bit: H in [0, 180), S, V in [0, 255]
  for (int i = 0; i < n; ++i) {
    const cv::Vec3b y = ycrcb.at<cv::Vec3b>(0, i);
    const cv::Vec3b h = hsv.at<cv::Vec3b>(0, i);
    // Gaussian around the centre of the Chai & Ngan box (Cr 133..173, Cb 77..127), with the
    // half-widths as 2 sigma, so the box edge scores exp(-2) ~ 0.14 per channel.
    const double cr = (y[1] - 153.0) / 10.0, cb = (y[2] - 102.0) / 12.5;
    double r = std::exp(-0.5 * (cr * cr + cb * cb));
    // Skin hues are red-orange (H < 50 deg or > 340 deg) with moderate saturation; very dark
    // pixels carry no colour information.
    const double hue_deg = h[0] * 2.0, sat = h[1] / 255.0, val = h[2] / 255.0;
    const bool hue_ok = hue_deg <= 50.0 || hue_deg >= 340.0;
    if (!hue_ok || sat < 0.1 || sat > 0.8 || val < 0.15) r *= 0.2;
    out[i] = static_cast<float>(r);
  }
  return out;
}

namespace {

// The scene's dominant rigid motion from frame 0 to each frame (p_t ~ T_t p_0), fitted to the
// tracked points (at most 4096, evenly spaced) by least squares trimmed to the better-fitting
// half, three times. Frames where the median point moves less than `still` are left at the
// identity (a static camera: no fit). *largest: the most it moves the median point [m].
std::vector<Eigen::Isometry3d> DominantMotion(const PointTrajectories& traj, double still, double* largest) {
  const int n = traj.points, step = std::max(1, n / 4096);
  std::vector<int> sample;
  for (int i = 0; i < n; i += step) sample.push_back(i);
  const int m = static_cast<int>(sample.size());
  std::vector<Eigen::Isometry3d> T(traj.frames, Eigen::Isometry3d::Identity());
  *largest = 0;
  Eigen::Matrix3Xd src(3, m), dst(3, m);
  for (int k = 0; k < m; ++k) src.col(k) = traj.at(0, sample[k]).cast<double>();
  std::vector<std::pair<double, int>> residual(m);
  std::vector<double> moved(m);
  for (int t = 1; t < traj.frames; ++t) {
    for (int k = 0; k < m; ++k) dst.col(k) = traj.at(t, sample[k]).cast<double>();
    for (int k = 0; k < m; ++k) moved[k] = (dst.col(k) - src.col(k)).norm();
    std::nth_element(moved.begin(), moved.begin() + m / 2, moved.end());
    if (moved[m / 2] < still) continue;
    std::vector<int> keep(m);
    std::iota(keep.begin(), keep.end(), 0);
    Eigen::Isometry3d fit = Eigen::Isometry3d::Identity();
    for (int round = 0; round < 4; ++round) {
      Eigen::Matrix3Xd a(3, keep.size()), b(3, keep.size());
      for (size_t k = 0; k < keep.size(); ++k) a.col(k) = src.col(keep[k]), b.col(k) = dst.col(keep[k]);
      fit.matrix() = Eigen::umeyama(a, b, false);
      for (int k = 0; k < m; ++k) residual[k] = {(fit * src.col(k) - dst.col(k)).squaredNorm(), k};
      std::sort(residual.begin(), residual.end());
      keep.resize(std::max(3, m / 2));
      for (size_t k = 0; k < keep.size(); ++k) keep[k] = residual[k].second;
    }
    T[t] = fit;
    for (int k = 0; k < m; ++k) moved[k] = (fit * src.col(k) - src.col(k)).norm();
    std::nth_element(moved.begin(), moved.begin() + m / 2, moved.end());
    *largest = std::max(*largest, moved[m / 2]);
  }
  return T;
}

// Whether frame t's depth tells the tracked motion of these model points from the scene's
// (T_scene: frame 0 -> t): the tracked points must lie on the frame's surface (median depth
// mismatch within `margin`, the resolution motion is measured at) and the points moved with the
// scene must not, by more than `margin` beyond that; medians over the points whose both
// positions land on valid depth. When fewer than half land there, the frame cannot tell.
bool DepthTellsFromScene(const std::vector<int>& points, const std::vector<Eigen::Vector3f>& model,
                         const PointTrajectories& traj, int t, const Eigen::Isometry3f& T_scene, const Camera& camera,
                         const DepthImage& depth, double margin) {
  auto mismatch = [&](const Eigen::Vector3f& p, float* out) {
    if (!(p.z() > 0)) return false;
    const Eigen::Vector2f px = camera.Project(p);
    const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
    if (u < 0 || v < 0 || u >= depth.width || v >= depth.height || !(*depth.at(u, v) > 0)) return false;
    // In units of the depth's resolution, which a triangulating sensor loses with z^2 (1 at 1 m).
    *out = std::abs(*depth.at(u, v) - p.z()) / std::max(1.f, p.z() * p.z());
    return true;
  };
  std::vector<float> scene, tracked;
  for (int i : points) {
    float a, b;
    if (mismatch(T_scene * model[i], &a) && mismatch(traj.at(t, i), &b)) scene.push_back(a), tracked.push_back(b);
  }
  if (2 * scene.size() < points.size()) return false;
  auto median = [](std::vector<float>& d) {
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    return d[d.size() / 2];
  };
  const float on_surface = median(tracked);
  return on_surface <= margin && median(scene) > on_surface + margin;
}

}  // namespace

ActorSegmentationResult SegmentActor(const ActorSegmentationInput& input, const ActorSegmentationOptions& options,
                                     const ActorDepthEvidence& evidence) {
  options.Check();
  if (!input.model) throw std::invalid_argument("SegmentActor: no model");
  const PointCloud& model = *input.model;
  const int n = static_cast<int>(model.size());
  if (n == 0) throw std::runtime_error("actor segmentation: the frame-0 model is empty (no valid depth?)");
  const PointTrajectories* traj = input.trajectories;
  if (traj && traj->points != n)
    throw std::invalid_argument("SegmentActor: trajectories hold " + std::to_string(traj->points) +
                                " points, the model " + std::to_string(n));

  ActorSegmentationResult res;
  // A moving camera moves the whole scene: where one rigid motion moves most of the tracked
  // points, motion is taken relative to it (the actor is what moves against the scene).
  std::vector<Eigen::Isometry3f> T_undo;  // per frame: undoes the scene's motion; empty = none
  if (traj && traj->frames >= 2) {
    const std::vector<Eigen::Isometry3d> T = DominantMotion(*traj, 0.5 * options.motion_threshold, &res.scene_motion);
    if (res.scene_motion > options.motion_threshold) {
      for (const Eigen::Isometry3d& Tt : T) T_undo.push_back(Tt.inverse().cast<float>());
      std::ostringstream s;
      s << "actor segmentation: most of the scene moves together (by up to " << 1000 * res.scene_motion
        << " mm: a moving camera?); the actor is what moves against it";
      LogWarning(s.str());
    }
  }
  // Displacement of model point i from frame 0 to frame t, against the scene's motion.
  auto displacement = [&](int t, int i) {
    const Eigen::Vector3f p = T_undo.empty() ? traj->at(t, i) : Eigen::Vector3f(T_undo[t] * traj->at(t, i));
    return (p - traj->at(0, i)).norm();
  };
  res.component = ProximityComponents(model.points, options.proximity_threshold, &res.component_sizes);
  const int nc = static_cast<int>(res.component_sizes.size());
  std::vector<std::vector<int>> members(nc);
  for (int i = 0; i < n; ++i) members[res.component[i]].push_back(i);

  // Skin fraction per component (cheap; recorded for every rule).
  std::vector<float> skin;
  if (model.colors.size() == model.points.size()) skin = SkinResponse(model.colors);
  res.component_skin_fraction.assign(nc, 0.0);
  if (!skin.empty())
    for (int c = 0; c < nc; ++c) {
      int k = 0;
      for (int i : members[c]) k += skin[i] > 0.5f;
      res.component_skin_fraction[c] = members[c].empty() ? 0.0 : static_cast<double>(k) / members[c].size();
    }

  // Motion per component: the median displacement from frame 0, frame by frame. Nothing but the
  // actor moves before a contact (the object moves only when touched, and the actor has to move
  // to touch it), so the actor is the first component to move. On noisy depth a small tracked
  // fragment of a surface can drift past the threshold before the reaching arm does, hovering
  // there or staying; so the choice is made once some component has stayed above the
  // threshold for motion_window_frames frames after crossing it, and it is the component moved
  // most at that frame (the arm overtakes a fragment that stays).
  const double inf = std::numeric_limits<double>::infinity();
  res.component_motion_onset.assign(nc, -1);
  res.component_motion.assign(nc, 0.0);
  int motion_choice = -1;
  if (traj && traj->frames >= 2) {
    std::vector<float> d;
    std::vector<double> med(nc, 0.0);
    std::vector<int> above_since(nc, -1);  // first frame of the current run above the threshold
    for (int t = 1; t < traj->frames && motion_choice < 0; ++t) {
      bool decide = t + 1 == traj->frames;  // at the last frame, whatever has moved
      for (int c = 0; c < nc; ++c) {
        if (static_cast<int>(members[c].size()) < std::max(1, options.min_component_points)) continue;
        d.clear();
        for (int i : members[c]) d.push_back(displacement(t, i));
        std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
        med[c] = d[d.size() / 2];
        if (med[c] > options.motion_threshold) {
          if (res.component_motion_onset[c] < 0) res.component_motion_onset[c] = t;
          if (above_since[c] < 0) above_since[c] = t;
          if (t - above_since[c] >= options.motion_window_frames) decide = true;
        } else {
          above_since[c] = -1;
        }
      }
      if (!decide) continue;
      std::vector<int> moving;
      for (int c = 0; c < nc; ++c) {
        if (above_since[c] < 0) continue;  // not moving now
        res.component_motion[c] = med[c];
        moving.push_back(c);
      }
      std::stable_sort(moving.begin(), moving.end(), [&](int a, int b) { return med[a] > med[b]; });
      DepthImage depth_t;  // read once, for the first candidate it judges
      for (int c : moving) {
        if (!T_undo.empty() && evidence.camera && evidence.depth && depth_t.data.empty()) depth_t = evidence.depth(t);
        if (!depth_t.data.empty() &&
            !DepthTellsFromScene(members[c], model.points, *traj, t, T_undo[t].inverse(), *evidence.camera, depth_t,
                                 options.motion_threshold)) {
          if (std::find(res.unevidenced_components.begin(), res.unevidenced_components.end(), c) ==
              res.unevidenced_components.end())
            res.unevidenced_components.push_back(c);
          continue;
        }
        motion_choice = c;
        break;
      }
    }
    std::sort(res.unevidenced_components.begin(), res.unevidenced_components.end());
  }

  int skin_choice = -1;
  {
    double best = options.min_skin_fraction;
    for (int c = 0; c < nc; ++c) {
      if (static_cast<int>(members[c].size()) < std::max(1, options.min_component_points)) continue;
      const double f = res.component_skin_fraction[c];
      if (f >= best && (skin_choice < 0 || f > res.component_skin_fraction[skin_choice])) {
        best = f;
        skin_choice = c;
      }
    }
  }

  if (!options.seed_pixel.empty()) {
    const int u = options.seed_pixel[0], v = options.seed_pixel[1];
    if (input.image_width > 0 && (u < 0 || v < 0 || u >= input.image_width || v >= input.image_height)) {
      std::ostringstream s;
      s << "actor.seed_pixel=" << u << "," << v << " is off the image (" << input.image_width << "x"
        << input.image_height << ")";
      throw std::invalid_argument(s.str());
    }
    // The model point nearest to the pixel; among points about as near (a downsampled model,
    // or surfaces behind each other), the one nearest to the camera: the visible one.
    std::vector<double> pd(n);
    double best = inf;
    for (int i = 0; i < n; ++i) {
      const double du = model.pixels[i].x() - u, dv = model.pixels[i].y() - v;
      pd[i] = std::sqrt(du * du + dv * dv);
      best = std::min(best, pd[i]);
    }
    double best_z = inf;
    for (int i = 0; i < n; ++i)
      if (pd[i] <= best + 1.0 && model.points[i].z() < best_z) {
        best_z = model.points[i].z();
        res.seed_point = i;
      }
    if (best > options.seed_max_pixel_distance) {
      std::ostringstream s;
      s << "actor.seed_pixel=" << u << "," << v << ": no model point within " << options.seed_max_pixel_distance
        << " px (no valid depth there?)";
      throw std::runtime_error(s.str());
    }
    res.actor_component = res.component[res.seed_point];
    res.rule = "seed_pixel";
  } else {
    const bool try_motion = options.rule == "auto" || options.rule == "motion";
    // Under a moving camera, auto trusts motion alone: a still hand cannot be told from the
    // scene's skin-coloured things (a teddy bear, a wooden desk), and it would make no interaction.
    const bool try_skin = options.rule == "skin" || (options.rule == "auto" && T_undo.empty());
    if (try_motion && motion_choice >= 0) {
      res.actor_component = motion_choice;
      res.rule = "motion";
      if (options.rule == "auto" && skin_choice >= 0 && skin_choice != motion_choice)
        LogWarning("actor segmentation: the moving component differs from the most skin-coloured one; using motion");
    } else if (try_skin && skin_choice >= 0) {
      res.actor_component = skin_choice;
      res.rule = "skin";
    } else {
      std::ostringstream s;
      s << "actor segmentation: no actor candidate among " << nc << " components (rule " << options.rule
        << ": none with >= " << options.min_component_points << " points moves by more than "
        << options.motion_threshold << " m" << (T_undo.empty() ? "" : " against the scene's motion");
      if (!res.unevidenced_components.empty())
        s << " where the depth tells it from the scene's (" << res.unevidenced_components.size()
          << " moving components lie where the scene's motion puts them)";
      if (try_skin) s << " or is >= " << options.min_skin_fraction * 100 << " % skin-coloured";
      s << "); set actor.seed_pixel=u,v";
      throw NoActorFound(s.str());
    }
    // Seed = the strongest skin response inside the actor (informative; the component is the result).
    if (!skin.empty()) {
      float best = -1;
      for (int i : members[res.actor_component])
        if (skin[i] > best) {
          best = skin[i];
          res.seed_point = i;
        }
    }
  }

  // Pieces of the actor cut off by a gap larger than the threshold (a finger, the far side of
  // the arm) move with it from the start; the object moves only after a contact, which takes
  // the actor longer than a few frames from rest. So components near the actor that start to
  // move within merge_frames of its own motion onset join it.
  res.is_actor.assign(n, 0);
  res.actor_indices = members[res.actor_component];
  auto median_displacement = [&](int c, int t) {
    std::vector<float> d;
    for (int i : members[c]) d.push_back(displacement(t, i));
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    return static_cast<double>(d[d.size() / 2]);
  };
  if (traj && traj->frames >= 2 && options.merge_frames >= 0) {
    int t0 = -1;
    for (int t = 1; t < traj->frames && t0 < 0; ++t)
      if (median_displacement(res.actor_component, t) > options.motion_threshold) t0 = t;
    if (t0 > 0) {
      std::vector<Eigen::Vector3f> actor_pts;
      for (int i : members[res.actor_component]) actor_pts.push_back(model.points[i]);
      const PointKdTree index(actor_pts);
      const float r2 = static_cast<float>(options.merge_radius * options.merge_radius);
      const int t_end = std::min(traj->frames - 1, t0 + options.merge_frames);
      for (int c = 0; c < nc; ++c) {
        if (c == res.actor_component) continue;
        float dmin = std::numeric_limits<float>::infinity();
        for (int i : members[c]) {
          float d2 = std::numeric_limits<float>::infinity();
          index.Nearest(model.points[i], std::numeric_limits<float>::infinity(), &d2);
          dmin = std::min(dmin, d2);
        }
        if (dmin > r2) continue;
        for (int t = 1; t <= t_end; ++t)
          if (median_displacement(c, t) > options.motion_threshold) {
            res.component_motion_onset[c] = t;
            res.merged_components.push_back(c);
            res.actor_indices.insert(res.actor_indices.end(), members[c].begin(), members[c].end());
            break;
          }
      }
      std::sort(res.actor_indices.begin(), res.actor_indices.end());
    }
  }
  for (int i : res.actor_indices) res.is_actor[i] = 1;
  return res;
}

}  // namespace cmx
