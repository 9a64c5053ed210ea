#include "registration/nonrigid_icp.h"

#include <omp.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "core/check.h"
#include "core/log.h"
#include "registration/kdtree.h"

namespace cmx {

void NonRigidIcpOptions::Check() const {
  CheckNonNegative("nonrigid.point_to_point_weight", point_to_point_weight);
  CheckNonNegative("nonrigid.stiffness_weight", stiffness_weight);
  CheckPositive("nonrigid.huber_delta", huber_delta);
  CheckRange("nonrigid.neighbours", neighbours, 1, 64);
  CheckPositive("nonrigid.sigma_reg", sigma_reg);
  CheckPositive("nonrigid.neighbour_radius", neighbour_radius);
  CheckOneOf("nonrigid.pivot", pivot, {"centroid", "origin"});
  CheckPositive("nonrigid.max_distance", max_distance);
  CheckRange("nonrigid.max_normal_angle_deg", max_normal_angle_deg, 0.0, 180.0);
  CheckNonNegative("nonrigid.max_color_difference", max_color_difference);
  CheckRange("nonrigid.max_icp_iterations", max_icp_iterations, 1, 1000);
  CheckRange("nonrigid.gauss_newton_iterations", gauss_newton_iterations, 1, 100);
  CheckRange("nonrigid.max_cg_iterations", max_cg_iterations, 1, 100000);
  CheckRange("nonrigid.cg_tolerance", cg_tolerance, 1e-12, 1.0);
  CheckNonNegative("nonrigid.convergence_threshold", convergence_threshold);
  CheckNonNegative("nonrigid.damping", damping);
  CheckRange("nonrigid.coarse_cluster_size", coarse_cluster_size, 0, 1000000);
}

namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Eigen::Matrix3d;
using Eigen::Vector3d;
using Eigen::Vector3f;

// Points per chunk of the deterministic reductions: partial sums per fixed chunk, summed in
// chunk order, give the same result on any thread count.
constexpr int kChunk = 256;

int Chunks(int n) { return (n + kChunk - 1) / kChunk; }

// R = Rz(g) Ry(b) Rx(a) and its derivatives by a, b, g.
struct EulerRotation {
  Matrix3d R, dA, dB, dG;
};

EulerRotation EulerWithDerivatives(double a, double b, double g) {
  const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b), cg = std::cos(g),
               sg = std::sin(g);
  Matrix3d Rx, Ry, Rz, dRx, dRy, dRz;
  Rx << 1, 0, 0, 0, ca, -sa, 0, sa, ca;
  Ry << cb, 0, sb, 0, 1, 0, -sb, 0, cb;
  Rz << cg, -sg, 0, sg, cg, 0, 0, 0, 1;
  dRx << 0, 0, 0, 0, -sa, -ca, 0, ca, -sa;
  dRy << -sb, 0, cb, 0, 0, 0, -cb, 0, -sb;
  dRz << -sg, -cg, 0, cg, -sg, 0, 0, 0, 0;
  EulerRotation e;
  const Matrix3d RzRy = Rz * Ry;
  e.R = RzRy * Rx;
  e.dA = RzRy * dRx;
  e.dB = Rz * dRy * Rx;
  e.dG = dRz * Ry * Rx;
  return e;
}

// Huber loss L(d) = d^2/2 (|d| <= delta), delta (|d| - delta/2) beyond; its IRLS weight
// w(d) = L'(d) / d = 1 or delta / |d|, so that d^2 w / 2 has L's gradient at d.
inline double Huber(double d, double delta) {
  const double a = std::abs(d);
  return a <= delta ? 0.5 * d * d : delta * (a - 0.5 * delta);
}
inline double HuberWeight(double d, double delta) {
  const double a = std::abs(d);
  return a <= delta ? 1.0 : delta / a;
}

bool HasColors(const PointCloud& c) { return !c.colors.empty() && c.colors.size() == c.points.size(); }

}  // namespace

Eigen::Matrix3d EulerToRotation(double alpha, double beta, double gamma) {
  return (Eigen::AngleAxisd(gamma, Vector3d::UnitZ()) * Eigen::AngleAxisd(beta, Vector3d::UnitY()) *
          Eigen::AngleAxisd(alpha, Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Isometry3d WarpParamsToIsometry(const Vector6d& params, const Eigen::Vector3d& pivot) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const Matrix3d R = EulerToRotation(params[0], params[1], params[2]);
  T.linear() = R;
  T.translation() = pivot + params.tail<3>() - R * pivot;
  return T;
}

Vector6d IsometryToWarpParams(const Eigen::Isometry3d& T, const Eigen::Vector3d& pivot) {
  const Matrix3d R = T.linear();
  // R = Rz(g) Ry(b) Rx(a): R(2,0) = -sin b, R(2,1) = cos b sin a, R(2,2) = cos b cos a,
  // R(1,0) = sin g cos b, R(0,0) = cos g cos b.
  Vector6d p;
  p[1] = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
  p[0] = std::atan2(R(2, 1), R(2, 2));
  p[2] = std::atan2(R(1, 0), R(0, 0));
  p.tail<3>() = T.translation() - pivot + R * pivot;
  return p;
}

void CheckRegistrationCloud(const PointCloud& cloud, const char* what) {
  const size_t n = cloud.points.size();
  if (n == 0) throw std::invalid_argument(std::string(what) + " is empty (no valid depth?)");
  if (n < 3) {
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(n) +
                                " point(s); registration needs at least 3 non-collinear points");
  }
  if (cloud.normals.size() != n) {
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(cloud.normals.size()) +
                                " normals for " + std::to_string(n) + " points");
  }
  if (!cloud.colors.empty() && cloud.colors.size() != n) {
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(cloud.colors.size()) +
                                " colors for " + std::to_string(n) + " points");
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    if (!cloud.points[i].allFinite() || !cloud.normals[i].allFinite()) {
      throw std::invalid_argument(std::string(what) + ": point " + std::to_string(i) + " is not finite");
    }
    if (!(cloud.normals[i].squaredNorm() > 0.25f)) {
      throw std::invalid_argument(std::string(what) + ": normal " + std::to_string(i) + " is not a unit vector");
    }
    mean += cloud.points[i].cast<double>();
  }
  mean /= static_cast<double>(n);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d d = cloud.points[i].cast<double>() - mean;
    cov += d * d.transpose();
  }
  cov /= static_cast<double>(n);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d ev = es.eigenvalues();  // ascending
  // Spread across the line below ~1 um (or 1e-6 of the extent): the points are collinear and
  // a warp field (or even a rigid pose) is not determined.
  if (!(ev[1] > 1e-12 && ev[1] > 1e-12 * ev[2])) {
    throw std::invalid_argument(std::string(what) + ": all points are collinear (or coincide); cannot register");
  }
}

StiffnessGraph BuildStiffnessGraph(const std::vector<Eigen::Vector3f>& points, const NonRigidIcpOptions& options) {
  options.Check();
  const int n = static_cast<int>(points.size());
  StiffnessGraph g;
  g.points = n;
  g.offsets.assign(static_cast<size_t>(n) + 1, 0);
  if (n < 2) return g;
  const int k = std::min(options.neighbours, n - 1);
  const float r2 = static_cast<float>(options.neighbour_radius * options.neighbour_radius);
  const double inv2s2 = 1.0 / (2.0 * options.sigma_reg * options.sigma_reg);
  PointKdTree tree(points);
  // Directed kNN pairs (i, j in N(i)), stored as (min, max) so both directions of a pair meet.
  std::vector<std::pair<long long, double>> directed(static_cast<size_t>(n) * k, {-1, 0.0});
#pragma omp parallel
  {
    std::vector<int> idx(static_cast<size_t>(k) + 1);
    std::vector<float> d2(static_cast<size_t>(k) + 1);
#pragma omp for schedule(static)
    for (int i = 0; i < n; ++i) {
      const int found = tree.Knn(points[i], k + 1, idx.data(), d2.data());
      int used = 0;
      for (int m = 0; m < found && used < k; ++m) {
        const int j = idx[m];
        if (j == i) continue;
        auto& slot = directed[static_cast<size_t>(i) * k + used++];
        if (d2[m] > r2) continue;
        const long long a = std::min(i, j), b = std::max(i, j);
        slot = {a * n + b, std::exp(-static_cast<double>(d2[m]) * inv2s2)};
      }
    }
  }
  directed.erase(std::remove_if(directed.begin(), directed.end(), [](const auto& e) { return e.first < 0; }),
                 directed.end());
  std::sort(directed.begin(), directed.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  for (size_t m = 0; m < directed.size();) {
    size_t e = m;
    double w = 0;
    while (e < directed.size() && directed[e].first == directed[m].first) w += directed[e++].second;
    g.edge_i.push_back(static_cast<int>(directed[m].first / n));
    g.edge_j.push_back(static_cast<int>(directed[m].first % n));
    g.weight.push_back(w);
    m = e;
  }
  for (size_t e = 0; e < g.edges(); ++e) {
    ++g.offsets[g.edge_i[e] + 1];
    ++g.offsets[g.edge_j[e] + 1];
  }
  for (int p = 0; p < n; ++p) g.offsets[p + 1] += g.offsets[p];
  g.adjacent.resize(g.offsets[n]);
  g.adjacent_edge.resize(g.offsets[n]);
  std::vector<int> fill(g.offsets.begin(), g.offsets.end() - 1);
  for (size_t e = 0; e < g.edges(); ++e) {
    const int a = g.edge_i[e], b = g.edge_j[e];
    g.adjacent[fill[a]] = b;
    g.adjacent_edge[fill[a]++] = static_cast<int>(e);
    g.adjacent[fill[b]] = a;
    g.adjacent_edge[fill[b]++] = static_cast<int>(e);
  }
  return g;
}

struct NonRigidIcp::Impl {
  NonRigidIcpOptions opt;
  StiffnessGraph graph;
  int n = 0;

  // Buffers, sized once in the constructor (no allocation per iteration or per frame).
  std::vector<Vector6d> theta;      // current parameters
  std::vector<Matrix6d> Hd;         // data block (+ damping) of the normal equations
  std::vector<Matrix6d> Pinv;       // block-Jacobi preconditioner: inverse of the full diagonal block
  std::vector<Matrix3d> Jrot;       // d T_i(x_i) / d angles (the offsets' block is the identity)
  std::vector<Vector6d> s;          // per edge: IRLS stiffness weight of each component
  Eigen::VectorXd g, x, r, z, p, q;  // 6n each
  std::vector<double> partial_a, partial_b;
  std::vector<int> corr;
  std::vector<Vector3f> warped, warped_n;

  // Coarse level of the preconditioner: aggregates of graph-connected points sharing one 6D
  // increment (prolongation P: x_i = u_agg(i)); A_c = P^T H P is solved exactly (sparse
  // Cholesky, pattern analysed once). The low-frequency modes of the stiff graph Laplacian,
  // which block-Jacobi CG needs hundreds of iterations for, live in this space.
  int na = 0;
  std::vector<int> agg, agg_offsets, agg_members;
  std::vector<int> cpair_a, cpair_b, cpair_offsets, cpair_edges;
  std::vector<int> agg_pair_offsets, agg_pairs;
  Eigen::SparseMatrix<double> Ac;  // lower triangle
  std::vector<int> diag_index;     // 21 per aggregate (r >= c)
  std::vector<int> off_index;      // 6 per coarse pair
  std::vector<Vector6d> Sab;
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>, Eigen::Lower> llt;
  Eigen::VectorXd rc, uc;
  bool coarse_ok = false;

  explicit Impl(const PointCloud& model, const NonRigidIcpOptions& o) : opt(o) {
    opt.Check();
    CheckRegistrationCloud(model, "non-rigid ICP model");
    n = static_cast<int>(model.size());
    graph = BuildStiffnessGraph(model.points, opt);
    theta.assign(n, Vector6d::Zero());
    Hd.resize(n);
    Pinv.resize(n);
    Jrot.resize(n);
    s.resize(graph.edges());
    for (Eigen::VectorXd* v : {&g, &x, &r, &z, &p, &q}) v->setZero(6 * static_cast<Eigen::Index>(n));
    partial_a.resize(Chunks(n));
    partial_b.resize(Chunks(n));
    corr.assign(n, -1);
    warped.resize(n);
    warped_n.resize(n);
    BuildCoarse();
  }

  void BuildCoarse() {
    const int target = opt.coarse_cluster_size;
    na = 0;
    if (target <= 1 || n < 2 * target) return;
    agg.assign(n, -1);
    std::vector<int> queue;
    queue.reserve(n);
    std::vector<int> sizes;
    // Breadth-first growth from seeds in point order (raster order for back-projected clouds).
    for (int seed = 0; seed < n; ++seed) {
      if (agg[seed] >= 0) continue;
      const int id = na++;
      queue.clear();
      queue.push_back(seed);
      agg[seed] = id;
      for (size_t head = 0; head < queue.size() && static_cast<int>(queue.size()) < target; ++head) {
        const int i = queue[head];
        for (int a = graph.offsets[i]; a < graph.offsets[i + 1] && static_cast<int>(queue.size()) < target; ++a) {
          const int j = graph.adjacent[a];
          if (agg[j] < 0) {
            agg[j] = id;
            queue.push_back(j);
          }
        }
      }
      sizes.push_back(static_cast<int>(queue.size()));
    }
    // Fold small leftovers into a neighbouring full-size aggregate.
    const int small = std::max(1, target / 4);
    std::vector<int> remap(na);
    for (int a = 0; a < na; ++a) remap[a] = a;
    for (int i = 0; i < n; ++i) {
      const int a = agg[i];
      if (sizes[a] >= small || remap[a] != a) continue;
      for (int k = graph.offsets[i]; k < graph.offsets[i + 1]; ++k) {
        const int b = agg[graph.adjacent[k]];
        if (sizes[b] >= small) {
          remap[a] = b;
          break;
        }
      }
    }
    std::vector<int> compact(na, -1);
    int m = 0;
    for (int a = 0; a < na; ++a)
      if (remap[a] == a) compact[a] = m++;
    for (int i = 0; i < n; ++i) agg[i] = compact[remap[agg[i]]];
    na = m;
    agg_offsets.assign(na + 1, 0);
    for (int i = 0; i < n; ++i) ++agg_offsets[agg[i] + 1];
    for (int a = 0; a < na; ++a) agg_offsets[a + 1] += agg_offsets[a];
    agg_members.resize(n);
    {
      std::vector<int> fill(agg_offsets.begin(), agg_offsets.end() - 1);
      for (int i = 0; i < n; ++i) agg_members[fill[agg[i]]++] = i;
    }
    // Coarse pairs: aggregates joined by at least one fine edge, with their fine edges.
    std::vector<std::pair<long long, int>> keyed;
    for (size_t e = 0; e < graph.edges(); ++e) {
      const int a = agg[graph.edge_i[e]], b = agg[graph.edge_j[e]];
      if (a == b) continue;
      keyed.emplace_back(static_cast<long long>(std::min(a, b)) * na + std::max(a, b), static_cast<int>(e));
    }
    std::sort(keyed.begin(), keyed.end());
    cpair_a.clear();
    cpair_b.clear();
    cpair_offsets.assign(1, 0);
    cpair_edges.clear();
    for (size_t k = 0; k < keyed.size(); ++k) {
      if (k == 0 || keyed[k].first != keyed[k - 1].first) {
        if (k > 0) cpair_offsets.push_back(static_cast<int>(cpair_edges.size()));
        cpair_a.push_back(static_cast<int>(keyed[k].first / na));
        cpair_b.push_back(static_cast<int>(keyed[k].first % na));
      }
      cpair_edges.push_back(keyed[k].second);
    }
    if (!keyed.empty()) cpair_offsets.push_back(static_cast<int>(cpair_edges.size()));
    const int np = static_cast<int>(cpair_a.size());
    agg_pair_offsets.assign(na + 1, 0);
    for (int q = 0; q < np; ++q) {
      ++agg_pair_offsets[cpair_a[q] + 1];
      ++agg_pair_offsets[cpair_b[q] + 1];
    }
    for (int a = 0; a < na; ++a) agg_pair_offsets[a + 1] += agg_pair_offsets[a];
    agg_pairs.resize(agg_pair_offsets[na]);
    {
      std::vector<int> fill(agg_pair_offsets.begin(), agg_pair_offsets.end() - 1);
      for (int q = 0; q < np; ++q) {
        agg_pairs[fill[cpair_a[q]]++] = q;
        agg_pairs[fill[cpair_b[q]]++] = q;
      }
    }
    // Sparsity pattern (lower triangle): dense 6x6 diagonal blocks, diagonal off-diagonal blocks.
    std::vector<Eigen::Triplet<double>> trip;
    trip.reserve(static_cast<size_t>(na) * 21 + static_cast<size_t>(np) * 6);
    for (int a = 0; a < na; ++a)
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c <= r; ++c) trip.emplace_back(6 * a + r, 6 * a + c, 1.0);
    for (int q = 0; q < np; ++q)
      for (int k = 0; k < 6; ++k) trip.emplace_back(6 * cpair_b[q] + k, 6 * cpair_a[q] + k, 0.0);
    Ac.resize(6 * na, 6 * na);
    Ac.setFromTriplets(trip.begin(), trip.end());
    Ac.makeCompressed();
    auto index_of = [&](int row, int col) {
      const int* inner = Ac.innerIndexPtr();
      const int* begin = inner + Ac.outerIndexPtr()[col];
      const int* end = inner + Ac.outerIndexPtr()[col + 1];
      return static_cast<int>(std::lower_bound(begin, end, row) - inner);
    };
    diag_index.resize(static_cast<size_t>(na) * 21);
    for (int a = 0; a < na; ++a) {
      int k = 0;
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c <= r; ++c) diag_index[21 * a + k++] = index_of(6 * a + r, 6 * a + c);
    }
    off_index.resize(static_cast<size_t>(np) * 6);
    for (int q = 0; q < np; ++q)
      for (int k = 0; k < 6; ++k) off_index[6 * q + k] = index_of(6 * cpair_b[q] + k, 6 * cpair_a[q] + k);
    Sab.assign(np, Vector6d::Zero());
    llt.analyzePattern(Ac);
    rc.setZero(6 * na);
    uc.setZero(6 * na);
  }

  // Fills A_c = P^T H P from the current blocks and factorizes it.
  void FactorCoarse() {
    coarse_ok = false;
    if (na == 0) return;
    double* val = Ac.valuePtr();
    const int np = static_cast<int>(cpair_a.size());
#pragma omp parallel for schedule(static)
    for (int q = 0; q < np; ++q) {
      Vector6d sum = Vector6d::Zero();
      for (int k = cpair_offsets[q]; k < cpair_offsets[q + 1]; ++k) sum += s[cpair_edges[k]];
      Sab[q] = sum;
      for (int k = 0; k < 6; ++k) val[off_index[6 * q + k]] = -sum[k];
    }
#pragma omp parallel for schedule(static)
    for (int a = 0; a < na; ++a) {
      Matrix6d D = Matrix6d::Zero();
      for (int k = agg_offsets[a]; k < agg_offsets[a + 1]; ++k) D += Hd[agg_members[k]];
      for (int k = agg_pair_offsets[a]; k < agg_pair_offsets[a + 1]; ++k) D.diagonal() += Sab[agg_pairs[k]];
      int m = 0;
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c <= r; ++c) val[diag_index[21 * a + m++]] = D(r, c);
    }
    llt.factorize(Ac);
    coarse_ok = llt.info() == Eigen::Success;
  }

  // z = M^-1 r for the chunk range; returns sum r . z per chunk into partial_b.
  void Precondition() {
    const int chunks = Chunks(n);
    if (coarse_ok) {
#pragma omp parallel for schedule(static)
      for (int a = 0; a < na; ++a) {
        Vector6d sum = Vector6d::Zero();
        for (int k = agg_offsets[a]; k < agg_offsets[a + 1]; ++k) sum += r.segment<6>(6 * agg_members[k]);
        rc.segment<6>(6 * a) = sum;
      }
      uc = llt.solve(rc);
    }
#pragma omp parallel for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      double sz = 0;
      const int end = std::min(n, (ch + 1) * kChunk);
      for (int i = ch * kChunk; i < end; ++i) {
        Vector6d zi = Pinv[i] * r.segment<6>(6 * i);
        if (coarse_ok) zi += uc.segment<6>(6 * agg[i]);
        z.segment<6>(6 * i) = zi;
        sz += r.segment<6>(6 * i).dot(zi);
      }
      partial_b[ch] = sz;
    }
  }

  Vector3d Pivot(const PointCloud& state) const {
    if (opt.pivot == "origin") return Vector3d::Zero();
    Vector3d c = Vector3d::Zero();
    for (const auto& pt : state.points) c += pt.cast<double>();
    return c / static_cast<double>(state.size());
  }

  void CheckInput(const PointCloud& state, const PointCloud& frame) const {
    if (static_cast<int>(state.size()) != n) {
      throw std::invalid_argument("non-rigid ICP: model state has " + std::to_string(state.size()) +
                                  " points, the model has " + std::to_string(n));
    }
    CheckRegistrationCloud(state, "non-rigid ICP model state");
    CheckRegistrationCloud(frame, "non-rigid ICP frame");
  }

  void SetInitial(const std::vector<Vector6d>& initial) {
    if (initial.empty()) {
      std::fill(theta.begin(), theta.end(), Vector6d::Zero());
      return;
    }
    if (static_cast<int>(initial.size()) != n) {
      throw std::invalid_argument("non-rigid ICP: initial parameters for " + std::to_string(initial.size()) +
                                  " points, the model has " + std::to_string(n));
    }
    for (int i = 0; i < n; ++i) {
      if (!initial[i].allFinite()) throw std::invalid_argument("non-rigid ICP: initial parameters are not finite");
      theta[i] = initial[i];
    }
  }

  void ComputeWarp(const PointCloud& state, const Vector3d& c) {
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      const Matrix3d R = EulerToRotation(theta[i][0], theta[i][1], theta[i][2]);
      warped[i] = (R * (state.points[i].cast<double>() - c) + c + theta[i].tail<3>()).cast<float>();
      warped_n[i] = (R * state.normals[i].cast<double>()).cast<float>();
    }
  }

  int UpdateCorrespondences(const PointCloud& state, const PointCloud& frame, const PointKdTree& tree) {
    const float max_d2 = static_cast<float>(opt.max_distance * opt.max_distance);
    const float min_cos = static_cast<float>(std::cos(opt.max_normal_angle_deg * M_PI / 180.0));
    const bool use_color = opt.max_color_difference < 1.8 && HasColors(state) && HasColors(frame);
    const float max_c2 = static_cast<float>(opt.max_color_difference * opt.max_color_difference);
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      int j = tree.Nearest(warped[i], max_d2);
      if (j >= 0 && warped_n[i].dot(frame.normals[j]) < min_cos) j = -1;
      if (j >= 0 && use_color && (state.colors[i] - frame.colors[j]).squaredNorm() > max_c2) j = -1;
      corr[i] = j;
    }
    return static_cast<int>(std::count_if(corr.begin(), corr.end(), [](int j) { return j >= 0; }));
  }

  // Linearizes E at theta: fills Hd, g, Pinv, Jrot, s and returns E(theta).
  //
  // Data residual of point i with frame point y, normal m: r = T_i(x_i) - y, with
  // T_i(x) = R(a,b,g)(x - c) + c + t. Jacobian A = [dR/da q, dR/db q, dR/dg q, I] (q = x_i - c).
  // With M = m m^T + w_point I the data energy is r^T M r, so GN gives the block A^T M A and the
  // gradient half A^T M r.
  // Stiffness on edge e = (i, j) with weight W_e: w_stiff W_e sum_c L(d_c), d = theta_i - theta_j.
  // IRLS replaces L(d_c) by w_c d_c^2 / 2 (same gradient), so the normal equations (halved, like
  // the data part) get s_c = w_stiff W_e w_c / 2 on the diagonal blocks of i and j, -s_c off the
  // diagonal, and s_c d_c in the gradient of i (and -s_c d_c in j's).
  double Assemble(const PointCloud& state, const PointCloud& frame, const Vector3d& c) {
    const double wpt = opt.point_to_point_weight;
    const double lambda = opt.damping;
    const int chunks = Chunks(n);
#pragma omp parallel for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      double e_sum = 0;
      const int end = std::min(n, (ch + 1) * kChunk);
      for (int i = ch * kChunk; i < end; ++i) {
        Matrix6d& H = Hd[i];
        auto gi = g.segment<6>(6 * i);
        const int j = corr[i];
        const EulerRotation er = EulerWithDerivatives(theta[i][0], theta[i][1], theta[i][2]);
        const Vector3d qv = state.points[i].cast<double>() - c;
        Matrix3d& Jr = Jrot[i];
        Jr.col(0) = er.dA * qv;
        Jr.col(1) = er.dB * qv;
        Jr.col(2) = er.dG * qv;
        if (j < 0) {
          H.setZero();
          gi.setZero();
        } else {
          const Vector3d pw = er.R * qv + c + theta[i].tail<3>();
          const Vector3d y = frame.points[j].cast<double>();
          const Vector3d m = frame.normals[j].cast<double>();
          const Vector3d res = pw - y;
          Matrix3d M = m * m.transpose();
          M.diagonal().array() += wpt;
          // B = M A = [M Jr | M]; H = A^T B.
          const Matrix3d MJ = M * Jr;
          H.topLeftCorner<3, 3>() = Jr.transpose() * MJ;
          H.topRightCorner<3, 3>() = MJ.transpose();
          H.bottomLeftCorner<3, 3>() = MJ;
          H.bottomRightCorner<3, 3>() = M;
          const Vector3d Mr = M * res;
          gi.head<3>() = Jr.transpose() * Mr;
          gi.tail<3>() = Mr;
          const double rn = m.dot(res);
          e_sum += rn * rn + wpt * res.squaredNorm();
        }
        H.diagonal().array() += lambda;
      }
      partial_a[ch] = e_sum;
    }
    double energy = 0;
    for (int ch = 0; ch < chunks; ++ch) energy += partial_a[ch];

    // Stiffness weights per edge (and the edge energies, summed per chunk of edges).
    const int E = static_cast<int>(graph.edges());
    const int echunks = Chunks(E);
    if (static_cast<int>(partial_b.size()) < echunks) partial_b.resize(echunks);
    const double delta = opt.huber_delta, ws = opt.stiffness_weight;
#pragma omp parallel for schedule(static)
    for (int ch = 0; ch < echunks; ++ch) {
      double e_sum = 0;
      const int end = std::min(E, (ch + 1) * kChunk);
      for (int e = ch * kChunk; e < end; ++e) {
        const Vector6d d = theta[graph.edge_i[e]] - theta[graph.edge_j[e]];
        const double W = ws * graph.weight[e];
        double L = 0;
        for (int k = 0; k < 6; ++k) {
          L += Huber(d[k], delta);
          s[e][k] = 0.5 * W * HuberWeight(d[k], delta);
        }
        e_sum += W * L;
      }
      partial_b[ch] = e_sum;
    }
    for (int ch = 0; ch < echunks; ++ch) energy += partial_b[ch];

    // Stiffness into each point's gradient and diagonal; block-Jacobi preconditioner.
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      Vector6d diag = Vector6d::Zero();
      Vector6d grad = Vector6d::Zero();
      for (int a = graph.offsets[i]; a < graph.offsets[i + 1]; ++a) {
        const Vector6d& se = s[graph.adjacent_edge[a]];
        diag += se;
        grad += se.cwiseProduct(theta[i] - theta[graph.adjacent[a]]);
      }
      g.segment<6>(6 * i) += grad;
      Matrix6d B = Hd[i];
      B.diagonal() += diag;
      Eigen::LLT<Matrix6d> llt(B);
      if (llt.info() == Eigen::Success) {
        Pinv[i] = llt.solve(Matrix6d::Identity());
      } else {
        Pinv[i] = B.diagonal().cwiseMax(1e-12).cwiseInverse().asDiagonal();
      }
    }
    return energy;
  }

  // q = H v over a chunk of points; returns sum v . q over the chunk.
  double ApplyChunk(const Eigen::VectorXd& v, int begin, int end) {
    double dot = 0;
    for (int i = begin; i < end; ++i) {
      const auto vi = v.segment<6>(6 * i);
      Vector6d out = Hd[i] * vi;
      for (int a = graph.offsets[i]; a < graph.offsets[i + 1]; ++a) {
        out += s[graph.adjacent_edge[a]].cwiseProduct(vi - v.segment<6>(6 * graph.adjacent[a]));
      }
      q.segment<6>(6 * i) = out;
      dot += vi.dot(out);
    }
    return dot;
  }

  // Preconditioned CG on H x = -g from x = 0. Returns iterations; rel = |r| / |g| at exit.
  int ConjugateGradient(double* rel) {
    const int chunks = Chunks(n);
    FactorCoarse();
#pragma omp parallel for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      double sb = 0;
      const int end = std::min(n, (ch + 1) * kChunk);
      for (int i = ch * kChunk; i < end; ++i) {
        x.segment<6>(6 * i).setZero();
        r.segment<6>(6 * i) = -g.segment<6>(6 * i);
        sb += r.segment<6>(6 * i).squaredNorm();
      }
      partial_a[ch] = sb;
    }
    double bb = 0;
    for (int ch = 0; ch < chunks; ++ch) bb += partial_a[ch];
    const double bnorm = std::sqrt(bb);
    if (!(bnorm > 0)) {
      *rel = 0;
      return 0;
    }
    Precondition();
    double rz = 0;
    for (int ch = 0; ch < chunks; ++ch) rz += partial_b[ch];
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) p.segment<6>(6 * i) = z.segment<6>(6 * i);
    const double tol = opt.cg_tolerance * bnorm;
    double rnorm = bnorm;
    int it = 0;
    while (it < opt.max_cg_iterations) {
#pragma omp parallel for schedule(static)
      for (int ch = 0; ch < chunks; ++ch) partial_a[ch] = ApplyChunk(p, ch * kChunk, std::min(n, (ch + 1) * kChunk));
      double pq = 0;
      for (int ch = 0; ch < chunks; ++ch) pq += partial_a[ch];
      if (!(pq > 0)) break;
      const double alpha = rz / pq;
#pragma omp parallel for schedule(static)
      for (int ch = 0; ch < chunks; ++ch) {
        double sr = 0;
        const int end = std::min(n, (ch + 1) * kChunk);
        for (int i = ch * kChunk; i < end; ++i) {
          x.segment<6>(6 * i) += alpha * p.segment<6>(6 * i);
          r.segment<6>(6 * i) -= alpha * q.segment<6>(6 * i);
          sr += r.segment<6>(6 * i).squaredNorm();
        }
        partial_a[ch] = sr;
      }
      double rr = 0;
      for (int ch = 0; ch < chunks; ++ch) rr += partial_a[ch];
      ++it;
      rnorm = std::sqrt(rr);
      if (rnorm <= tol) break;
      Precondition();
      double rz_new = 0;
      for (int ch = 0; ch < chunks; ++ch) rz_new += partial_b[ch];
      const double beta = rz_new / rz;
      rz = rz_new;
#pragma omp parallel for schedule(static)
      for (int i = 0; i < n; ++i) p.segment<6>(6 * i) = z.segment<6>(6 * i) + beta * p.segment<6>(6 * i);
    }
    *rel = rnorm / bnorm;
    return it;
  }

  // theta += x; returns the largest point displacement of the step (linearized).
  double ApplyStep() {
    const int chunks = Chunks(n);
#pragma omp parallel for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      double mx = 0;
      const int end = std::min(n, (ch + 1) * kChunk);
      for (int i = ch * kChunk; i < end; ++i) {
        const Vector6d dx = x.segment<6>(6 * i);
        theta[i] += dx;
        mx = std::max(mx, (Jrot[i] * dx.head<3>() + dx.tail<3>()).norm());
      }
      partial_a[ch] = mx;
    }
    double mx = 0;
    for (int ch = 0; ch < chunks; ++ch) mx = std::max(mx, partial_a[ch]);
    return mx;
  }

  NonRigidIcpResult Run(const PointCloud& state, const PointCloud& frame, const std::vector<int>* fixed_corr,
                        const std::vector<Vector6d>& initial, const NonRigidCallback& callback) {
    Stopwatch total;
    CheckInput(state, frame);
    SetInitial(initial);
    NonRigidIcpResult res;
    const Vector3d c = Pivot(state);
    res.pivot = c;
    std::unique_ptr<PointKdTree> tree;
    if (fixed_corr) {
      if (static_cast<int>(fixed_corr->size()) != n) {
        throw std::invalid_argument("non-rigid ICP: " + std::to_string(fixed_corr->size()) +
                                    " correspondences for " + std::to_string(n) + " points");
      }
      for (int j : *fixed_corr) {
        if (j < -1 || j >= static_cast<int>(frame.size())) {
          throw std::invalid_argument("non-rigid ICP: correspondence index " + std::to_string(j) + " out of range");
        }
      }
      corr = *fixed_corr;
    } else {
      Stopwatch sw;
      tree = std::make_unique<PointKdTree>(frame.points);
      res.seconds_index = sw.seconds();
    }
    int count = static_cast<int>(std::count_if(corr.begin(), corr.end(), [](int j) { return j >= 0; }));
    int step = 0;
    for (int icp = 0; icp < opt.max_icp_iterations && !res.converged; ++icp) {
      if (tree) {
        Stopwatch sw;
        ComputeWarp(state, c);
        count = UpdateCorrespondences(state, frame, *tree);
        res.seconds_correspondences += sw.seconds();
      }
      res.icp_iterations = icp + 1;
      if (count == 0) break;  // nothing to pull on: keep the start
      for (int gn = 0; gn < opt.gauss_newton_iterations; ++gn) {
        NonRigidIteration it;
        it.icp_iteration = icp;
        it.gauss_newton_iteration = step++;
        it.correspondences = count;
        Stopwatch sa;
        it.energy = Assemble(state, frame, c);
        res.seconds_assembly += sa.seconds();
        Stopwatch sc;
        it.cg_iterations = ConjugateGradient(&it.cg_relative_residual);
        res.seconds_cg += sc.seconds();
        it.max_step = ApplyStep();
        res.energy.push_back(it.energy);
        res.iterations.push_back(it);
        res.cg_iterations += it.cg_iterations;
        res.cg_relative_residual = it.cg_relative_residual;
        res.gauss_newton_iterations = step;
        if (callback) callback(it);
        if (!std::isfinite(it.max_step)) {
          throw std::runtime_error("non-rigid ICP: the solver diverged (non-finite step)");
        }
        if (it.max_step < opt.convergence_threshold) {
          res.converged = true;
          break;
        }
      }
    }
    res.correspondences = count;
    ComputeWarp(state, c);
    res.energy.push_back(EnergyOf(state, frame, corr, theta, c));
    res.parameters = theta;
    res.correspondence = corr;
    res.warped_points = warped;
    res.warped_normals = warped_n;
    res.transforms.resize(n);
    for (int i = 0; i < n; ++i) res.transforms[i] = WarpParamsToIsometry(theta[i], c).cast<float>();
    res.seconds_total = total.seconds();
    return res;
  }

  double EnergyOf(const PointCloud& state, const PointCloud& frame, const std::vector<int>& cr,
                  const std::vector<Vector6d>& th, const Vector3d& c) const {
    const double wpt = opt.point_to_point_weight;
    const int chunks = Chunks(n);
    std::vector<double> pa(chunks, 0.0);
#pragma omp parallel for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      double e_sum = 0;
      const int end = std::min(n, (ch + 1) * kChunk);
      for (int i = ch * kChunk; i < end; ++i) {
        const int j = cr[i];
        if (j < 0) continue;
        const Matrix3d R = EulerToRotation(th[i][0], th[i][1], th[i][2]);
        const Vector3d res = R * (state.points[i].cast<double>() - c) + c + th[i].tail<3>() - frame.points[j].cast<double>();
        const double rn = frame.normals[j].cast<double>().dot(res);
        e_sum += rn * rn + wpt * res.squaredNorm();
      }
      pa[ch] = e_sum;
    }
    double energy = 0;
    for (double v : pa) energy += v;
    const int E = static_cast<int>(graph.edges());
    const int echunks = Chunks(E);
    std::vector<double> pb(echunks, 0.0);
#pragma omp parallel for schedule(static)
    for (int ch = 0; ch < echunks; ++ch) {
      double e_sum = 0;
      const int end = std::min(E, (ch + 1) * kChunk);
      for (int e = ch * kChunk; e < end; ++e) {
        const Vector6d d = th[graph.edge_i[e]] - th[graph.edge_j[e]];
        double L = 0;
        for (int k = 0; k < 6; ++k) L += Huber(d[k], opt.huber_delta);
        e_sum += opt.stiffness_weight * graph.weight[e] * L;
      }
      pb[ch] = e_sum;
    }
    for (double v : pb) energy += v;
    return energy;
  }
};

NonRigidIcp::NonRigidIcp(const PointCloud& model, const NonRigidIcpOptions& options)
    : impl_(std::make_unique<Impl>(model, options)) {}
NonRigidIcp::~NonRigidIcp() = default;

const NonRigidIcpOptions& NonRigidIcp::options() const { return impl_->opt; }
const StiffnessGraph& NonRigidIcp::graph() const { return impl_->graph; }
Eigen::Vector3d NonRigidIcp::PivotOf(const PointCloud& state) const { return impl_->Pivot(state); }

NonRigidIcpResult NonRigidIcp::Register(const PointCloud& state, const PointCloud& frame,
                                        const std::vector<Vector6d>& initial, const NonRigidCallback& callback) {
  return impl_->Run(state, frame, nullptr, initial, callback);
}

NonRigidIcpResult NonRigidIcp::Solve(const PointCloud& state, const PointCloud& frame,
                                     const std::vector<int>& correspondence, const std::vector<Vector6d>& initial,
                                     const NonRigidCallback& callback) {
  return impl_->Run(state, frame, &correspondence, initial, callback);
}

double NonRigidIcp::Energy(const PointCloud& state, const PointCloud& frame, const std::vector<int>& correspondence,
                           const std::vector<Vector6d>& parameters, const Eigen::Vector3d& pivot) const {
  impl_->CheckInput(state, frame);
  if (static_cast<int>(correspondence.size()) != impl_->n || static_cast<int>(parameters.size()) != impl_->n) {
    throw std::invalid_argument("non-rigid ICP energy: correspondences / parameters do not match the model size");
  }
  for (int j : correspondence) {
    if (j < -1 || j >= static_cast<int>(frame.size())) {
      throw std::invalid_argument("non-rigid ICP energy: correspondence index " + std::to_string(j) + " out of range");
    }
  }
  return impl_->EnergyOf(state, frame, correspondence, parameters, pivot);
}

NonRigidIcpResult RegisterNonRigid(const PointCloud& model, const PointCloud& frame, const NonRigidIcpOptions& options,
                                   const NonRigidCallback& callback) {
  NonRigidIcp icp(model, options);
  return icp.Register(model, frame, {}, callback);
}

}  // namespace cmx
