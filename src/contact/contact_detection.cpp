#include "contact/contact_detection.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include "core/check.h"
#include "core/point_kdtree.h"
#include "core/proximity.h"

namespace cmx {

namespace {

// The distance held: the upper median of the finite d[from..to] (NaN when there is none).
double HeldDistance(const float* d, int from, int to) {
  std::vector<float> held;
  for (int t = from; t <= to; ++t)
    if (std::isfinite(d[t])) held.push_back(d[t]);
  if (held.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::nth_element(held.begin(), held.begin() + held.size() / 2, held.end());  // for an even count the larger middle value
  return held[held.size() / 2];
}

// The last frame in [offset, last] the hand still holds, on distances d[t - onset] of frames
// onset..last: while within hold_margin of the distance held over [onset, offset]'s second
// half (a grasp closes or drifts while the interval goes on), or, with a release window, of the
// lowest distance of the frames just before (a release departs: every measured one rises 6-13
// mm a frame; a creep is not one); never above exit_threshold; gaps of max_gap_frames allowed.
// Without refine_ends only the exit threshold bounds it.
int LastHeldFrame(const float* d, int onset, int offset, int last, const ContactOptions& options,
                  bool relative_beyond_exit = false, int held_from = -1) {
  double limit = options.exit_threshold, cap = options.exit_threshold;
  if (options.refine_ends) {
    const double held = HeldDistance(d, std::max((offset - onset) / 2, held_from - onset), offset - onset);
    // Held farther than the exit threshold (the posed segment lacks the part the hand holds):
    // that threshold says nothing about this distance; the hold is judged by the held one.
    if (relative_beyond_exit && held > options.exit_threshold) cap = held + options.hold_margin;
    if (std::isfinite(held)) limit = std::min(cap, held + options.hold_margin);
  }
  int end = offset, gap = 0;
  for (int t = offset + 1; t <= last; ++t) {
    double bound = limit;
    if (options.refine_ends && options.release_window_frames > 0) {
      float recent = std::numeric_limits<float>::infinity();
      for (int k = std::max(onset, t - options.release_window_frames); k < t; ++k) recent = std::min(recent, d[k - onset]);
      bound = std::max(bound, std::min(cap, static_cast<double>(recent) + options.hold_margin));
    }
    if (d[t - onset] <= bound) {
      end = t;
      gap = 0;
    } else if (++gap > options.max_gap_frames) {
      break;
    }
  }
  return end;
}

// The centroid of the points (squared distances d2 to the actor) within `limit` of the actor:
// where the actor touches, rather than the one sample that happens to be nearest (a hand round
// a bar is nearly equally close along the grip). `fallback` when none is.
Eigen::Vector3f BandCentroid(const std::vector<Eigen::Vector3f>& points, const std::vector<float>& d2, double limit,
                             const Eigen::Vector3f& fallback) {
  const float lim2 = static_cast<float>(limit * limit);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int count = 0;
  for (size_t k = 0; k < points.size(); ++k)
    if (d2[k] <= lim2) {
      sum += points[k].cast<double>();
      ++count;
    }
  return count ? Eigen::Vector3f((sum / count).cast<float>()) : fallback;
}

// The actor's points at frame t (*points) and their positions in `actor` (returned), less the
// points in proximity components of fewer than min_actor_component points, unless that leaves
// none. *left_out (if given): how many were left out.
std::vector<int> ActorPointsAt(const PointTrajectories& traj, const std::vector<int>& actor, int t,
                               const ContactOptions& options, std::vector<Eigen::Vector3f>* points, int* left_out) {
  std::vector<Eigen::Vector3f> all(actor.size());
  for (size_t k = 0; k < actor.size(); ++k) all[k] = traj.at(t, actor[k]);
  std::vector<int> kept;
  if (left_out) *left_out = 0;
  if (options.min_actor_component > 1) {
    std::vector<int> sizes;
    const std::vector<int> comp = ProximityComponents(all, options.actor_proximity, &sizes);
    for (size_t k = 0; k < all.size(); ++k)
      if (sizes[comp[k]] >= options.min_actor_component) kept.push_back(static_cast<int>(k));
  }
  if (kept.empty() || kept.size() == all.size()) {
    kept.resize(all.size());
    for (size_t k = 0; k < all.size(); ++k) kept[k] = static_cast<int>(k);
    *points = std::move(all);
    return kept;
  }
  if (left_out) *left_out = static_cast<int>(all.size() - kept.size());
  points->resize(kept.size());
  for (size_t k = 0; k < kept.size(); ++k) (*points)[k] = all[kept[k]];
  return kept;
}

}  // namespace

void ContactOptions::Check() const {
  CheckPositiveUpTo("enter_threshold", enter_threshold, 1.0);
  if (!(exit_threshold >= enter_threshold))
    throw std::invalid_argument("exit_threshold must be >= enter_threshold (" + std::to_string(enter_threshold) +
                                ", got " + std::to_string(exit_threshold) + ")");
  CheckRange("min_frames", min_frames, 1, 1000000);
  CheckRange("exit_threshold", exit_threshold, enter_threshold, 1.0);
  CheckRange("max_gap_frames", max_gap_frames, 0, 1000000);
  CheckPositiveUpTo("hold_margin", hold_margin, 1.0);
  CheckRange("release_window_frames", release_window_frames, 0, 1000000);
  CheckOneOf("point", point, {"centroid", "closest_pair"});
  CheckRange("point_band", point_band, 0.0, 1.0);
  CheckRange("min_actor_component", min_actor_component, 1, 100000000);
  CheckPositiveUpTo("actor_proximity", actor_proximity, 1.0);
}

std::vector<std::pair<int, int>> ContactIntervals(const std::vector<float>& distance, const ContactOptions& options) {
  options.Check();
  // 1. Hysteresis: enter below enter_threshold, stay until above exit_threshold.
  std::vector<std::pair<int, int>> raw;
  bool in = false;
  const int n = static_cast<int>(distance.size());
  for (int t = 0; t < n; ++t) {
    const double d = std::isfinite(distance[t]) ? distance[t] : std::numeric_limits<double>::infinity();
    if (!in && d < options.enter_threshold) {
      in = true;
      raw.push_back({t, t});
    } else if (in && d > options.exit_threshold) {
      in = false;
    }
    if (in) raw.back().second = t;
  }
  // 2. Merge intervals separated by short gaps (a one-frame loss of contact is noise).
  std::vector<std::pair<int, int>> merged;
  for (const auto& r : raw) {
    if (!merged.empty() && r.first - merged.back().second - 1 <= options.max_gap_frames)
      merged.back().second = r.second;
    else
      merged.push_back(r);
  }
  // 3. The ends where the distance comes within hold_margin of the one held in contact (the
  // interval's median). Why: the tracked hand points are the back of the hand, so the distance
  // that means "touching" depends on the hand, the view and the tracker's lag (15-25 mm measured);
  // a fixed threshold generous enough to fire everywhere fires 1-3 frames early on the approach.
  // The approach's last few millimetres, relative to the grasp, do not depend on those.
  // With offset_to_release the offset then goes on through the hysteresis interval while the
  // hand does not depart, as on the posed object: with kinect noise the tracked hand can drift
  // 10 mm off the distance it held while it still holds (door, seed 3: 12 frames).
  if (options.refine_ends)
    for (auto& m : merged) {
      const double held = HeldDistance(distance.data(), m.first, m.second);
      if (!std::isfinite(held)) continue;
      const int raw_end = m.second;
      const double limit = held + options.hold_margin;
      auto within = [&](int t, double l) { return std::isfinite(distance[t]) && distance[t] <= l; };
      while (!within(m.first, limit)) ++m.first;  // stops at the median frame at the latest
      // The offset against the hold it ends: where the grasp closed during the interaction
      // (kinect pitcher seed 2: 16 mm, then 2-5 mm), the whole interval's median lets a slow
      // departure pass for a hold. Never looser than the whole interval's.
      double offset_limit = limit;
      if (options.offset_from_second_half) {
        const double late = HeldDistance(distance.data(), m.first + (raw_end - m.first) / 2, raw_end);
        if (std::isfinite(late)) offset_limit = std::min(limit, late + options.hold_margin);
      }
      while (m.second > m.first && !within(m.second, offset_limit)) --m.second;
      if (options.offset_to_release) m.second = LastHeldFrame(distance.data() + m.first, m.first, m.second, raw_end, options);
    }
  // 4. Minimum duration (a one-frame touch is noise).
  std::vector<std::pair<int, int>> out;
  for (const auto& m : merged)
    if (m.second - m.first + 1 >= options.min_frames) out.push_back(m);
  return out;
}

ContactResult DetectContacts(const ContactInput& input, const ContactOptions& options) {
  options.Check();
  if (!input.trajectories || !input.is_actor) throw std::invalid_argument("DetectContacts: missing input");
  const PointTrajectories& traj = *input.trajectories;
  const std::vector<uint8_t>& is_actor = *input.is_actor;
  if (static_cast<int>(is_actor.size()) != traj.points)
    throw std::invalid_argument("DetectContacts: " + std::to_string(is_actor.size()) + " labels for " +
                                std::to_string(traj.points) + " points");
  if (input.first_rows && static_cast<int>(input.first_rows->size()) != traj.points)
    throw std::invalid_argument("DetectContacts: " + std::to_string(input.first_rows->size()) + " first rows for " +
                                std::to_string(traj.points) + " points");
  std::vector<int> actor_all, background_all;
  for (int i = 0; i < traj.points; ++i) (is_actor[i] ? actor_all : background_all).push_back(i);
  if (actor_all.empty()) throw std::invalid_argument("contact detection: no actor points");
  if (background_all.empty()) throw std::invalid_argument("contact detection: no background points");

  const int frames = traj.frames;
  ContactResult res;
  res.distance.assign(frames, 0.f);
  res.closest_actor.assign(frames, -1);
  res.closest_background.assign(frames, -1);
  res.point.assign(frames, Eigen::Vector3f::Zero());
  res.actor_points_left_out.assign(frames, 0);
  const bool centroid = options.point == "centroid";

  // Frames are independent: each builds its own tree, so the result does not depend on threads.
#pragma omp parallel for schedule(dynamic, 1)
  for (int t = 0; t < frames; ++t) {
    // The points seen by frame t (all, unless the model grew).
    std::vector<int> actor_seen, background_seen;
    if (input.first_rows) {
      for (int i : actor_all)
        if ((*input.first_rows)[i] <= t) actor_seen.push_back(i);
      for (int i : background_all)
        if ((*input.first_rows)[i] <= t) background_seen.push_back(i);
    }
    const std::vector<int>& actor = input.first_rows ? actor_seen : actor_all;
    const std::vector<int>& background = input.first_rows ? background_seen : background_all;
    if (actor.empty() || background.empty()) {  // one side not seen yet: no distance, far
      res.distance[t] = std::numeric_limits<float>::infinity();
      continue;
    }
    std::vector<Eigen::Vector3f> a;
    const std::vector<int> kept = ActorPointsAt(traj, actor, t, options, &a, &res.actor_points_left_out[t]);
    const PointKdTree index(a);
    std::vector<Eigen::Vector3f> b(background.size());
    std::vector<float> d2(background.size());
    float best = std::numeric_limits<float>::infinity();
    size_t best_k = 0;
    int best_j = 0;
    for (size_t k = 0; k < background.size(); ++k) {
      b[k] = traj.at(t, background[k]);
      float dd = 0;
      const int j = index.Nearest(b[k], std::numeric_limits<float>::infinity(), &dd);
      d2[k] = dd;
      if (dd < best) {  // strict: the lowest index wins ties
        best = dd;
        best_k = k;
        best_j = j;
      }
    }
    const float dmin = std::sqrt(best);
    res.distance[t] = dmin;
    res.closest_background[t] = background[best_k];
    res.closest_actor[t] = actor[kept[best_j]];
    const Eigen::Vector3f& pb = b[best_k];
    res.point[t] = centroid ? BandCentroid(b, d2, dmin + options.point_band, pb) : Eigen::Vector3f(0.5f * (a[best_j] + pb));
  }

  for (const auto& [on, off] : ContactIntervals(res.distance, options)) {
    ContactInterval ci;
    ci.onset = on;
    ci.offset = off;
    ci.min_distance = std::numeric_limits<double>::infinity();
    for (int t = on; t <= off; ++t) {
      ci.points.push_back(res.point[t]);
      ci.min_distance = std::min<double>(ci.min_distance, res.distance[t]);
    }
    res.interactions.push_back(std::move(ci));
  }
  return res;
}

PosedContact HoldContactOnPosedObject(const PointTrajectories& traj, const std::vector<int>& actor,
                                      const std::vector<int>& segment, int onset, int offset, int last,
                                      const std::vector<Eigen::Isometry3d>& motion, const ContactOptions& options,
                                      int held_from) {
  options.Check();
  if (!(0 <= onset && onset <= offset && offset <= last && last < traj.frames))
    throw std::invalid_argument("HoldContactOnPosedObject: frames " + std::to_string(onset) + " <= " +
                                std::to_string(offset) + " <= " + std::to_string(last) + " not within the " +
                                std::to_string(traj.frames) + " trajectory frames");
  if (static_cast<int>(motion.size()) != last - onset + 1)
    throw std::invalid_argument("HoldContactOnPosedObject: " + std::to_string(motion.size()) + " poses for frames " +
                                std::to_string(onset) + ".." + std::to_string(last));
  if (actor.empty() || segment.empty()) throw std::invalid_argument("HoldContactOnPosedObject: no actor or no segment points");
  for (const std::vector<int>* ids : {&actor, &segment})
    for (int i : *ids)
      if (i < 0 || i >= traj.points)
        throw std::invalid_argument("HoldContactOnPosedObject: point " + std::to_string(i) + " outside the " +
                                    std::to_string(traj.points) + " trajectories");
  const int frames = last - onset + 1;
  PosedContact res;
  res.distance.assign(frames, 0.f);
  std::vector<Eigen::Vector3f> midpoint(frames);
  // Frames are independent (each its own tree): the same on any thread count.
#pragma omp parallel for schedule(dynamic, 1)
  for (int f = 0; f < frames; ++f) {
    const int t = onset + f;
    std::vector<Eigen::Vector3f> a;
    ActorPointsAt(traj, actor, t, options, &a, nullptr);
    const PointKdTree index(a);
    const Eigen::Isometry3f T = motion[f].cast<float>();
    float best = std::numeric_limits<float>::infinity();
    Eigen::Vector3f pb = Eigen::Vector3f::Zero(), pa = pb;
    std::vector<Eigen::Vector3f> posed(segment.size());
    std::vector<float> d2(segment.size());
    for (size_t k = 0; k < segment.size(); ++k) {
      posed[k] = T * traj.at(onset, segment[k]);
      float dd = 0;
      const int j = index.Nearest(posed[k], std::numeric_limits<float>::infinity(), &dd);
      d2[k] = dd;
      if (dd < best) {  // strict: the lowest index wins ties
        best = dd;
        pb = posed[k];
        pa = a[j];
      }
    }
    res.distance[f] = std::sqrt(best);
    if (t <= offset) continue;  // only frames after the offset can be added
    midpoint[f] = options.point == "centroid" ? BandCentroid(posed, d2, res.distance[f] + options.point_band, pb)
                                              : Eigen::Vector3f(0.5f * (pa + pb));
  }
  res.offset = LastHeldFrame(res.distance.data(), onset, offset, last, options, options.posed_hold_beyond_exit,
                             std::min(held_from, offset));
  for (int t = offset + 1; t <= res.offset; ++t) res.points.push_back(midpoint[t - onset]);
  return res;
}

}  // namespace cmx
