// The non-rigid solver's parts alone: the preconditioned CG on small SPD systems, and the
// two-level preconditioner on the normal equations of a small sheet.
#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <memory>
#include <random>
#include <utility>
#include <vector>

#include "registration/normal_equations.h"
#include "registration/pcg.h"
#include "registration/stiffness_graph.h"
#include "registration/two_level_preconditioner.h"

namespace cmx {
namespace {

// A dense SPD system for SolvePcg: product and block-Jacobi (or identity) preconditioner, each
// computed by one thread of the region and shared through the single's barrier.
struct DenseSystem {
  Eigen::MatrixXd A;
  bool block_jacobi = false;
  double dot = 0;
  int blocks() const { return static_cast<int>(A.rows() / 6); }
  double Apply(const Eigen::VectorXd& p, const Eigen::VectorXf&, Eigen::VectorXd* q) {
#pragma omp single
    {
      *q = A * p;
      dot = p.dot(*q);
    }
    return dot;
  }
  double Precondition(const Eigen::VectorXd& r, Eigen::VectorXd* z) {
#pragma omp single
    {
      z->resize(r.size());
      for (int b = 0; b < blocks(); ++b) {
        const Eigen::Matrix<double, 6, 6> D = A.block<6, 6>(6 * b, 6 * b);
        z->segment<6>(6 * b) = block_jacobi ? Eigen::Matrix<double, 6, 1>(D.llt().solve(r.segment<6>(6 * b)))
                                            : Eigen::Matrix<double, 6, 1>(r.segment<6>(6 * b));
      }
      dot = r.dot(*z);
    }
    return dot;
  }
};

// SPD with condition number about `scale`^2: rows scaled per 6-block, plus a coupling.
Eigen::MatrixXd RandomSpd(int blocks, double scale, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  const int m = 6 * blocks;
  Eigen::MatrixXd B(m, m);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j) B(i, j) = normal(rng);
  Eigen::MatrixXd A = B * B.transpose() / m + Eigen::MatrixXd::Identity(m, m);
  Eigen::VectorXd d(m);
  for (int b = 0; b < blocks; ++b) d.segment<6>(6 * b).setConstant(std::pow(scale, static_cast<double>(b) / (blocks - 1)));
  return d.asDiagonal() * A * d.asDiagonal();
}

TEST(Pcg, SolvesASmallSpdSystemToItsTolerance) {
  DenseSystem sys{RandomSpd(5, 10.0, 1)};
  const Eigen::VectorXd g = Eigen::VectorXd::LinSpaced(30, -1.0, 2.0);
  PcgWorkspace w;
  w.Resize(sys.blocks());
  const PcgOptions o{200, 1e-10};
  const PcgResult r = SolvePcg(sys, g, o, &w);
  const Eigen::VectorXd exact = sys.A.ldlt().solve(-g);
  EXPECT_LE(r.relative_residual, 1e-10);
  EXPECT_LE(r.iterations, 60);  // 30 unknowns: finite termination, give or take rounding
  EXPECT_LT((w.x - exact).norm(), 1e-8 * exact.norm());
  EXPECT_NEAR((sys.A * w.x + g).norm() / g.norm(), r.relative_residual, 1e-12);
}

TEST(Pcg, StopsAtTheIterationCapAndReportsItsResidual) {
  DenseSystem sys{RandomSpd(8, 100.0, 2)};
  const Eigen::VectorXd g = Eigen::VectorXd::Ones(48);
  PcgWorkspace w;
  w.Resize(sys.blocks());
  const PcgResult r = SolvePcg(sys, g, PcgOptions{3, 1e-12}, &w);
  EXPECT_EQ(r.iterations, 3);
  EXPECT_GT(r.relative_residual, 1e-12);
  EXPECT_NEAR((sys.A * w.x + g).norm() / g.norm(), r.relative_residual, 1e-9);
}

TEST(Pcg, ZeroRightHandSideGivesZeroWithoutIterating) {
  DenseSystem sys{RandomSpd(2, 1.0, 3)};
  PcgWorkspace w;
  w.Resize(sys.blocks());
  w.x.setOnes();
  const PcgResult r = SolvePcg(sys, Eigen::VectorXd::Zero(12), PcgOptions{}, &w);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(w.x.norm(), 0.0);
}

TEST(Pcg, BlockJacobiCutsIterationsOnABadlyScaledSystem) {
  DenseSystem plain{RandomSpd(10, 1e3, 4)};
  DenseSystem jacobi = plain;
  jacobi.block_jacobi = true;
  const Eigen::VectorXd g = Eigen::VectorXd::LinSpaced(60, 1.0, -1.0);
  PcgWorkspace w;
  w.Resize(plain.blocks());
  const PcgOptions o{1000, 1e-8};
  const int without = SolvePcg(plain, g, o, &w).iterations;
  const int with = SolvePcg(jacobi, g, o, &w).iterations;
  EXPECT_LT(2 * with, without) << "block-Jacobi " << with << ", none " << without;
}

// A gently curved sheet of 16 x 16 points 1 cm apart, normals along the curvature, paired
// with itself shifted: the normal equations of a small non-rigid registration.
struct Sheet {
  PointCloud state, frame;
  std::vector<int> corr;
  Sheet() {
    for (int v = 0; v < 16; ++v)
      for (int u = 0; u < 16; ++u) {
        const float x = 0.01f * u, y = 0.01f * v, z = 0.5f + 0.2f * x * x;
        state.points.emplace_back(x, y, z);
        state.normals.push_back(Eigen::Vector3f(-0.4f * x, 0, -1).normalized());
        frame.points.push_back(state.points.back() + Eigen::Vector3f(0.003f, -0.002f, 0.004f * x));
        frame.normals.push_back(state.normals.back());
        corr.push_back(v % 5 == 0 && u % 3 == 0 ? -1 : 16 * v + u);  // some points without a pair
      }
  }
};

// The dense matrix of H v = eq.Apply(v), column by column.
Eigen::MatrixXd DenseNormalMatrix(NonRigidNormalEquations& eq, int n) {
  Eigen::MatrixXd H(6 * n, 6 * n);
  Eigen::VectorXd e = Eigen::VectorXd::Zero(6 * n), q(6 * n);
  for (int c = 0; c < 6 * n; ++c) {
    e[c] = 1;
    eq.Apply(e, e.cast<float>(), &q);
    H.col(c) = q;
    e[c] = 0;
  }
  return H;
}

struct SheetSystem {
  Sheet sheet;
  NonRigidIcpOptions options;
  StiffnessGraph graph;
  std::unique_ptr<NonRigidNormalEquations> eq;
  TwoLevelPreconditioner pre;
  int n = 0;
  explicit SheetSystem(int cluster_size) {
    options.coarse_cluster_size = cluster_size;
    graph = BuildStiffnessGraph(sheet.state.points, options, &sheet.state.normals);
    n = graph.points;
    eq = std::make_unique<NonRigidNormalEquations>(graph, options);
    pre.Resize(n);
    pre.BuildAggregates(graph, options.coarse_cluster_size, nullptr);
    pre.CentreAggregates(sheet.state);
    eq->SetState(sheet.state);
    std::vector<Vector6d> theta(n, Vector6d::Zero());
    eq->Linearize(sheet.state, sheet.frame, sheet.corr, theta, 1e-4, &pre);
    pre.Factor(graph, eq->half_edges(), eq->edge_weights(), eq->data_blocks(), eq->diagonal());
  }
};

TEST(TwoLevelPreconditioner, AggregatesCoverEveryPointInConnectedGroups) {
  SheetSystem s(64);
  ASSERT_GT(s.pre.aggregate_count(), 1);
  ASSERT_EQ(static_cast<int>(s.pre.aggregates().size()), s.n);
  std::vector<int> size(s.pre.aggregate_count(), 0);
  for (int a : s.pre.aggregates()) {
    ASSERT_GE(a, 0);
    ASSERT_LT(a, s.pre.aggregate_count());
    ++size[a];
  }
  for (int c : size) EXPECT_GE(c, 64 / 4);  // small leftovers are folded into a neighbour
  EXPECT_TRUE(s.pre.coarse_factored());
}

TEST(TwoLevelPreconditioner, IsSymmetricPositiveDefinite) {
  SheetSystem s(64);
  const int m = 6 * s.n;
  Eigen::MatrixXd Z(m, m);
  Eigen::VectorXd e = Eigen::VectorXd::Zero(m), z(m);
  for (int c = 0; c < m; ++c) {
    e[c] = 1;
    s.pre.Apply(e, s.sheet.state, &z);
    Z.col(c) = z;
    e[c] = 0;
  }
  EXPECT_LT((Z - Z.transpose()).norm(), 1e-9 * Z.norm());
  Eigen::LLT<Eigen::MatrixXd> llt(0.5 * (Z + Z.transpose()));
  EXPECT_EQ(llt.info(), Eigen::Success);
}

// The coarse level solves H exactly on its space: with block-Jacobi switched off (blocks of
// 1e30), r = H P u is mapped back to P u, P the aggregates' rigid increments.
TEST(TwoLevelPreconditioner, CoarseLevelInvertsHOnTheAggregatesRigidMotions) {
  SheetSystem s(64);
  const Eigen::MatrixXd H = DenseNormalMatrix(*s.eq, s.n);
  for (int k = 0; k < s.n; ++k) s.pre.SetBlock(k, 1e30 * Matrix6d::Identity());
  const int na = s.pre.aggregate_count();
  std::vector<Eigen::Vector3d> centre(na, Eigen::Vector3d::Zero());
  std::vector<int> count(na, 0);
  for (int i = 0; i < s.n; ++i) {
    centre[s.pre.aggregates()[i]] += s.sheet.state.points[i].cast<double>();
    ++count[s.pre.aggregates()[i]];
  }
  for (int a = 0; a < na; ++a) centre[a] /= count[a];
  std::mt19937 rng(5);
  std::normal_distribution<double> normal;
  Eigen::VectorXd u(6 * na);
  for (int k = 0; k < u.size(); ++k) u[k] = normal(rng);
  Eigen::VectorXd Pu(6 * s.n);
  for (int i = 0; i < s.n; ++i) {
    const int a = s.pre.aggregates()[i];
    const Eigen::Vector3d ur = u.segment<3>(6 * a);
    Pu.segment<3>(6 * i) = ur;
    Pu.segment<3>(6 * i + 3) = u.segment<3>(6 * a + 3) + ur.cross(s.sheet.state.points[i].cast<double>() - centre[a]);
  }
  // P^T v: per aggregate (sum r_rot + q x r_t, sum r_t).
  auto restrict = [&](const Eigen::VectorXd& v) {
    Eigen::VectorXd out = Eigen::VectorXd::Zero(6 * na);
    for (int i = 0; i < s.n; ++i) {
      const int a = s.pre.aggregates()[i];
      const Eigen::Vector3d q = s.sheet.state.points[i].cast<double>() - centre[a];
      out.segment<3>(6 * a) += v.segment<3>(6 * i) + q.cross(v.segment<3>(6 * i + 3));
      out.segment<3>(6 * a + 3) += v.segment<3>(6 * i + 3);
    }
    return out;
  };
  const Eigen::VectorXd r = H * Pu;
  Eigen::VectorXd z(6 * s.n);
  s.pre.Apply(r, s.sheet.state, &z);
  // z solves the coarse system: P^T H z = P^T r (the product is in float, the coarse matrix in
  // double, so the comparison is of residuals, not of the ill-conditioned solutions).
  EXPECT_LT((restrict(H * z) - restrict(r)).norm(), 1e-5 * restrict(r).norm());
  EXPECT_GT(Pu.dot(z), 0.9 * Pu.squaredNorm());
}

TEST(TwoLevelPreconditioner, CoarseLevelCutsCgIterationsOnAStiffSheet) {
  auto iterations = [](int cluster_size) {
    SheetSystem s(cluster_size);
    struct {
      NonRigidNormalEquations& eq;
      TwoLevelPreconditioner& pre;
      const PointCloud& state;
      int n;
      int blocks() const { return n; }
      double Apply(const Eigen::VectorXd& p, const Eigen::VectorXf& pf, Eigen::VectorXd* q) { return eq.Apply(p, pf, q); }
      double Precondition(const Eigen::VectorXd& r, Eigen::VectorXd* z) { return pre.Apply(r, state, z); }
    } sys{*s.eq, s.pre, s.sheet.state, s.n};
    PcgWorkspace w;
    w.Resize(s.n);
    return SolvePcg(sys, s.eq->gradient(), PcgOptions{2000, 1e-6}, &w).iterations;
  };
  const int jacobi = iterations(0), two_level = iterations(64);
  EXPECT_LT(3 * two_level, jacobi) << "two-level " << two_level << ", block-Jacobi " << jacobi;
}

TEST(TwoLevelPreconditioner, SameBitsOnAnyThreadCount) {
  auto solve = [](int threads) {
    omp_set_num_threads(threads);
    SheetSystem s(64);
    Eigen::VectorXd r = s.eq->gradient(), z(6 * s.n);
    double dot = 0;
#pragma omp parallel
    {
      const double d = s.pre.Apply(r, s.sheet.state, &z);
#pragma omp master
      dot = d;
    }
    return std::make_pair(z, dot);
  };
  const auto one = solve(1), two = solve(2);
  omp_set_num_threads(omp_get_num_procs());
  EXPECT_EQ(one.second, two.second);
  EXPECT_TRUE(one.first == two.first);
}

}  // namespace
}  // namespace cmx
