#include "motion/object_motion.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include <tuple>

#include "core/check.h"
#include "core/log.h"
#include "registration/rigid_estimation.h"
#include "segmentation/spectral_clustering.h"

namespace cmx {

void ObjectMotionOptions::Check() const {
  CheckPositiveUpTo("neighbourhood_radius", neighbourhood_radius, 10.0);
  CheckRange("max_cluster_points", max_cluster_points, 10, 20000);
  CheckPositiveUpTo("similarity_sigma", similarity_sigma, 10.0);
  CheckRange("kmeans_restarts", kmeans_restarts, 1, 1000);
  CheckRange("min_cluster_fraction", min_cluster_fraction, 0.0, 0.5);
  CheckRange("fragment_motion_ratio", fragment_motion_ratio, 0.0, 1.0);
  CheckRange("max_fragment_splits", max_fragment_splits, 0, 100);
  CheckRange("ransac_iterations", ransac_iterations, 1, 1000000);
  CheckPositiveUpTo("ransac_threshold", ransac_threshold, 1.0);
  CheckPositiveUpTo("inlier_threshold", inlier_threshold, 1.0);
  CheckRange("min_inlier_fraction", min_inlier_fraction, 0.0, 1.0);
  CheckRange("closer_to_motion_ratio", closer_to_motion_ratio, 0.0, 1.0);
  CheckRange("closer_to_motion_far_ratio", closer_to_motion_far_ratio, 0.0, 1.0);
  CheckRange("join_moved_distance", join_moved_distance, 0.0, 10.0);
  CheckRange("min_motion", min_motion, 0.0, 10.0);
  CheckRange("evidence_frames", evidence_frames, 0, 1000000);
  CheckPositiveUpTo("evidence_threshold", evidence_threshold, 10.0);
  CheckRange("evidence_min_votes", evidence_min_votes, 1, 1000000);
  CheckPositiveUpTo("track_grow_spacing", track_grow_spacing, 1.0);
  CheckRange("track_grow_distance", track_grow_distance, 0.0, 1.0);
  CheckRange("track_clear_distance", track_clear_distance, 0.0, 1.0);
  CheckRange("track_min_constraint", track_min_constraint, 0.0, 1.0);
  CheckRange("track_iterations", track_iterations, 1, 1000);
  CheckRange("track_convergence_energy_ratio", track_convergence_energy_ratio, 0.0, 1.0);
  CheckPositiveUpTo("track_max_distance", track_max_distance, 1.0);
  CheckPositiveUpTo("track_max_correction", track_max_correction, 1.0);
  CheckRange("track_max_color_difference", track_max_color_difference, 0.0, 2.0);
  CheckRange("track_min_pairs", track_min_pairs, 6, 100000000);
  CheckRange("track_max_points", track_max_points, 10, 100000000);
  CheckRange("track_icp_max_points", track_icp_max_points, 10, 100000000);
}

namespace {

// One frame's motion (onset -> frame) by RANSAC with the stage's budget and threshold, seeded
// per frame, so that frames run in any order on any thread count.
RansacRigidResult FrameMotionRansac(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Vector3f>& dst,
                                    const ObjectMotionOptions& options, unsigned long seed, int frame) {
  RigidRansacOptions ro;
  ro.max_iterations = options.ransac_iterations;
  ro.inlier_threshold = options.ransac_threshold;
  ro.seed = seed + 0x9E3779B97F4A7C15ull * static_cast<unsigned long>(frame);
  return EstimateRigidRansac(src, dst, ro);
}

}  // namespace

void ExtendObjectMotion(const PointTrajectories& traj, int onset, int new_offset, const ObjectMotionOptions& options,
                        unsigned long seed, ObjectMotionResult* res) {
  const int first = onset + static_cast<int>(res->motion.size());
  if (new_offset < first || res->segment.size() < 3) return;
  if (new_offset >= traj.frames)
    throw std::invalid_argument("ExtendObjectMotion: frame " + std::to_string(new_offset) + " beyond the " +
                                std::to_string(traj.frames) + " trajectory frames");
  std::vector<Eigen::Vector3f> src(res->segment.size());
  for (size_t k = 0; k < src.size(); ++k) src[k] = traj.at(onset, res->segment[k]);
  const int added = new_offset - first + 1;
  std::vector<RansacRigidResult> fits(added);
#pragma omp parallel for schedule(dynamic, 1)
  for (int f = 0; f < added; ++f) {
    std::vector<Eigen::Vector3f> dst(src.size());
    for (size_t k = 0; k < src.size(); ++k) dst[k] = traj.at(first + f, res->segment[k]);
    fits[f] = FrameMotionRansac(src, dst, options, seed, first + f);
  }
  for (int f = 0; f < added; ++f) {
    const int t = first + f;
    const Eigen::Isometry3f T = fits[f].T_dst_src.cast<float>();
    double s2 = 0;
    for (size_t k = 0; k < src.size(); ++k) s2 += (T * src[k] - traj.at(t, res->segment[k])).squaredNorm();
    res->motion.push_back(fits[f].T_dst_src);
    res->ransac_inliers.push_back(static_cast<int>(fits[f].inliers.size()));
    res->motion_inliers.push_back(static_cast<int>(fits[f].inliers.size()));
    res->residual_rms.push_back(std::sqrt(s2 / static_cast<double>(src.size())));
  }
  res->extended_frames += added;
}

std::vector<int> ConsistentInliers(const std::vector<std::vector<uint8_t>>& inlier, double fraction) {
  if (inlier.empty()) return {};
  const size_t n = inlier[0].size();
  const int frames = static_cast<int>(inlier.size());
  // Small epsilon so fraction 1 means exactly all frames and e.g. 0.9 of 10 frames means 9.
  const int need = std::max(1, static_cast<int>(std::ceil(fraction * frames - 1e-9)));
  std::vector<int> keep;
  for (size_t i = 0; i < n; ++i) {
    int c = 0;
    for (int t = 0; t < frames; ++t) c += inlier[t][i] != 0;
    if (c >= need) keep.push_back(static_cast<int>(i));
  }
  return keep;
}

Eigen::Matrix3d PrincipalAxes(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& view_from) {
  if (points.size() < 3) return Eigen::Matrix3d::Identity();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p.cast<double>();
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d d = p.cast<double>() - mean;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Eigen::Vector3d x = es.eigenvectors().col(2), z = es.eigenvectors().col(0);
  if (z.dot(view_from - mean) < 0) z = -z;
  Eigen::Index arg = 0;
  x.cwiseAbs().maxCoeff(&arg);
  if (x[arg] < 0) x = -x;
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = z.cross(x).normalized();
  R.col(2) = z;
  return R;
}

namespace {

// Step 4b of SegmentObject: every background point votes, frame by frame, for the place the
// frame's depth confirms: where the object's motion puts it, or where it was. Edits the segment.
void ApplyFrameEvidence(const ObjectMotionInput& in, const ObjectMotionOptions& options, const std::vector<int>& background,
                        const std::vector<int>& failed, ObjectMotionResult* res) {
  const PointTrajectories& traj = *in.trajectories;
  const int on = in.onset, frames = static_cast<int>(res->motion.size());
  const Camera& cam = *in.camera;
  auto check_depth_size = [&](const DepthImage& d, int frame) {
    if (d.width != cam.width || d.height != cam.height)
      throw std::runtime_error("object segmentation: depth of frame " + std::to_string(frame) + " is " +
                               std::to_string(d.width) + "x" + std::to_string(d.height) + ", the camera " +
                               std::to_string(cam.width) + "x" + std::to_string(cam.height));
  };
  const float tau = static_cast<float>(options.evidence_threshold);
  // Does frame `d` show a surface at p's depth (within tau) at p's pixel (`interior`: and at
  // its 4 neighbours, so a point next to an object's silhouette, where one pixel decides,
  // gets no answer)? Something nearer (the hand) or no depth: no. With the point's normal n the
  // depth expected at each pixel is that of p's tangent plane along the pixel's ray, so that a
  // surface seen at a grazing angle (a drawer's inside wall, 3 cm of depth per pixel) can answer.
  const bool with_normals = options.evidence_tangent_plane && in.normals;  // sizes checked by SegmentObject
  auto fits = [&](const DepthImage& d, const Eigen::Vector3f& p, const Eigen::Vector3f* n, bool interior) {
    if (!(p.z() > 0)) return false;
    const Eigen::Vector2f uv = cam.Project(p);
    const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
    const int m = interior ? 1 : 0;
    if (u < m || v < m || u >= d.width - m || v >= d.height - m) return false;
    const float np = n ? n->dot(p) : 0.f;
    auto expected = [&](int uu, int vv) {
      if (!n) return p.z();
      const Eigen::Vector3f ray(static_cast<float>((uu - cam.cx) / cam.fx), static_cast<float>((vv - cam.cy) / cam.fy), 1.f);
      const float nr = n->dot(ray);
      if (std::abs(nr) < 0.1f * ray.norm()) return p.z();  // edge-on: the plane says nothing
      // Where the plane is within half the tolerance of the point's own depth (surfaces facing
      // the camera) the point's depth: a noisy normal would only add its error there.
      const float z = np / nr;
      return std::abs(z - p.z()) < 0.5f * tau ? p.z() : z;
    };
    auto at_depth = [&](int uu, int vv) {
      const float z = *d.at(uu, vv);
      return z > 0 && std::abs(z - expected(uu, vv)) < tau;
    };
    if (!at_depth(u, v)) return false;
    return !interior || (at_depth(u - 1, v) && at_depth(u + 1, v) && at_depth(u, v - 1) && at_depth(u, v + 1));
  };
  // A surface that was already there at onset (a wall the point would slide along) is no
  // evidence of motion.
  const DepthImage d_onset = in.depth(on);
  check_depth_size(d_onset, on);
  const int examined = options.evidence_frames > 0 ? std::min(options.evidence_frames, frames - 1) : frames - 1;
  std::vector<int> moved_votes(background.size(), 0), static_votes(background.size(), 0);
  for (int m = 0; m < examined; ++m) {
    const int f = 1 + static_cast<int>((static_cast<long long>(m) * (frames - 1)) / examined);
    if (failed[f]) continue;
    const DepthImage d = in.depth(on + f);
    check_depth_size(d, on + f);
    const Eigen::Isometry3f T = res->motion[f].cast<float>();
#pragma omp parallel for schedule(static)
    for (int k = 0; k < static_cast<int>(background.size()); ++k) {
      const Eigen::Vector3f x = traj.at(on, background[k]);
      const Eigen::Vector3f y = T * x;
      if ((y - x).norm() < 2 * tau) continue;  // the hypotheses coincide here
      Eigen::Vector3f nx, ny;
      if (with_normals) {
        nx = (*in.normals)[background[k]];
        ny = T.linear() * nx;
      }
      const Eigen::Vector3f* pnx = with_normals ? &nx : nullptr;
      const Eigen::Vector3f* pny = with_normals ? &ny : nullptr;
      const bool at_moved = fits(d, y, pny, true) && !fits(d_onset, y, pny, false), at_static = fits(d, x, pnx, true);
      if (at_moved && !at_static) ++moved_votes[k];
      if (at_static && !at_moved) ++static_votes[k];
    }
  }
  std::vector<uint8_t> in_segment(traj.points, 0);
  for (int i : res->segment) in_segment[i] = 1;
  const int need = options.evidence_min_votes;
  for (size_t k = 0; k < background.size(); ++k) {
    const int i = background[k];
    if (!in_segment[i] && moved_votes[k] >= need && moved_votes[k] > 2 * static_votes[k]) {
      in_segment[i] = 1;
      ++res->evidence_added;
    } else if (in_segment[i] && static_votes[k] >= need && static_votes[k] > 2 * moved_votes[k]) {
      in_segment[i] = 0;
      ++res->evidence_removed;
    }
  }
  res->segment.clear();
  for (int i = 0; i < traj.points; ++i)
    if (in_segment[i]) res->segment.push_back(i);
}

// The model indices that are not the actor's, ascending.
std::vector<int> BackgroundPoints(const std::vector<uint8_t>& is_actor) {
  std::vector<int> background;
  for (int i = 0; i < static_cast<int>(is_actor.size()); ++i)
    if (!is_actor[i]) background.push_back(i);
  return background;
}

// Step 4a of SegmentObject: background points outside the segment whose trajectory stays close
// to the object's motion and much closer to it than to their onset position join it.
void AddPointsCloserToTheMotion(const PointTrajectories& traj, int on, const std::vector<int>& background,
                                const std::vector<int>& failed, const ObjectMotionOptions& options,
                                ObjectMotionResult* res) {
  const int frames = static_cast<int>(res->motion.size());
  std::vector<uint8_t> in_segment(traj.points, 0);
  for (int i : res->segment) in_segment[i] = 1;
  std::vector<Eigen::Isometry3f> motion(frames);
  for (int f = 0; f < frames; ++f) motion[f] = res->motion[f].cast<float>();
  const double th = options.inlier_threshold, ratio = options.closer_to_motion_ratio;
  const double far_ratio = options.closer_to_motion_far_ratio;
  std::vector<uint8_t> add(background.size(), 0);
#pragma omp parallel for schedule(static)
  for (int k = 0; k < static_cast<int>(background.size()); ++k) {
    const int i = background[k];
    if (in_segment[i]) continue;
    const Eigen::Vector3f x = traj.at(on, i);
    double moved2 = 0, static2 = 0, moved_max = 0;
    int used = 0;
    for (int f = 1; f < frames; ++f) {
      if (failed[f]) continue;
      const Eigen::Vector3f p = traj.at(on + f, i);
      const double dm = (motion[f] * x - p).norm(), ds = (x - p).norm();
      moved2 += dm * dm;
      static2 += ds * ds;
      moved_max = std::max(moved_max, dm);
      ++used;
    }
    if (used == 0) continue;
    const double moved_rms = std::sqrt(moved2 / used), static_rms = std::sqrt(static2 / used);
    add[k] = (moved_rms < th && moved_rms < ratio * static_rms && moved_max < 2 * th) ||
             (static_rms >= 3 * th && moved_rms < far_ratio * static_rms);
  }
  for (size_t k = 0; k < background.size(); ++k)
    if (add[k]) {
      res->segment.push_back(background[k]);
      ++res->closer_added;
    }
  std::sort(res->segment.begin(), res->segment.end());
}

}  // namespace

int AddPointsCloserToTheHeldMotion(const PointTrajectories& traj, const std::vector<uint8_t>& is_actor, int onset,
                                   const ObjectMotionOptions& options, ObjectMotionResult* res) {
  options.Check();
  const int frames = static_cast<int>(res->motion.size());
  if (static_cast<int>(is_actor.size()) != traj.points || onset < 0 || onset + frames > traj.frames)
    throw std::invalid_argument("AddPointsCloserToTheHeldMotion: " + std::to_string(frames) + " poses from frame " +
                                std::to_string(onset) + " and " + std::to_string(is_actor.size()) +
                                " labels for trajectories of " + std::to_string(traj.frames) + " frames, " +
                                std::to_string(traj.points) + " points");
  if (options.closer_to_motion_ratio <= 0 || frames < 2) return 0;
  const std::vector<int> background = BackgroundPoints(is_actor);
  const int before = res->closer_added;
  AddPointsCloserToTheMotion(traj, onset, background, std::vector<int>(frames, 0), options, res);
  const int added = res->closer_added - before;
  res->closer_added_on_hold += added;
  return added;
}

ObjectMotionResult SegmentObject(const ObjectMotionInput& in, const ObjectMotionOptions& options) {
  options.Check();
  if (!in.trajectories || !in.is_actor) throw std::invalid_argument("SegmentObject: missing input");
  const PointTrajectories& traj = *in.trajectories;
  const std::vector<uint8_t>& is_actor = *in.is_actor;
  if (static_cast<int>(is_actor.size()) != traj.points)
    throw std::invalid_argument("SegmentObject: " + std::to_string(is_actor.size()) + " labels for " +
                                std::to_string(traj.points) + " points");
  if (in.onset < 0 || in.offset >= traj.frames || in.onset > in.offset)
    throw std::invalid_argument("SegmentObject: interaction " + std::to_string(in.onset) + ".." +
                                std::to_string(in.offset) + " outside frames 0.." + std::to_string(traj.frames - 1));
  if (in.track_through >= traj.frames)
    throw std::invalid_argument("SegmentObject: track_through " + std::to_string(in.track_through) +
                                " outside frames 0.." + std::to_string(traj.frames - 1));
  if (in.normals && in.normals->size() != static_cast<size_t>(traj.points))
    throw std::invalid_argument("SegmentObject: " + std::to_string(in.normals->size()) + " normals for " +
                                std::to_string(traj.points) + " trajectories");
  const int on = in.onset, off = in.offset, frames = off - on + 1;
  const std::vector<int> background = BackgroundPoints(is_actor);

  ObjectMotionResult res;
  const Stopwatch total;
  // 1. Neighbourhood of the contact point at onset, subsampled (seeded) when large.
  const float r2 = static_cast<float>(options.neighbourhood_radius * options.neighbourhood_radius);
  for (int i : background)
    if ((traj.at(on, i) - in.contact_point).squaredNorm() <= r2) res.neighbourhood.push_back(i);
  std::mt19937_64 rng(in.seed);
  if (static_cast<int>(res.neighbourhood.size()) > options.max_cluster_points) {
    std::shuffle(res.neighbourhood.begin(), res.neighbourhood.end(), rng);
    res.neighbourhood.resize(options.max_cluster_points);
    std::sort(res.neighbourhood.begin(), res.neighbourhood.end());
  }
  const int n = static_cast<int>(res.neighbourhood.size());
  if (n < 3) {
    LogWarning("object segmentation: only " + std::to_string(n) + " background points within " +
               std::to_string(options.neighbourhood_radius) + " m of the contact point");
    res.motion.assign(frames, Eigen::Isometry3d::Identity());
    res.ransac_inliers.assign(frames, 0);
    res.motion_inliers.assign(frames, 0);
    res.residual_rms.assign(frames, 0.0);
    return res;
  }

  auto mean_motion = [&](const std::vector<int>& pts) {
    if (pts.empty() || frames < 2) return 0.0;
    double s = 0;
    for (int t = on + 1; t <= off; ++t)
      for (int i : pts) s += (traj.at(t, i) - traj.at(on, i)).norm();
    return s / (static_cast<double>(pts.size()) * (frames - 1));
  };

  // 2. Spectral clustering into two groups by rigidity over the interaction; the cluster that
  //    moves most is the object candidate. A tiny moving cluster may be a fragment the tracker
  //    tore off with the hand (a handle's few points), split off before object from scene: then
  //    the rest is split again, and its moving cluster is the object if it moves at least
  //    fragment_motion_ratio times as much, and min_motion (a small object on a still scene
  //    keeps its cluster).
  if (frames >= 2) {
    auto split = [&](const std::vector<int>& pool, std::vector<int>* moving, std::vector<int>* other) {
      const Eigen::MatrixXd S = TrajectorySimilarity(traj, pool, on, off, options.similarity_sigma);
      SpectralClusteringOptions sc;
      sc.clusters = 2;
      sc.kmeans_restarts = options.kmeans_restarts;
      sc.seed = rng();
      const SpectralClusteringResult cl = SpectralCluster(S, sc);
      std::vector<int> groups[2];
      for (size_t k = 0; k < pool.size(); ++k) groups[cl.labels[k] == 0 ? 0 : 1].push_back(pool[k]);
      const double m0 = mean_motion(groups[0]), m1 = mean_motion(groups[1]);
      const int pick = (groups[1].size() >= 3 && (m1 > m0 || groups[0].size() < 3)) ? 1 : 0;
      *moving = std::move(groups[pick]);
      *other = std::move(groups[1 - pick]);
      return std::make_pair(pick ? m1 : m0, pick ? m0 : m1);
    };
    std::vector<int> rest;
    std::tie(res.cluster_motion, res.other_motion) = split(res.neighbourhood, &res.cluster, &rest);
    for (int k = 0; k < options.max_fragment_splits; ++k) {
      if (!(static_cast<double>(res.cluster.size()) < options.min_cluster_fraction * n) || rest.size() < 6) break;
      std::vector<int> moving, other;
      const auto [m, o] = split(rest, &moving, &other);
      if (m < options.fragment_motion_ratio * res.cluster_motion || m < options.min_motion) break;
      res.fragments.insert(res.fragments.end(), res.cluster.begin(), res.cluster.end());
      res.cluster = std::move(moving);
      rest = std::move(other);
      res.cluster_motion = m;
      res.other_motion = o;
    }
    std::sort(res.fragments.begin(), res.fragments.end());
  } else {
    res.cluster = res.neighbourhood;
  }

  // 3. Per frame: RANSAC + Umeyama on the cluster (onset -> t), then the motion inliers among
  //    all background points. Frames are independent (own seeds): thread-count invariant.
  res.motion.assign(frames, Eigen::Isometry3d::Identity());
  res.ransac_inliers.assign(frames, static_cast<int>(res.cluster.size()));
  res.motion_inliers.assign(frames, static_cast<int>(background.size()));
  res.residual_rms.assign(frames, 0.0);
  const unsigned long frame_seed = rng();
  std::vector<std::vector<uint8_t>> inlier(frames > 1 ? frames - 1 : 0, std::vector<uint8_t>(background.size(), 0));
  const float th2 = static_cast<float>(options.inlier_threshold * options.inlier_threshold);
  std::vector<Eigen::Vector3f> src(res.cluster.size());
  for (size_t k = 0; k < res.cluster.size(); ++k) src[k] = traj.at(on, res.cluster[k]);
  std::vector<int> failed(frames, 0);
#pragma omp parallel for schedule(dynamic, 1)
  for (int f = 1; f < frames; ++f) {
    const int t = on + f;
    std::vector<Eigen::Vector3f> dst(res.cluster.size());
    for (size_t k = 0; k < res.cluster.size(); ++k) dst[k] = traj.at(t, res.cluster[k]);
    const RansacRigidResult rr = FrameMotionRansac(src, dst, options, frame_seed, f);
    if (!rr.success) failed[f] = 1;
    const Eigen::Isometry3f T = rr.T_dst_src.cast<float>();
    res.motion[f] = rr.T_dst_src;
    res.ransac_inliers[f] = static_cast<int>(rr.inliers.size());
    int count = 0;
    for (size_t k = 0; k < background.size(); ++k) {
      const int i = background[k];
      const bool ok = (T * traj.at(on, i) - traj.at(t, i)).squaredNorm() < th2;
      inlier[f - 1][k] = ok;
      count += ok;
    }
    res.motion_inliers[f] = count;
  }
  for (int f = 1; f < frames; ++f)
    if (failed[f]) LogWarning("object segmentation: RANSAC found no motion at frame " + std::to_string(on + f));

  // 4. The segment: points consistent with the cluster's motion over the whole interaction.
  if (frames >= 2) {
    for (int k : ConsistentInliers(inlier, options.min_inlier_fraction)) res.segment.push_back(background[k]);
  } else {
    res.segment = res.cluster;
  }

  // 4a. Points the intersection rejects for a few mm of lag but that follow the motion.
  if (options.closer_to_motion_ratio > 0 && frames >= 2)
    AddPointsCloserToTheMotion(traj, on, background, failed, options, &res);

  // 4b. Optional frame evidence: the frames' depth decides where the two hypotheses differ.
  if (options.frame_evidence && in.depth && in.camera && frames >= 2) {
    const Stopwatch sw;
    ApplyFrameEvidence(in, options, background, failed, &res);
    res.seconds.frame_evidence = sw.seconds();
  }

  // 5. Optional refit on the segment: least squares over its points that fit the frame's motion,
  //    more points than the cluster, so less noise.
  if (options.refit_poses && res.segment.size() >= 3) {
    std::vector<int> seg_pos;  // positions of segment points in `background`
    {
      size_t k = 0;
      for (int i : res.segment) {
        while (background[k] != i) ++k;
        seg_pos.push_back(static_cast<int>(k));
      }
    }
#pragma omp parallel for schedule(dynamic, 1)
    for (int f = 1; f < frames; ++f) {
      // Segment points that fit this frame's RANSAC motion within the RANSAC threshold: the
      // segment may hold a few points that never moved far enough to be rejected (next to a
      // hinge), which would bias least squares (measured: door, exact trajectories, 0.4 mm
      // instead of 0 with all segment points).
      const Eigen::Isometry3f T = res.motion[f].cast<float>();
      const float rt2 = static_cast<float>(options.ransac_threshold * options.ransac_threshold);
      std::vector<Eigen::Vector3f> a, b;
      for (int k : seg_pos) {
        const Eigen::Vector3f p0 = traj.at(on, background[k]), pt = traj.at(on + f, background[k]);
        if (inlier[f - 1][k] && (T * p0 - pt).squaredNorm() < rt2) {
          a.push_back(p0);
          b.push_back(pt);
        }
      }
      if (a.size() >= 3) res.motion[f] = EstimateRigidUmeyama(a, b);
    }
  }

  // 6. The poses on the frames: the object tracking.
  if (options.track_on_frames) {
    // Frames after the interaction: the trajectories' poses as the starts, then tracked like the
    // others (frame by frame, so the interaction's own poses are the same either way).
    if (in.track_through > off) {
      ExtendObjectMotion(traj, on, in.track_through, options, in.seed + 7919ul, &res);
      res.extended_frames = 0;  // starts for the tracking, not frames added to the interaction
    }
    TrackObjectOnFrames(in, options, &res);
  }

  // Residuals of the segment under the final motions (the frames tracked after the interaction
  // too); its displacement, and so `moved`, over the interaction's frames only.
  const int posed = static_cast<int>(res.motion.size());
  for (int f = 0; f < posed && !res.segment.empty(); ++f) {
    double s2 = 0, disp = 0;
    const Eigen::Isometry3f T = res.motion[f].cast<float>();
    for (int i : res.segment) {
      s2 += (T * traj.at(on, i) - traj.at(on + f, i)).squaredNorm();
      disp += (traj.at(on + f, i) - traj.at(on, i)).norm();
    }
    res.residual_rms[f] = std::sqrt(s2 / res.segment.size());
    if (f < frames) res.max_displacement = std::max(res.max_displacement, disp / res.segment.size());
  }
  res.moved = !res.segment.empty() && res.max_displacement >= options.min_motion;

  // Local frame at the contact point with the segment's principal axes (at onset).
  std::vector<Eigen::Vector3f> seg_pts;
  for (int i : res.segment) seg_pts.push_back(traj.at(on, i));
  res.T_cam_local.linear() = PrincipalAxes(seg_pts, Eigen::Vector3d::Zero());
  res.T_cam_local.translation() = in.contact_point.cast<double>();
  const ObjectStageSeconds& s = res.seconds;
  res.seconds.segment = total.seconds() - s.frame_evidence - s.track_read - s.track_icp - s.track_grow;
  return res;
}

}  // namespace cmx
