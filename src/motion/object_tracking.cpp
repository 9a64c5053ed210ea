// object.track_on_frames: the object's poses by rigid ICP of a growing object model to each
// frame (see TrackObjectOnFrames in object_motion.h).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <exception>
#include <memory>
#include <stdexcept>
#include <unordered_set>
#include <vector>

#include "core/log.h"
#include "core/point_kdtree.h"
#include "motion/object_motion.h"
#include "registration/correspondence.h"
#include "registration/pixel_grid_nearest.h"
#include "registration/rigid_icp.h"

namespace cmx {
namespace {

// Occupancy of cubic cells of the object model (object coordinates): where the model already
// has a point, a frame point adds nothing.
class VoxelSet {
 public:
  explicit VoxelSet(double size) : inv_(1.0 / size) {}
  void Insert(const Eigen::Vector3f& p) { cells_.insert(Key(p)); }
  bool Contains(const Eigen::Vector3f& p) const { return cells_.count(Key(p)) > 0; }

 private:
  int64_t Key(const Eigen::Vector3f& p) const {
    // 21 bits per axis: +-1 km at 1 mm cells, far beyond any scene.
    auto c = [&](float v) { return (static_cast<int64_t>(std::floor(v * inv_)) + (1 << 20)) & ((1 << 21) - 1); };
    return (c(p.x()) << 42) | (c(p.y()) << 21) | c(p.z());
  }
  double inv_;
  std::unordered_set<int64_t> cells_;
};

// The rigid ICP of `model` to `frame` from each start: on the frame's pixel grid when the camera
// is known (the kd-tree's pairs for a fraction of its distance tests), else on one kd-tree. The
// starts run side by side, one per thread, each ICP's loop over its points on its own thread: a
// fit is the same on any thread count, and 2-3 starts keep two threads busier than 5 chunks.
std::vector<RigidIcpResult> FitFromStarts(const PointCloud& model, const PointCloud& frame,
                                          const std::vector<Eigen::Isometry3d>& starts, const RigidIcpOptions& ro,
                                          const Camera* camera) {
  std::unique_ptr<PixelGridNearest> grid;
  std::unique_ptr<PointKdTree> tree;
  if (camera)
    grid = std::make_unique<PixelGridNearest>(frame, *camera);
  else
    tree = std::make_unique<PointKdTree>(frame.points);
  auto fit = [&](int s) {
    return grid ? RegisterRigidIcp(model, frame, ro, starts[s], *grid) : RegisterRigidIcp(model, frame, ro, starts[s], tree.get());
  };
  const int count = static_cast<int>(starts.size());
  std::vector<RigidIcpResult> fits(starts.size());
  std::vector<std::exception_ptr> errors(starts.size());
#pragma omp parallel for schedule(dynamic, 1) if (count > 1)
  for (int s = 0; s < count; ++s) {
    try {
      fits[s] = fit(s);
    } catch (...) {
      errors[s] = std::current_exception();
    }
  }
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
  return fits;
}

// Every k-th point of the model, k the least that leaves at most max_points: a pose needs far
// fewer pairs than a grown model's 20k points, and the subset spans the whole model.
PointCloud IcpSubset(const PointCloud& model, int max_points) {
  const size_t n = model.size(), k = (n + max_points - 1) / max_points;
  PointCloud sub;
  for (size_t i = 0; i < n; i += k) sub.push_back_from(model, i);
  return sub;
}

}  // namespace

void TrackObjectOnFrames(const ObjectMotionInput& in, const ObjectMotionOptions& options, ObjectMotionResult* res) {
  const PointTrajectories& traj = *in.trajectories;
  const int on = in.onset, frames = static_cast<int>(res->motion.size());
  if (!in.frame_cloud || !in.normals || res->segment.size() < 10 || frames < 2) return;
  const bool with_colors = in.colors && in.colors->size() == static_cast<size_t>(traj.points);
  // The object model in object coordinates (the camera frame at onset): the segment, then the
  // frames' new surface.
  PointCloud model;
  VoxelSet occupied(options.track_grow_spacing);
  for (int i : res->segment) {
    const Eigen::Vector3f p = traj.at(on, i);
    occupied.Insert(p);
    model.points.push_back(p);
    model.normals.push_back((*in.normals)[i]);
    if (with_colors) model.colors.push_back((*in.colors)[i]);
  }
  // Everything tracked that is not the object (actor, other background): frame points near it
  // are not the object's new surface.
  std::vector<uint8_t> in_segment(traj.points, 0);
  for (int i : res->segment) in_segment[i] = 1;
  std::vector<int> others;
  for (int i = 0; i < traj.points; ++i)
    if (!in_segment[i]) others.push_back(i);

  RigidIcpOptions ro;
  ro.max_iterations = options.track_iterations;
  ro.convergence_energy_ratio = options.track_convergence_energy_ratio;
  ro.max_distance = options.track_max_distance;
  ro.point_to_point_weight = 0;  // as the refinement: pure point-to-plane
  ro.min_constraint_ratio = options.track_min_constraint;
  ro.max_chromaticity_difference = options.track_max_color_difference;
  const float grow2 = static_cast<float>(options.track_grow_distance * options.track_grow_distance);
  const float clear2 = static_cast<float>(options.track_clear_distance * options.track_clear_distance);
  const float max_c2 = static_cast<float>(options.track_max_color_difference * options.track_max_color_difference);
  const float min_cos = 0.5f;  // the ICP's 60 degree normal test
  // The last tracked pose, the motion per frame before it, and the frames since.
  Eigen::Isometry3d previous = Eigen::Isometry3d::Identity(), velocity = previous;
  int since = 1;
  for (int f = 1; f < frames; ++f) {
    const int t = on + f;
    Stopwatch sw;
    const PointCloud target = in.frame_cloud(t);
    res->seconds.track_read += sw.seconds();
    sw.reset();
    // Starts: the last tracked pose, and it moved on at its velocity (a pitcher turns a few
    // degrees per frame) over the frames since. The trajectories' pose only where it agrees
    // with the latter within track_max_correction: on a box or a cylinder a pose turned far
    // away can fit more pairs (its top face fits at any turn), so the tracker keeps its own
    // identity.
    Eigen::Isometry3d ahead = previous;
    for (int k = 0; k < since; ++k) ahead = velocity * ahead;
    std::vector<Eigen::Isometry3d> starts = {previous, ahead};
    double apart = 0;
    for (int i : res->segment) {
      const Eigen::Vector3d x = traj.at(on, i).cast<double>();
      apart = std::max(apart, (res->motion[f] * x - ahead * x).norm());
    }
    const bool from_trajectories = apart <= options.track_max_correction;
    if (from_trajectories) starts.push_back(res->motion[f]);
    std::vector<RigidIcpResult> tried;
    try {
      const PointCloud subset = static_cast<int>(model.size()) > options.track_icp_max_points
                                    ? IcpSubset(model, options.track_icp_max_points)
                                    : PointCloud();
      tried = FitFromStarts(subset.empty() ? model : subset, target, starts, ro, in.camera);
    } catch (const std::invalid_argument& e) {
      LogWarning("object tracking: no pose at frame " + std::to_string(t) + ": " + e.what());
    }
    res->seconds.track_icp += sw.seconds();
    // Among the results with nearly the most pairs (a lagging pose keeps almost as many), the
    // closest fit.
    RigidIcpResult best;
    best.correspondences = -1;
    int most = 0;
    for (const RigidIcpResult& r : tried) most = std::max(most, r.correspondences);
    for (const RigidIcpResult& r : tried)
      if (r.correspondences >= 0.9 * most && (best.correspondences < 0 || r.rmse < best.rmse)) best = r;
    // The trajectories' start when it fits as well (rmse within 10 % + 0.1 mm): the directions
    // the frame leaves free (a panel's slide in its plane) then keep the trajectories' values
    // instead of the tracker's accumulated ones. Without this (the closest fit only): door
    // 320x240 mean ADD 4.5 -> 8.3 mm.
    if (from_trajectories && tried.size() == starts.size()) {
      const RigidIcpResult& r = tried.back();  // the trajectories' start is the last
      if (r.correspondences >= 0.9 * most && r.rmse <= 1.1 * best.rmse + 1e-4) best = r;
    }
    // Too few pairs (the object hidden, out of view, a frame without depth): the trajectories'
    // pose stands for this frame; the tracker goes on from its last pose.
    if (best.correspondences < options.track_min_pairs) {
      ++since;
      continue;
    }
    // Re-orthonormalized: the constant-velocity start multiplies poses every frame, so
    // rounding in the rotations would grow geometrically over a long interaction.
    Eigen::Isometry3d T = best.T_target_source;
    T.linear() = Eigen::Quaterniond(T.linear()).normalized().toRotationMatrix();
    res->motion[f] = T;
    if (since == 1) velocity = T * previous.inverse();  // after a gap the old one stays
    previous = T;
    since = 1;
    ++res->tracked_frames;
    if (static_cast<int>(model.size()) >= options.track_max_points) continue;
    sw.reset();

    // Growth: frame points next to the posed model (within track_grow_distance), in an empty
    // cell, with the nearest model point's colour and facing, and clear of everything else
    // tracked. Serial and in frame order: the same model on any thread count.
    std::vector<Eigen::Vector3f> posed(model.size()), other_pts(others.size());
    const Eigen::Isometry3f Tf = T.cast<float>();
    for (size_t k = 0; k < model.size(); ++k) posed[k] = Tf * model.points[k];
    for (size_t k = 0; k < others.size(); ++k) other_pts[k] = traj.at(t, others[k]);
    const PointKdTree model_tree(posed);
    // Only frame points inside the posed model's box, widened by the growth distance, can be
    // near it; the tree of everything else is built when a point first needs it.
    Eigen::AlignedBox3f reach;
    for (const Eigen::Vector3f& p : posed) reach.extend(p);
    const float margin = static_cast<float>(options.track_grow_distance) * 1.001f + 1e-6f;
    reach.min().array() -= margin;
    reach.max().array() += margin;
    std::unique_ptr<PointKdTree> other_tree;
    const Eigen::Isometry3f Tinv = Tf.inverse();
    const Eigen::Matrix3f R = Tf.linear();
    const bool colors = with_colors && target.colors.size() == target.size();
    const size_t before = model.size();
    for (size_t k = 0; k < target.size() && static_cast<int>(model.size()) < options.track_max_points; ++k) {
      const Eigen::Vector3f& y = target.points[k];
      if (!reach.contains(y)) continue;
      const int m = model_tree.Nearest(y, grow2);
      if (m < 0) continue;
      const Eigen::Vector3f local = Tinv * y;
      if (occupied.Contains(local)) continue;
      if ((R * model.normals[m]).dot(target.normals[k]) < min_cos) continue;
      if (colors && (Chromaticity(target.colors[k]) - Chromaticity(model.colors[m])).squaredNorm() > max_c2) continue;
      if (!other_tree && !other_pts.empty()) other_tree = std::make_unique<PointKdTree>(other_pts);
      if (other_tree && other_tree->Nearest(y, clear2) >= 0) continue;
      occupied.Insert(local);
      model.points.push_back(local);
      model.normals.push_back(R.transpose() * target.normals[k]);
      if (with_colors) model.colors.push_back(colors ? target.colors[k] : model.colors[m]);
    }
    res->grown_points += static_cast<int>(model.size() - before);
    res->seconds.track_grow += sw.seconds();
  }
}

}  // namespace cmx
