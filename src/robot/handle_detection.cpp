// Handle detection and cylinder grasp primitive (paper §5.1.1). The only PCL translation unit
// of the robot stage: PCL's sample-consensus model classes (plane, cylinder with normals) under
// our own RANSAC loop, drawn from a std::mt19937_64 seeded by robot.seed, so a run is
// reproducible (PCL's own RandomSampleConsensus draws from a fixed or time seed).
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/sac_model_cylinder.h>
#include <pcl/sample_consensus/sac_model_plane.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "robot/cylinder_refine.h"
#include "robot/grasp_primitive.h"

namespace cmx {
namespace {

pcl::PointCloud<pcl::PointXYZ>::Ptr ToPcl(const std::vector<Eigen::Vector3f>& points) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) (*cloud)[i].getVector3fMap() = points[i];
  return cloud;
}

pcl::PointCloud<pcl::Normal>::Ptr ToPclNormals(const std::vector<Eigen::Vector3f>& normals) {
  pcl::PointCloud<pcl::Normal>::Ptr cloud(new pcl::PointCloud<pcl::Normal>);
  cloud->resize(normals.size());
  for (size_t i = 0; i < normals.size(); ++i) (*cloud)[i].getNormalVector3fMap() = normals[i];
  return cloud;
}

// Our RANSAC loop around a PCL model: `good` pre-screens a sample (so PCL does not log
// rejected samples), the model computes coefficients and counts inliers. Returns the best
// coefficients (empty when no sample gave a model) and their inlier count.
template <class Model, class Good>
Eigen::VectorXf SeededRansac(const Model& model, int n, int sample_size, int iterations, double threshold,
                             std::mt19937_64& rng, Good good, size_t* best_count) {
  Eigen::VectorXf best;
  *best_count = 0;
  if (n < sample_size) return best;
  std::uniform_int_distribution<int> pick(0, n - 1);
  pcl::Indices sample(sample_size);
  Eigen::VectorXf coefficients;
  for (int it = 0; it < iterations; ++it) {
    for (int s = 0; s < sample_size; ++s) sample[s] = pick(rng);
    if (!good(sample)) continue;
    if (!model.computeModelCoefficients(sample, coefficients)) continue;
    if (!coefficients.allFinite()) continue;
    const size_t count = model.countWithinDistance(coefficients, threshold);
    if (count > *best_count) {
      *best_count = count;
      best = coefficients;
    }
  }
  return best;
}

double Percentile(std::vector<double> v, double pct) {
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(pct / 100.0, 0.0, 1.0) * (v.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(pos));
  const size_t j = std::min(i + 1, v.size() - 1);
  return v[i] + (pos - i) * (v[j] - v[i]);
}

double RadialDistance(const Eigen::Vector3d& x, const Eigen::Vector3d& p, const Eigen::Vector3d& d) {
  const Eigen::Vector3d v = x - p;
  return (v - d * d.dot(v)).norm();
}

// Connected components of `indices` (points closer than `tolerance` are neighbours), by
// breadth-first search over a hash grid of cells of edge `tolerance` (neighbours are in the 27
// cells around); deterministic: components in order of their first member.
std::vector<std::vector<int>> EuclideanClusters(const std::vector<Eigen::Vector3f>& points, const std::vector<int>& indices,
                                                double tolerance) {
  const size_t n = indices.size();
  const float tol2 = static_cast<float>(tolerance * tolerance);
  const auto cell_of = [&](const Eigen::Vector3f& p) {
    return Eigen::Vector3i(static_cast<int>(std::floor(p.x() / tolerance)), static_cast<int>(std::floor(p.y() / tolerance)),
                           static_cast<int>(std::floor(p.z() / tolerance)));
  };
  const auto key = [](const Eigen::Vector3i& c) {
    return (static_cast<uint64_t>(static_cast<uint32_t>(c.x()) & 0x1FFFFF) << 42) |
           (static_cast<uint64_t>(static_cast<uint32_t>(c.y()) & 0x1FFFFF) << 21) |
           static_cast<uint64_t>(static_cast<uint32_t>(c.z()) & 0x1FFFFF);
  };
  std::unordered_map<uint64_t, std::vector<size_t>> grid;
  for (size_t i = 0; i < n; ++i) grid[key(cell_of(points[indices[i]]))].push_back(i);
  std::vector<int> label(n, -1);
  std::vector<std::vector<int>> clusters;
  for (size_t seed = 0; seed < n; ++seed) {
    if (label[seed] >= 0) continue;
    const int id = static_cast<int>(clusters.size());
    clusters.emplace_back();
    std::vector<size_t> queue{seed};
    label[seed] = id;
    for (size_t q = 0; q < queue.size(); ++q) {
      const Eigen::Vector3f& a = points[indices[queue[q]]];
      clusters[id].push_back(indices[queue[q]]);
      const Eigen::Vector3i c = cell_of(a);
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dz = -1; dz <= 1; ++dz) {
            const auto it = grid.find(key(c + Eigen::Vector3i(dx, dy, dz)));
            if (it == grid.end()) continue;
            for (size_t j : it->second) {
              if (label[j] < 0 && (points[indices[j]] - a).squaredNorm() <= tol2) {
                label[j] = id;
                queue.push_back(j);
              }
            }
          }
        }
      }
    }
  }
  return clusters;
}

struct CylinderModel {
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), d = Eigen::Vector3d::UnitX();
  double r = 0;
};

size_t CountInliers(const std::vector<Eigen::Vector3d>& pts, const CylinderModel& m, double thr) {
  size_t c = 0;
  for (const Eigen::Vector3d& x : pts) c += std::abs(RadialDistance(x, m.p, m.d) - m.r) <= thr;
  return c;
}

// Principal axis of the points and an algebraic (Kasa) circle fit of their projections across
// it: min sum (|q|^2 + D q_x + E q_y + F)^2, centre (-D/2, -E/2), r^2 = |centre|^2 - F.
bool PrincipalAxisSeed(const std::vector<Eigen::Vector3d>& pts, CylinderModel* out) {
  if (pts.size() < 5) return false;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& x : pts) mean += x;
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& x : pts) C += (x - mean) * (x - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  const Eigen::Vector3d d = es.eigenvectors().col(2), e1 = es.eigenvectors().col(1), e2 = es.eigenvectors().col(0);
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& x : pts) {
    const Eigen::Vector3d row((x - mean).dot(e1), (x - mean).dot(e2), 1.0);
    A += row * row.transpose();
    b -= row * (row.x() * row.x() + row.y() * row.y());
  }
  const Eigen::Vector3d def = A.ldlt().solve(b);
  const Eigen::Vector2d c(-0.5 * def.x(), -0.5 * def.y());
  const double r2 = c.squaredNorm() - def.z();
  if (!def.allFinite() || !(r2 > 0)) return false;
  out->p = mean + c.x() * e1 + c.y() * e2;
  out->d = d;
  out->r = std::sqrt(r2);
  return true;
}

bool Refine(const std::vector<Eigen::Vector3d>& pts, double thr, CylinderModel* m) {
  std::vector<Eigen::Vector3d> band;
  for (const Eigen::Vector3d& x : pts) {
    if (std::abs(RadialDistance(x, m->p, m->d) - m->r) <= 2.5 * thr) band.push_back(x);
  }
  CylinderModel r = *m;
  if (!robot_detail::RefineCylinder(band, thr, r.p, r.d, r.r)) return false;
  *m = r;
  return true;
}

std::runtime_error NoCylinder(const RobotOptions& options, int n, size_t best, int need, double thr) {
  std::ostringstream s;
  s << "robot: no cylinder with radius in [" << options.cylinder_min_radius << ", " << options.cylinder_max_radius
    << "] m fits the " << n << " handle points (best " << best << " within " << thr << " m, need " << need
    << " = robot.cylinder_min_inlier_fraction of them)";
  return std::runtime_error(s.str());
}

void CheckCloud(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals, const char* what) {
  if (points.size() != normals.size()) {
    std::ostringstream s;
    s << what << ": " << points.size() << " points but " << normals.size() << " normals";
    throw std::invalid_argument(s.str());
  }
  for (size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite() || !normals[i].allFinite()) {
      throw std::invalid_argument(std::string(what) + ": point or normal " + std::to_string(i) + " is not finite");
    }
  }
}

}  // namespace

CylinderFit FitCylinder(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                        const RobotOptions& options, double noise_sigma) {
  options.Check();
  CheckCloud(points, normals, "robot: cylinder fit");
  const int n = static_cast<int>(points.size());
  if (n < options.min_handle_points) {
    std::ostringstream s;
    s << "robot: cylinder fit needs at least robot.min_handle_points = " << options.min_handle_points << " points (got " << n
      << ")";
    throw std::runtime_error(s.str());
  }
  std::vector<Eigen::Vector3d> pts(n);
  for (int i = 0; i < n; ++i) pts[i] = points[i].cast<double>();
  double thr = std::max(options.cylinder_distance_threshold, options.noise_factor * noise_sigma);
  const int need = std::max(options.min_handle_points, static_cast<int>(std::ceil(options.cylinder_min_inlier_fraction * n)));
  const auto in_limits = [&](const CylinderModel& m) {
    return m.r >= options.cylinder_min_radius && m.r <= options.cylinder_max_radius && m.d.allFinite() && m.p.allFinite();
  };

  std::vector<std::pair<std::string, CylinderModel>> hypotheses;
  {
    // PCL's cylinder from two points with normals, under our seeded loop.
    const auto cloud = ToPcl(points);
    const auto cloud_normals = ToPclNormals(normals);
    pcl::SampleConsensusModelCylinder<pcl::PointXYZ, pcl::Normal> model(cloud);
    model.setInputNormals(cloud_normals);
    model.setNormalDistanceWeight(options.cylinder_normal_weight);
    model.setRadiusLimits(options.cylinder_min_radius, options.cylinder_max_radius);
    std::mt19937_64 rng(options.seed * 0x9E3779B97F4A7C15ull + 2);
    const auto good = [&](const pcl::Indices& s) {
      // Two distinct points with non-parallel normals define an axis.
      if ((points[s[0]] - points[s[1]]).squaredNorm() < 1e-10f) return false;
      return normals[s[0]].cross(normals[s[1]]).norm() > 1e-3f;
    };
    size_t count = 0;
    const Eigen::VectorXf c = SeededRansac(model, n, 2, options.cylinder_iterations, thr, rng, good, &count);
    if (c.size() == 7) {
      hypotheses.emplace_back("ransac", CylinderModel{c.head<3>().cast<double>(), c.segment<3>(3).cast<double>().normalized(), c[6]});
    }
  }
  CylinderModel pca;
  if (PrincipalAxisSeed(pts, &pca)) hypotheses.emplace_back("pca", pca);

  // Refine each hypothesis on the points near it; keep the one with the most inliers.
  CylinderFit fit;
  CylinderModel best;
  size_t best_count = 0;
  for (auto& [name, m] : hypotheses) {
    if (!in_limits(m)) continue;
    bool refined = false;
    if (options.refine_cylinder) refined = Refine(pts, thr, &m);
    if (!in_limits(m)) continue;
    const size_t count = CountInliers(pts, m, thr);
    if (count > best_count) best_count = count, best = m, fit.seed = name, fit.refined = refined;
  }
  if (best_count < static_cast<size_t>(options.min_handle_points)) throw NoCylinder(options, n, best_count, need, thr);

  // Widen the threshold to the noise the residuals show, and refine again.
  for (int round = 0; round < 3 && options.noise_factor > 0; ++round) {
    std::vector<double> e;
    for (const Eigen::Vector3d& x : pts) {
      const double r = std::abs(RadialDistance(x, best.p, best.d) - best.r);
      if (r <= 2.5 * thr) e.push_back(r);
    }
    fit.noise_sigma = 1.4826 * Percentile(e, 50.0);
    const double widened = std::max(thr, options.noise_factor * fit.noise_sigma);
    if (widened <= 1.1 * thr) break;
    thr = widened;
    CylinderModel m = best;
    if (options.refine_cylinder && Refine(pts, thr, &m) && in_limits(m)) best = m;
  }

  // Deterministic sign: the largest component of the axis is positive.
  Eigen::Vector3d d = best.d.normalized();
  int k = 0;
  d.cwiseAbs().maxCoeff(&k);
  if (d[k] < 0) d = -d;
  std::vector<double> along;
  double ss = 0;
  for (int i = 0; i < n; ++i) {
    const double e = RadialDistance(pts[i], best.p, d) - best.r;
    if (std::abs(e) <= thr) {
      fit.inliers.push_back(i);
      along.push_back(d.dot(pts[i] - best.p));
      ss += e * e;
    }
  }
  // The consensus that counts is the refined cylinder's (radial distance only).
  if (static_cast<int>(fit.inliers.size()) < need) throw NoCylinder(options, n, fit.inliers.size(), need, thr);
  const double lo = Percentile(along, options.length_percentile);
  const double hi = Percentile(along, 100.0 - options.length_percentile);
  fit.axis = d;
  fit.point = best.p + d * (0.5 * (lo + hi));
  fit.radius = best.r;
  fit.length = hi - lo;
  fit.rms = std::sqrt(ss / fit.inliers.size());
  fit.threshold = thr;
  return fit;
}

GraspPrimitive DetectHandle(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                            const Eigen::Vector3d& contact_point, const RobotOptions& options) {
  options.Check();
  CheckCloud(points, normals, "robot: handle detection");
  if (!contact_point.allFinite()) throw std::invalid_argument("robot: handle detection: contact point is not finite");
  const int n = static_cast<int>(points.size());
  if (n < 3) throw std::runtime_error("robot: handle detection: the object segment has " + std::to_string(n) + " points");

  GraspPrimitive g;
  g.segment_points = n;
  std::string rule = options.handle_rule;
  if (rule != "near_contact") {
    const auto cloud = ToPcl(points);
    pcl::SampleConsensusModelPlane<pcl::PointXYZ> plane_model(cloud);
    std::mt19937_64 rng(options.seed * 0x9E3779B97F4A7C15ull + 1);
    // Hypotheses are scored on a seeded subset of a large segment (the plane is most of it);
    // inliers and the refit use every point.
    std::vector<Eigen::Vector3f> subset = points;
    if (n > options.plane_max_points) {
      std::vector<int> order(n);
      for (int i = 0; i < n; ++i) order[i] = i;
      for (int i = 0; i < options.plane_max_points; ++i) {  // partial Fisher-Yates, portable
        const int j = i + static_cast<int>(rng() % static_cast<unsigned long long>(n - i));
        std::swap(order[i], order[j]);
      }
      order.resize(options.plane_max_points);
      std::sort(order.begin(), order.end());
      subset.clear();
      for (int i : order) subset.push_back(points[i]);
    }
    pcl::SampleConsensusModelPlane<pcl::PointXYZ> subset_model(subset.size() == points.size() ? cloud : ToPcl(subset));
    const auto good = [&](const pcl::Indices& s) {
      return (subset[s[1]] - subset[s[0]]).cross(subset[s[2]] - subset[s[0]]).norm() > 1e-5f;
    };
    size_t count = 0;
    Eigen::VectorXf c = SeededRansac(subset_model, static_cast<int>(subset.size()), 3, options.plane_iterations,
                                     options.plane_distance_threshold, rng, good, &count);
    if (c.size() != 4) throw std::runtime_error("robot: handle detection: no plane could be fitted to the object segment");
    pcl::Indices inliers;
    plane_model.selectWithinDistance(c, options.plane_distance_threshold, inliers);
    Eigen::VectorXf refined;
    plane_model.optimizeModelCoefficients(inliers, c, refined);  // least squares on the inliers
    if (refined.size() == 4 && refined.allFinite()) c = refined;
    const auto to_plane = [](const Eigen::VectorXf& coefficients) {
      Eigen::Vector4d p = coefficients.cast<double>();
      p /= p.head<3>().norm();
      return p[3] < 0 ? Eigen::Vector4d(-p) : p;  // the camera (origin) on the positive side
    };
    g.plane = to_plane(c);
    plane_model.selectWithinDistance(c, options.plane_distance_threshold, inliers);
    g.plane_inlier_fraction = static_cast<double>(inliers.size()) / n;
    // The rule is decided at the fixed threshold (a wider one would make a curved body planar).
    if (rule == "auto") rule = g.plane_inlier_fraction >= options.planar_min_inlier_fraction ? "plane" : "near_contact";
    // Sensor noise from the plane residuals (inliers at the fixed threshold: truncated at
    // about 1.5 sigma, so the estimate runs ~10% low); the plane is then refitted at
    // noise_factor sigmas, at most 4x the fixed threshold.
    std::vector<double> dist;
    for (const auto i : inliers) dist.push_back(std::abs(g.plane.head<3>().dot(points[i].cast<double>()) + g.plane[3]));
    g.plane_noise_sigma = dist.empty() ? 0.0 : 1.4826 * Percentile(dist, 50.0);
    const double thr = std::min(4 * options.plane_distance_threshold,
                                std::max(options.plane_distance_threshold, options.noise_factor * g.plane_noise_sigma));
    if (thr > options.plane_distance_threshold) {
      plane_model.selectWithinDistance(c, thr, inliers);
      plane_model.optimizeModelCoefficients(inliers, c, refined);
      if (refined.size() == 4 && refined.allFinite()) g.plane = to_plane(refined);
    }
  }

  if (rule == "plane") {
    g.rule = "plane_outliers";
    const double off_min = std::max(options.off_plane_min_distance, 3.0 * g.plane_noise_sigma);
    std::vector<int> off;
    for (int i = 0; i < n; ++i) {
      const double s = g.plane.head<3>().dot(points[i].cast<double>()) + g.plane[3];
      if (s >= off_min && s <= options.off_plane_max_distance) off.push_back(i);
    }
    std::ostringstream where;
    where.precision(3);
    where << "robot: handle detection (plane rule, " << n << " segment points, " << 100 * g.plane_inlier_fraction
          << "% on the plane): ";
    if (off.empty()) {
      where << "no point stands " << off_min << "-" << options.off_plane_max_distance
            << " m in front of the plane (robot.off_plane_min_distance / max_distance); no handle";
      throw std::runtime_error(where.str());
    }
    // The handle: of the clusters that come within contact_radius of the contact, the nearest
    // one; clusters as near as each other (within cluster_tolerance) are ranked by size.
    const auto clusters = EuclideanClusters(points, off, options.cluster_tolerance);
    int best = -1;
    double best_dist = 0, nearest_any = 1e9;
    for (size_t ci = 0; ci < clusters.size(); ++ci) {
      double dist = 1e9;
      for (int i : clusters[ci]) dist = std::min(dist, (points[i].cast<double>() - contact_point).norm());
      nearest_any = std::min(nearest_any, dist);
      if (static_cast<int>(clusters[ci].size()) < options.min_handle_points || dist > options.contact_radius) continue;
      const bool better = best < 0 || dist < best_dist - options.cluster_tolerance ||
                          (dist <= best_dist + options.cluster_tolerance && clusters[ci].size() > clusters[best].size());
      if (better) best = static_cast<int>(ci), best_dist = dist;
    }
    if (best < 0) {
      where << off.size() << " off-plane points in " << clusters.size() << " clusters, none with robot.min_handle_points = "
            << options.min_handle_points << " points within robot.contact_radius = " << options.contact_radius
            << " m of the contact point (nearest " << nearest_any << " m); no handle";
      throw std::runtime_error(where.str());
    }
    g.handle_indices = clusters[best];
    std::sort(g.handle_indices.begin(), g.handle_indices.end());
  } else {
    g.rule = "near_contact";
    for (int i = 0; i < n; ++i) {
      if ((points[i].cast<double>() - contact_point).norm() <= options.near_contact_radius) g.handle_indices.push_back(i);
    }
  }
  g.handle_candidates = static_cast<int>(g.handle_indices.size());

  std::vector<Eigen::Vector3f> hp, hn;
  for (int i : g.handle_indices) hp.push_back(points[i]), hn.push_back(normals[i]);
  try {
    g.cylinder = FitCylinder(hp, hn, options, g.rule == "plane_outliers" ? g.plane_noise_sigma : 0.0);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(std::string("robot: handle detection (") + g.rule + " rule): " + e.what());
  }
  for (int& i : g.cylinder.inliers) i = g.handle_indices[i];  // index the segment

  // Grasp frame: z = approach (towards the handle: into the plane, or along the line of sight),
  // x = handle axis, y = z x x.
  const Eigen::Vector3d x = g.cylinder.axis;
  Eigen::Vector3d a = g.rule == "plane_outliers" ? Eigen::Vector3d(-g.plane.head<3>()) : g.cylinder.point.normalized();
  a -= x * x.dot(a);
  if (a.norm() < 1e-6) a = x.unitOrthogonal();
  a.normalize();
  g.approach = a;
  g.T_cam_grasp.setIdentity();
  g.T_cam_grasp.linear().col(0) = x;
  g.T_cam_grasp.linear().col(1) = a.cross(x);
  g.T_cam_grasp.linear().col(2) = a;
  g.T_cam_grasp.translation() = g.cylinder.point;
  return g;
}

int ExtendAlongAxis(const std::vector<Eigen::Vector3f>& points, const RobotOptions& options, GraspPrimitive* grasp) {
  CylinderFit& c = grasp->cylinder;
  // Axial coordinates of every point on the bar's surface, then the contiguous run through the fit.
  std::vector<double> along;
  for (const Eigen::Vector3f& pf : points) {
    const Eigen::Vector3d p = pf.cast<double>();
    if (std::abs(RadialDistance(p, c.point, c.axis) - c.radius) <= c.threshold) along.push_back(c.axis.dot(p - c.point));
  }
  std::sort(along.begin(), along.end());
  double lo = -0.5 * c.length, hi = 0.5 * c.length;
  const double gap = options.cluster_tolerance;
  int added = 0;
  const auto mid = std::lower_bound(along.begin(), along.end(), 0.0);
  for (auto it = mid; it != along.end() && *it <= hi + gap; ++it)
    if (*it > hi) hi = *it, ++added;
  for (auto it = std::make_reverse_iterator(mid); it != along.rend() && *it >= lo - gap; ++it)
    if (*it < lo) lo = *it, ++added;
  c.point += c.axis * (0.5 * (lo + hi));
  c.length = hi - lo;
  grasp->T_cam_grasp.translation() = c.point;
  return added;
}

}  // namespace cmx
