// Spectral clustering (random-walk Laplacian + k-means++) separates two rigidly moving groups of
// point trajectories with the paper's rigidity similarity.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "segmentation/spectral_clustering.h"

namespace cmx {
namespace {

// Two interleaved groups in the same 0.3 m box: group 0 static, group 1 turning by up to 40
// degrees about a hinge axis `hinge_gap` outside the box (a door), so its slowest point moves by
// 0.7 * hinge_gap. Noise sigma per coordinate and frame.
PointTrajectories TwoRigidGroups(int n, int frames, float noise, unsigned seed, std::vector<int>* truth,
                                 float hinge_gap = 0.1f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-0.15f, 0.15f);
  std::normal_distribution<float> g(0.f, noise);
  PointTrajectories traj(frames, n);
  truth->assign(n, 0);
  const Eigen::Vector3f pivot(-0.15f - hinge_gap, 0, 1.0f);
  for (int i = 0; i < n; ++i) {
    (*truth)[i] = i % 2;
    const Eigen::Vector3f p0(u(rng), u(rng), 1.0f + 0.2f * u(rng));
    for (int t = 0; t < frames; ++t) {
      Eigen::Vector3f p = p0;
      if ((*truth)[i] == 1) {
        const float angle = 0.7f * t / (frames - 1);
        p = pivot + Eigen::AngleAxisf(angle, Eigen::Vector3f::UnitY()) * (p0 - pivot);
      }
      traj.at(t, i) = p + Eigen::Vector3f(g(rng), g(rng), g(rng));
    }
  }
  return traj;
}

double Agreement(const std::vector<int>& labels, const std::vector<int>& truth) {
  int same = 0;
  for (size_t i = 0; i < labels.size(); ++i) same += labels[i] == truth[i];
  const double a = static_cast<double>(same) / labels.size();
  return std::max(a, 1.0 - a);  // cluster ids are arbitrary
}

std::vector<int> All(int n) {
  std::vector<int> v(n);
  for (int i = 0; i < n; ++i) v[i] = i;
  return v;
}

TEST(SpectralClustering, SeparatesTwoRigidGroupsDense) {
  std::vector<int> truth;
  const PointTrajectories traj = TwoRigidGroups(200, 12, 0.0f, 1, &truth);
  const Eigen::MatrixXd S = TrajectorySimilarity(traj, All(200), 0, 11, 0.01);
  EXPECT_DOUBLE_EQ(S(0, 2), 1.0);  // two static points: constant distance
  EXPECT_LT(S(0, 1), 1.0);
  SpectralClusteringOptions o;
  o.dense_max_points = 1000;  // Eigen path
  const SpectralClusteringResult r = SpectralCluster(S, o);
  EXPECT_EQ(Agreement(r.labels, truth), 1.0);
  ASSERT_EQ(r.eigenvalues.size(), 2u);
  EXPECT_NEAR(r.eigenvalues[0], 0.0, 1e-9);  // L_rw always has eigenvalue 0
  EXPECT_LT(r.eigenvalues[1], 0.5);         // a second cluster (points near the hinge link them)
}

TEST(SpectralClustering, SeparatesTwoRigidGroupsWithNoiseSpectra) {
  std::vector<int> truth;
  const PointTrajectories traj = TwoRigidGroups(800, 15, 0.001f, 2, &truth);
  const Eigen::MatrixXd S = TrajectorySimilarity(traj, All(800), 0, 14, 0.01);
  SpectralClusteringOptions o;
  o.dense_max_points = 100;  // Spectra path
  const SpectralClusteringResult r = SpectralCluster(S, o);
  EXPECT_GE(Agreement(r.labels, truth), 0.995);
}

TEST(SpectralClustering, HingeAtTheBoxEdge) {
  // The hinge on the box edge: points next to it barely move, a few may join the static group.
  std::vector<int> truth;
  const PointTrajectories traj = TwoRigidGroups(300, 12, 0.0f, 5, &truth, 0.0f);
  const Eigen::MatrixXd S = TrajectorySimilarity(traj, All(300), 0, 11, 0.01);
  EXPECT_GE(Agreement(SpectralCluster(S).labels, truth), 0.97);
}

TEST(SpectralClustering, SameSeedSameLabels) {
  std::vector<int> truth;
  const PointTrajectories traj = TwoRigidGroups(400, 10, 0.002f, 3, &truth);
  const Eigen::MatrixXd S = TrajectorySimilarity(traj, All(400), 0, 9, 0.01);
  SpectralClusteringOptions o;
  o.seed = 11;
  EXPECT_EQ(SpectralCluster(S, o).labels, SpectralCluster(S, o).labels);
}

TEST(SpectralClustering, KMeansFindsSeparatedBlobs) {
  Eigen::MatrixXd x(60, 2);
  std::mt19937 rng(4);
  std::normal_distribution<double> g(0, 0.1);
  for (int i = 0; i < 60; ++i) x.row(i) << (i < 20 ? 0 : i < 40 ? 5 : 10) + g(rng), g(rng);
  double inertia = 0;
  const std::vector<int> l = KMeans(x, 3, 5, 100, 1, &inertia);
  for (int i = 0; i < 60; ++i) EXPECT_EQ(l[i], i / 20);  // canonical ids in order of appearance
  EXPECT_LT(inertia, 60 * 2 * 0.1 * 0.1 * 2);
}

TEST(SpectralClustering, RejectsZeroDegree) {
  Eigen::MatrixXd S = Eigen::MatrixXd::Identity(3, 3);
  S(2, 2) = 0;
  EXPECT_THROW(SpectralCluster(S), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
