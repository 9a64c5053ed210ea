#include "registration/rigid_icp.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "core/check.h"
#include "core/point_kdtree.h"
#include "registration/cloud_check.h"
#include "registration/correspondence.h"
#include "registration/pixel_grid_nearest.h"

namespace cmx {

void RigidIcpOptions::Check() const {
  CheckRange("rigid_icp.max_iterations", max_iterations, 1, 10000);
  CheckNonNegative("rigid_icp.point_to_point_weight", point_to_point_weight);
  CheckPositive("rigid_icp.max_distance", max_distance);
  CheckRange("rigid_icp.max_normal_angle_deg", max_normal_angle_deg, 0.0, 180.0);
  CheckNonNegative("rigid_icp.convergence_translation", convergence_translation);
  CheckNonNegative("rigid_icp.convergence_rotation_deg", convergence_rotation_deg);
  CheckRange("rigid_icp.convergence_energy_ratio", convergence_energy_ratio, 0.0, 1.0);
  CheckRange("rigid_icp.min_constraint_ratio", min_constraint_ratio, 0.0, 1.0);
  CheckRange("rigid_icp.max_chromaticity_difference", max_chromaticity_difference, 0.0, 2.0);
}

namespace {

// The ICP on a nearest-point search over target.points (a kd-tree or the pixel grid).
template <class Search>
RigidIcpResult Fit(const PointCloud& source, const PointCloud& target, const RigidIcpOptions& options,
                   const Eigen::Isometry3d& initial, const Search* search) {
  options.Check();
  CheckRegistrationCloud(source, "rigid ICP source");
  CheckRegistrationCloud(target, "rigid ICP target");
  const int n = static_cast<int>(source.size());
  std::unique_ptr<Search> own;
  if constexpr (std::is_same_v<Search, PointKdTree>)
    if (!search) own = std::make_unique<PointKdTree>(target.points);
  const Search& tree = search ? *search : *own;
  if (tree.size() != static_cast<int>(target.size()))
    throw std::invalid_argument("rigid ICP: the target's search has " + std::to_string(tree.size()) + " points, the target " +
                                std::to_string(target.size()));
  // Linearized about the posed source centroid, recomputed every iteration: small lever arms
  // keep the 6x6 system well scaled, and its eigenvectors separate rotations of the object
  // about itself from translations. About the unposed centroid, a source posed far from its
  // own frame (an object tracked since its model was made) had levers of the whole motion; the
  // degeneracy test then froze a tumbling cup's tilt with its free spin (the pitcher's put-down
  // drifted 26 degrees).
  Eigen::Vector3d source_centroid = Eigen::Vector3d::Zero();
  for (const auto& p : source.points) source_centroid += p.cast<double>();
  source_centroid /= n;
  // Rotations scaled by the cloud's RMS radius: both halves of the update in metres, so the
  // eigenvalues of the normal equations compare (min_constraint_ratio).
  double radius_sq = 0;
  for (const auto& p : source.points) radius_sq += (p.cast<double>() - source_centroid).squaredNorm();
  const double radius = std::max(std::sqrt(radius_sq / n), 1e-6);
  const float max_d2 = static_cast<float>(options.max_distance * options.max_distance);
  const double min_cos = std::cos(options.max_normal_angle_deg * M_PI / 180.0);
  const double wpt = options.point_to_point_weight;
  const bool use_color = options.max_chromaticity_difference > 0 && source.colors.size() == source.size() &&
                         target.colors.size() == target.size();
  const float max_color_sq = static_cast<float>(options.max_chromaticity_difference * options.max_chromaticity_difference);
  std::vector<Eigen::Vector3f> source_chroma;
  if (use_color)
    for (const auto& rgb : source.colors) source_chroma.push_back(Chromaticity(rgb));
  RigidIcpResult res;
  res.T_target_source = initial;
  using Matrix6d = Eigen::Matrix<double, 6, 6>;
  using Vector6d = Eigen::Matrix<double, 6, 1>;
  for (int it = 0; it < options.max_iterations; ++it) {
    const Eigen::Isometry3d T = res.T_target_source;
    const Eigen::Vector3d c = T * source_centroid;
    const Eigen::Matrix3d R = T.linear();
    // Sums per fixed chunk, added in chunk order: the same result on any thread count.
    Matrix6d H = Matrix6d::Zero();
    Vector6d b = Vector6d::Zero();
    double sq = 0, sq_point = 0;
    int count = 0;
    const int chunk = 1024, chunks = (n + chunk - 1) / chunk;
    std::vector<Matrix6d> Hc(chunks);
    std::vector<Vector6d> bc(chunks);
    std::vector<double> sqc(chunks), sqpc(chunks);
    std::vector<int> cc(chunks);
#pragma omp parallel for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      // Summed in locals and stored once: per-point writes to the shared per-chunk arrays
      // (neighbouring chunks on one cache line) cost more than the pairs themselves.
      Matrix6d Hch = Matrix6d::Zero();
      Vector6d bch = Vector6d::Zero();
      double sqs = 0, sqps = 0;
      int cs = 0;
      for (int i = ch * chunk; i < std::min(n, (ch + 1) * chunk); ++i) {
        const Eigen::Vector3d p = T * source.points[i].cast<double>();
        const int j = tree.Nearest(p.cast<float>(), max_d2);
        if (j < 0) continue;
        const Eigen::Vector3d m = target.normals[j].cast<double>();
        if ((R * source.normals[i].cast<double>()).dot(m) < min_cos) continue;
        if (use_color && (Chromaticity(target.colors[j]) - source_chroma[i]).squaredNorm() > max_color_sq) continue;
        // r = m^T (p - y); update p' = p + w x (p - c) + v: dr/dw = (p - c) x m, dr/dv = m.
        const Eigen::Vector3d res = p - target.points[j].cast<double>();
        const double r = m.dot(res);
        Vector6d J;
        J.head<3>() = (p - c).cross(m);
        J.tail<3>() = m;
        Hch += J * J.transpose();
        bch += J * r;
        sqs += r * r;
        if (wpt > 0) {
          // Point-to-point: d(p')/dw = -[p - c]x, d(p')/dv = I.
          Eigen::Matrix<double, 3, 6> Jp;
          const Eigen::Vector3d a = p - c;
          Jp.leftCols<3>() << 0, a.z(), -a.y(), -a.z(), 0, a.x(), a.y(), -a.x(), 0;
          Jp.rightCols<3>().setIdentity();
          Hch += wpt * Jp.transpose() * Jp;
          bch += wpt * Jp.transpose() * res;
          sqps += res.squaredNorm();
        }
        ++cs;
      }
      Hc[ch] = Hch;
      bc[ch] = bch;
      sqc[ch] = sqs;
      sqpc[ch] = sqps;
      cc[ch] = cs;
    }
    for (int ch = 0; ch < chunks; ++ch) {
      H += Hc[ch];
      b += bc[ch];
      sq += sqc[ch];
      sq_point += sqpc[ch];
      count += cc[ch];
    }
    res.iterations = it + 1;
    res.correspondences = count;
    res.rmse = count > 0 ? std::sqrt(sq / count) : 0.0;
    if (count < 6) break;
    // Directions no plane constrains (sliding along a wall) get no update rather than noise.
    H.diagonal().array() += 1e-6 * H.trace() / 6.0 + 1e-12;
    Vector6d dx;
    if (options.min_constraint_ratio <= 0) {
      dx = -H.ldlt().solve(b);
    } else {
      // Degeneracy-aware update (Zhang, Kaess and Singh, ICRA 2016): in the scaled parameters
      // u = (radius w, v), solve only in the span of the well-constrained eigenvectors.
      Vector6d scale;
      scale << 1.0 / radius, 1.0 / radius, 1.0 / radius, 1, 1, 1;  // x = scale .* u
      const Matrix6d Hs = scale.asDiagonal() * H * scale.asDiagonal();
      const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(Hs);
      const Eigen::Matrix<double, 6, 1>& lambda = eig.eigenvalues();  // ascending
      const Vector6d bs = scale.cwiseProduct(b);
      Vector6d u = Vector6d::Zero();
      for (int k = 0; k < 6; ++k) {
        if (!(lambda[k] >= options.min_constraint_ratio * lambda[5]) || !(lambda[k] > 0)) continue;
        const Vector6d& e = eig.eigenvectors().col(k);
        u -= e * (e.dot(bs) / lambda[k]);
      }
      dx = scale.cwiseProduct(u);
    }
    const Eigen::Vector3d w = dx.head<3>();
    const double angle = w.norm();
    Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
    if (angle > 0) D.linear() = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
    D.translation() = c + dx.tail<3>() - D.linear() * c;
    res.T_target_source = D * T;
    // The Gauss-Newton step's predicted decrease of the energy on these pairs is -b^T dx.
    const double energy = sq + wpt * sq_point;
    if ((dx.tail<3>().norm() < options.convergence_translation &&
         angle * 180.0 / M_PI < options.convergence_rotation_deg) ||
        (options.convergence_energy_ratio > 0 && -b.dot(dx) < options.convergence_energy_ratio * energy)) {
      res.converged = true;
      break;
    }
  }
  return res;
}

}  // namespace

RigidIcpResult RegisterRigidIcp(const PointCloud& source, const PointCloud& target, const RigidIcpOptions& options,
                                const Eigen::Isometry3d& initial, const PointKdTree* target_tree) {
  return Fit(source, target, options, initial, target_tree);  // null: a tree is built
}

RigidIcpResult RegisterRigidIcp(const PointCloud& source, const PointCloud& target, const RigidIcpOptions& options,
                                const Eigen::Isometry3d& initial, const PixelGridNearest& target_grid) {
  return Fit(source, target, options, initial, &target_grid);
}

}  // namespace cmx
