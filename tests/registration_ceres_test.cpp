// The non-rigid energy minimized by Ceres on a small problem: Gauss-Newton + CG must reach the
// same minimum (same energy within 1e-4 relative, close transforms).
#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "registration/nonrigid_icp.h"
#include "tests/registration_test_scene.h"

namespace cmx {
namespace {

// R = Rz(g) Ry(b) Rx(a), templated for automatic differentiation.
template <class T>
void Rotation(const T* th, T R[9]) {
  const T ca = ceres::cos(th[0]), sa = ceres::sin(th[0]), cb = ceres::cos(th[1]), sb = ceres::sin(th[1]),
          cg = ceres::cos(th[2]), sg = ceres::sin(th[2]);
  R[0] = cg * cb;
  R[1] = cg * sb * sa - sg * ca;
  R[2] = cg * sb * ca + sg * sa;
  R[3] = sg * cb;
  R[4] = sg * sb * sa + cg * ca;
  R[5] = sg * sb * ca - cg * sa;
  R[6] = -sb;
  R[7] = cb * sa;
  R[8] = cb * ca;
}

// Ceres minimizes 1/2 sum |f|^2: sqrt(2) (m.r, sqrt(w) r) gives (m.r)^2 + w |r|^2.
struct DataCost {
  Eigen::Vector3d x, y, m;
  double w;
  template <class T>
  bool operator()(const T* th, T* res) const {
    T r[3];
    for (int k = 0; k < 3; ++k) r[k] = T(x[k]) + th[3 + k] - T(y[k]);
    const T rn = T(m[0]) * r[0] + T(m[1]) * r[1] + T(m[2]) * r[2];
    res[0] = T(std::sqrt(2.0)) * rn;
    for (int k = 0; k < 3; ++k) res[1 + k] = T(std::sqrt(2.0 * w)) * r[k];
    return true;
  }
};

// One component of T_i - T_j (about the pair's midpoint); HuberLoss(delta) scaled by
// w_stiff W_e gives w_stiff W_e L_delta(component) as the Ceres cost.
struct StiffCost {
  Eigen::Vector3d h;
  int c;
  template <class T>
  bool operator()(const T* ti, const T* tj, T* res) const {
    if (c < 3) {
      res[0] = ti[c] - tj[c];
      return true;
    }
    T Ri[9], Rj[9];
    Rotation(ti, Ri);
    Rotation(tj, Rj);
    const int k = c - 3;
    T v = ti[3 + k] - tj[3 + k];
    for (int l = 0; l < 3; ++l) v += (Ri[3 * k + l] + Rj[3 * k + l]) * T(h[l]);
    v -= T(2.0 * h[k]);
    res[0] = v;
    return true;
  }
};

TEST(NonRigidCeres, GaussNewtonCgReachesTheCeresMinimum) {
  const Camera cam = testscene::SmallCamera();
  const double angle = 4.0 * M_PI / 180.0;
  const auto model = testscene::Render(testscene::DoorScene(0.0), cam, 16, 8);
  const auto frame = testscene::Render(testscene::DoorScene(angle), cam, 2);
  ASSERT_GT(model.cloud.size(), 200u);
  ASSERT_LT(model.cloud.size(), 400u);
  NonRigidIcpOptions o;
  o.sigma_reg = 0.05;
  o.neighbour_radius = 0.15;
  o.max_distance = 0.1;
  // Correspondences from one nearest-neighbour pass, then fixed for both solvers.
  o.max_icp_iterations = 1;
  const std::vector<int> corr = RegisterNonRigid(model.cloud, frame.cloud, o).correspondence;
  o.max_icp_iterations = 300;
  o.max_cg_iterations = 3000;
  o.cg_tolerance = 1e-12;
  o.convergence_threshold = 1e-10;
  o.convergence_energy_ratio = 0;  // to the minimum, not to the tracking's stopping point
  NonRigidIcp icp(model.cloud, o);
  const NonRigidIcpResult mine = icp.Solve(model.cloud, frame.cloud, corr);
  const StiffnessGraph& g = icp.graph();

  const int n = static_cast<int>(model.cloud.size());
  std::vector<Vector6d> theta(n, Vector6d::Zero());
  ceres::Problem problem;
  for (int i = 0; i < n; ++i) problem.AddParameterBlock(theta[i].data(), 6);
  for (int i = 0; i < n; ++i) {
    if (corr[i] < 0) continue;
    auto* f = new DataCost{model.cloud.points[i].cast<double>(), frame.cloud.points[corr[i]].cast<double>(),
                           frame.cloud.normals[corr[i]].cast<double>(), o.point_to_point_weight};
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<DataCost, 4, 6>(f), nullptr, theta[i].data());
  }
  for (size_t e = 0; e < g.edges(); ++e) {
    const int i = g.edge_i[e], j = g.edge_j[e];
    const Eigen::Vector3d h = 0.5 * (model.cloud.points[j] - model.cloud.points[i]).cast<double>();
    for (int c = 0; c < 6; ++c) {
      auto* loss = new ceres::ScaledLoss(new ceres::HuberLoss(o.huber_delta), o.stiffness_weight * g.weight[e],
                                         ceres::TAKE_OWNERSHIP);
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<StiffCost, 1, 6, 6>(new StiffCost{h, c}), loss,
                               theta[i].data(), theta[j].data());
    }
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = 1000;
  so.function_tolerance = 1e-16;
  so.gradient_tolerance = 1e-16;
  so.parameter_tolerance = 1e-16;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);

  const double e_ceres = icp.Energy(model.cloud, frame.cloud, corr, theta);
  const double e_mine = icp.Energy(model.cloud, frame.cloud, corr, mine.parameters);
  std::printf("Ceres: %d iterations, cost %.10e (our energy of its solution %.10e)\n",
              static_cast<int>(summary.iterations.size()), summary.final_cost, e_ceres);
  std::printf("GN+CG: %d steps, %d CG, energy %.10e; relative difference %.3e\n", mine.gauss_newton_iterations,
              mine.cg_iterations, e_mine, (e_mine - e_ceres) / e_ceres);
  // Both sides evaluate the same energy ...
  EXPECT_NEAR(summary.final_cost, e_ceres, 1e-9 * e_ceres);
  // ... and reach the same minimum.
  EXPECT_LT(std::abs(e_mine - e_ceres) / e_ceres, 1e-4);
  double worst_pos = 0, worst_rot = 0;
  std::vector<double> pos;
  for (int i = 0; i < n; ++i) {
    const double d = (mine.parameters[i].tail<3>() - theta[i].tail<3>()).norm();
    pos.push_back(d);
    worst_pos = std::max(worst_pos, d);
    worst_rot = std::max(worst_rot, (mine.parameters[i].head<3>() - theta[i].head<3>()).cwiseAbs().maxCoeff());
  }
  std::printf("transforms: displacement differs by %.4f mm median, %.4f mm max; angles by %.4f deg max\n",
              1e3 * testscene::Median(pos), 1e3 * worst_pos, worst_rot * 180 / M_PI);
  EXPECT_LT(testscene::Median(pos), 0.05e-3);
  EXPECT_LT(worst_pos, 0.5e-3);
  EXPECT_LT(worst_rot * 180 / M_PI, 0.2);
}

TEST(NonRigidCeres, EnergyMatchesCeresAtAnyParameters) {
  // The energy (and its pieces) at random parameters, against Ceres's evaluation of the same
  // cost: checks the residual definitions independently of either solver.
  const Camera cam = testscene::SmallCamera();
  const auto model = testscene::Render(testscene::DoorScene(0.0), cam, 20, 8);
  const auto frame = testscene::Render(testscene::DoorScene(0.05), cam, 2);
  NonRigidIcpOptions o;
  o.max_icp_iterations = 1;
  o.max_distance = 0.1;
  const std::vector<int> corr = RegisterNonRigid(model.cloud, frame.cloud, o).correspondence;
  NonRigidIcp icp(model.cloud, o);
  const StiffnessGraph& g = icp.graph();
  const int n = static_cast<int>(model.cloud.size());
  std::mt19937 rng(7);
  std::normal_distribution<double> nd(0.0, 0.02);
  std::vector<Vector6d> theta(n);
  for (auto& t : theta)
    for (int k = 0; k < 6; ++k) t[k] = nd(rng);
  ceres::Problem problem;
  for (int i = 0; i < n; ++i) {
    if (corr[i] < 0) continue;
    auto* f = new DataCost{model.cloud.points[i].cast<double>(), frame.cloud.points[corr[i]].cast<double>(),
                           frame.cloud.normals[corr[i]].cast<double>(), o.point_to_point_weight};
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<DataCost, 4, 6>(f), nullptr, theta[i].data());
  }
  for (size_t e = 0; e < g.edges(); ++e) {
    const int i = g.edge_i[e], j = g.edge_j[e];
    const Eigen::Vector3d h = 0.5 * (model.cloud.points[j] - model.cloud.points[i]).cast<double>();
    for (int c = 0; c < 6; ++c) {
      auto* loss = new ceres::ScaledLoss(new ceres::HuberLoss(o.huber_delta), o.stiffness_weight * g.weight[e],
                                         ceres::TAKE_OWNERSHIP);
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<StiffCost, 1, 6, 6>(new StiffCost{h, c}), loss,
                               theta[i].data(), theta[j].data());
    }
  }
  double cost = 0;
  problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
  const double mine = icp.Energy(model.cloud, frame.cloud, corr, theta);
  EXPECT_NEAR(mine, cost, 1e-10 * cost);
}

}  // namespace
}  // namespace cmx
