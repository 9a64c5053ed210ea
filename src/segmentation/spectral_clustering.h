#pragma once
// Spectral clustering with the random-walk Laplacian L_rw = I - D^-1 W (Shi & Malik; von Luxburg
// 2007, Algorithm 2) and seeded k-means++, plus the paper's rigidity similarity between point
// trajectories (§3.5).
#include <Eigen/Core>
#include <vector>

#include "core/trajectories.h"

namespace cmx {

struct SpectralClusteringOptions {
  int clusters = 2;             ///< k
  int kmeans_restarts = 10;     ///< k-means++ initialisations; the lowest inertia wins
  int kmeans_iterations = 100;  ///< Lloyd iterations at most per restart
  int dense_max_points = 300;   ///< up to this size a full dense eigen-decomposition (Eigen), above it Spectra
  unsigned long seed = 1;       ///< k-means++ seed
  double regularization = 1e-3; ///< constant added to every similarity (see SpectralCluster)

  template <class F>
  void ForEachField(F&& f) {
    f("clusters", clusters, "number of clusters k");
    f("kmeans_restarts", kmeans_restarts, "k-means++ restarts");
    f("kmeans_iterations", kmeans_iterations, "Lloyd iterations per restart");
    f("dense_max_points", dense_max_points, "largest problem solved by a dense eigen-decomposition");
    f("seed", seed, "k-means++ seed");
    f("regularization", regularization, "constant added to every similarity");
  }
  void Check() const;
};

struct SpectralClusteringResult {
  std::vector<int> labels;         ///< per item, 0..k-1 (label 0 = the cluster of item 0)
  std::vector<double> eigenvalues; ///< the k smallest eigenvalues of L_rw, ascending
  double inertia = 0;              ///< k-means cost in the spectral embedding
};

/// Clusters items given their symmetric, non-negative similarity matrix (the diagonal is used
/// as given). A small constant is added to every similarity (regularized spectral clustering,
/// Amini et al. 2013): groups that are disconnected (rigid parts moving apart have similarity
/// ~0) stay weakly linked, so the eigenvalue 0 of L_rw is simple and a Krylov solver, which
/// finds only one copy of a repeated eigenvalue, still sees the split as the second eigenvector.
/// Items with zero degree are an error (std::invalid_argument).
SpectralClusteringResult SpectralCluster(const Eigen::MatrixXd& similarity, const SpectralClusteringOptions& options = {});

/// k-means with k-means++ seeding on the rows of `rows`; returns labels (canonical: in order of
/// first appearance) and sets *inertia.
std::vector<int> KMeans(const Eigen::MatrixXd& rows, int k, int restarts, int iterations, unsigned long seed,
                        double* inertia = nullptr);

/// s_ij = exp(-(d_max - d_min)^2 / (2 sigma^2)), d_min / d_max the smallest / largest distance
/// between trajectories i and j over frames first..last (inclusive): 1 for a pair that moves
/// rigidly together. `points` are model indices.
Eigen::MatrixXd TrajectorySimilarity(const PointTrajectories& trajectories, const std::vector<int>& points, int first,
                                     int last, double sigma);

}  // namespace cmx
