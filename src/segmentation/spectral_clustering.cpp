#include "segmentation/spectral_clustering.h"

#include <Eigen/Eigenvalues>
#include <Spectra/MatOp/DenseSymMatProd.h>
#include <Spectra/SymEigsSolver.h>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "core/check.h"

namespace cmx {

void SpectralClusteringOptions::Check() const {
  CheckRange("clusters", clusters, 1, 64);
  CheckPositive("kmeans_restarts", kmeans_restarts);
  CheckPositive("kmeans_iterations", kmeans_iterations);
  CheckNonNegative("dense_max_points", dense_max_points);
  CheckRange("regularization", regularization, 0.0, 1.0);
}

std::vector<int> KMeans(const Eigen::MatrixXd& rows, int k, int restarts, int iterations, unsigned long seed,
                        double* inertia) {
  const int n = static_cast<int>(rows.rows());
  const int dim = static_cast<int>(rows.cols());
  if (n == 0) {
    if (inertia) *inertia = 0;
    return {};
  }
  k = std::min(k, n);
  std::mt19937_64 rng(seed);
  std::vector<int> best_labels(n, 0);
  double best_cost = std::numeric_limits<double>::infinity();
  std::vector<int> labels(n);
  Eigen::MatrixXd centres(k, dim);
  std::vector<double> d2(n);
  for (int r = 0; r < restarts; ++r) {
    // k-means++: the first centre uniformly, each next one with probability ~ squared distance
    // to the nearest centre so far.
    centres.row(0) = rows.row(std::uniform_int_distribution<int>(0, n - 1)(rng));
    for (int i = 0; i < n; ++i) d2[i] = (rows.row(i) - centres.row(0)).squaredNorm();
    for (int c = 1; c < k; ++c) {
      double total = 0;
      for (double v : d2) total += v;
      int pick = 0;
      if (total > 0) {
        double x = std::uniform_real_distribution<double>(0.0, total)(rng);
        for (pick = 0; pick < n - 1; ++pick) {
          x -= d2[pick];
          if (x < 0) break;
        }
      } else {
        pick = std::uniform_int_distribution<int>(0, n - 1)(rng);
      }
      centres.row(c) = rows.row(pick);
      for (int i = 0; i < n; ++i) d2[i] = std::min(d2[i], (rows.row(i) - centres.row(c)).squaredNorm());
    }
    // Lloyd iterations.
    double cost = 0;
    for (int it = 0; it < iterations; ++it) {
      bool changed = it == 0;
      cost = 0;
      for (int i = 0; i < n; ++i) {
        int arg = 0;
        double dmin = std::numeric_limits<double>::infinity();
        for (int c = 0; c < k; ++c) {
          const double d = (rows.row(i) - centres.row(c)).squaredNorm();
          if (d < dmin) {
            dmin = d;
            arg = c;
          }
        }
        if (labels[i] != arg) changed = true;
        labels[i] = arg;
        cost += dmin;
      }
      if (!changed) break;
      Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(k, dim);
      std::vector<int> count(k, 0);
      for (int i = 0; i < n; ++i) {
        sum.row(labels[i]) += rows.row(i);
        ++count[labels[i]];
      }
      for (int c = 0; c < k; ++c)
        if (count[c] > 0) centres.row(c) = sum.row(c) / count[c];
    }
    if (cost < best_cost) {
      best_cost = cost;
      best_labels = labels;
    }
  }
  // Canonical numbering: clusters in order of first appearance.
  std::vector<int> map(k, -1);
  int next = 0;
  for (int& l : best_labels) {
    if (map[l] < 0) map[l] = next++;
    l = map[l];
  }
  if (inertia) *inertia = best_cost;
  return best_labels;
}

SpectralClusteringResult SpectralCluster(const Eigen::MatrixXd& similarity, const SpectralClusteringOptions& options) {
  options.Check();
  const int n = static_cast<int>(similarity.rows());
  if (similarity.cols() != n) throw std::invalid_argument("SpectralCluster: similarity matrix is not square");
  SpectralClusteringResult res;
  if (n == 0) return res;
  const int k = std::min(options.clusters, n);
  {
    const Eigen::VectorXd degree = similarity.rowwise().sum();
    for (int i = 0; i < n; ++i)
      if (!(degree[i] > 0)) throw std::invalid_argument("SpectralCluster: item " + std::to_string(i) + " has zero degree");
  }
  const Eigen::MatrixXd W = similarity.array() + options.regularization;
  const Eigen::VectorXd degree = W.rowwise().sum();

  // L_rw u = lambda u  <=>  L_sym v = lambda v with u = D^-1/2 v, and the smallest eigenvalues of
  // L_sym = I - D^-1/2 W D^-1/2 are 1 - the largest of N = D^-1/2 W D^-1/2 (symmetric).
  const Eigen::VectorXd dis = degree.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd N = dis.asDiagonal() * W * dis.asDiagonal();
  Eigen::MatrixXd V(n, k);
  Eigen::VectorXd mu(k);  // largest eigenvalues of N, descending
  bool solved = false;
  if (n > options.dense_max_points && n > 2 * k + 2) {
    Spectra::DenseSymMatProd<double> op(N);
    const int ncv = std::min(n, std::max(2 * k + 1, 20));
    Spectra::SymEigsSolver<Spectra::DenseSymMatProd<double>> eigs(op, k, ncv);
    eigs.init();  // fixed-seed start vector: deterministic
    eigs.compute(Spectra::SortRule::LargestAlge, 1000, 1e-10);
    if (eigs.info() == Spectra::CompInfo::Successful) {
      V = eigs.eigenvectors();
      mu = eigs.eigenvalues();
      solved = true;
    }
  }
  if (!solved) {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(N);
    if (es.info() != Eigen::Success) throw std::runtime_error("SpectralCluster: eigen-decomposition failed");
    for (int c = 0; c < k; ++c) {  // ascending order: the largest are last
      V.col(c) = es.eigenvectors().col(n - 1 - c);
      mu[c] = es.eigenvalues()[n - 1 - c];
    }
  }
  // Embedding: rows of U = D^-1/2 V; fix each column's sign (largest |entry| positive) so the
  // embedding, and thus k-means, does not depend on the solver's sign choice.
  Eigen::MatrixXd U = dis.asDiagonal() * V;
  for (int c = 0; c < k; ++c) {
    Eigen::Index arg = 0;
    U.col(c).cwiseAbs().maxCoeff(&arg);
    if (U(arg, c) < 0) U.col(c) = -U.col(c);
  }
  res.eigenvalues.resize(k);
  for (int c = 0; c < k; ++c) res.eigenvalues[c] = 1.0 - mu[c];
  res.labels = KMeans(U, k, options.kmeans_restarts, options.kmeans_iterations, options.seed, &res.inertia);
  return res;
}

Eigen::MatrixXd TrajectorySimilarity(const PointTrajectories& traj, const std::vector<int>& points, int first,
                                     int last, double sigma) {
  if (first < 0 || last >= traj.frames || first > last)
    throw std::invalid_argument("TrajectorySimilarity: frames " + std::to_string(first) + ".." + std::to_string(last) +
                                " outside 0.." + std::to_string(traj.frames - 1));
  CheckPositive("sigma", sigma);
  const int n = static_cast<int>(points.size());
  const int frames = last - first + 1;
  // Positions gathered point-major so each pair walks two contiguous rows.
  std::vector<Eigen::Vector3f> p(static_cast<size_t>(n) * frames);
  for (int i = 0; i < n; ++i)
    for (int t = 0; t < frames; ++t) p[static_cast<size_t>(i) * frames + t] = traj.at(first + t, points[i]);
  Eigen::MatrixXd S(n, n);
  const double inv = 1.0 / (2.0 * sigma * sigma);
#pragma omp parallel for schedule(dynamic, 16)
  for (int i = 0; i < n; ++i) {
    S(i, i) = 1.0;
    const Eigen::Vector3f* a = &p[static_cast<size_t>(i) * frames];
    for (int j = i + 1; j < n; ++j) {
      const Eigen::Vector3f* b = &p[static_cast<size_t>(j) * frames];
      float dmin = std::numeric_limits<float>::infinity(), dmax = 0.f;
      for (int t = 0; t < frames; ++t) {
        const float d = (a[t] - b[t]).norm();
        dmin = std::min(dmin, d);
        dmax = std::max(dmax, d);
      }
      const double r = static_cast<double>(dmax) - dmin;
      S(i, j) = S(j, i) = std::exp(-r * r * inv);
    }
  }
  return S;
}

}  // namespace cmx
