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

constexpr int kMaxCandidates = 32;  // bound of correspondence_candidates (stack buffers)

void NonRigidIcpOptions::Check() const {
  CheckRange("nonrigid.point_to_point_weight", point_to_point_weight, 0.0, 1e6);
  CheckRange("nonrigid.stiffness_weight", stiffness_weight, 0.0, 1e6);
  CheckPositiveUpTo("nonrigid.huber_delta", huber_delta, 1.0);
  CheckRange("nonrigid.neighbours", neighbours, 1, 64);
  CheckPositiveUpTo("nonrigid.sigma_reg", sigma_reg, 1.0);
  CheckPositiveUpTo("nonrigid.neighbour_radius", neighbour_radius, 0.5);
  CheckRange("nonrigid.concave_crease_deg", concave_crease_deg, 0.0, 180.0);
  CheckRange("nonrigid.tear_distance", tear_distance, 0.0, 1.0);
  CheckRange("nonrigid.rigid_start_proximity", rigid_start_proximity, 1e-4, 1.0);
  CheckRange("nonrigid.rigid_start_min_points", rigid_start_min_points, 3, 100000000);
  CheckRange("nonrigid.rigid_start_iterations", rigid_start_iterations, 1, 1000);
  CheckRange("nonrigid.rigid_start_gain", rigid_start_gain, 0.0, 1.0);
  CheckRange("nonrigid.rigid_start_clearance", rigid_start_clearance, 0.0, 10.0);
  CheckPositiveUpTo("nonrigid.max_distance", max_distance, 1.0);
  CheckRange("nonrigid.correspondence_candidates", correspondence_candidates, 1, kMaxCandidates);
  CheckRange("nonrigid.occlusion_margin", occlusion_margin, 0.0, 10.0);
  CheckRange("nonrigid.projective_search_radius", projective_search_radius, 0, 64);
  CheckRange("nonrigid.max_normal_angle_deg", max_normal_angle_deg, 0.0, 180.0);
  CheckRange("nonrigid.max_color_difference", max_color_difference, 0.0, 2.0);
  if (max_intensity_ratio != 0) CheckRange("nonrigid.max_intensity_ratio", max_intensity_ratio, 1.0, 1e3);
  if (color_space != "rgb" && color_space != "chromaticity")
    throw std::invalid_argument("nonrigid.color_space must be rgb or chromaticity, got '" + color_space + "'");
  CheckRange("nonrigid.max_icp_iterations", max_icp_iterations, 1, 1000);
  CheckRange("nonrigid.gauss_newton_iterations", gauss_newton_iterations, 1, 100);
  CheckRange("nonrigid.max_cg_iterations", max_cg_iterations, 1, 100000);
  CheckRange("nonrigid.cg_tolerance", cg_tolerance, 1e-12, 1.0);
  CheckRange("nonrigid.convergence_threshold", convergence_threshold, 0.0, 1.0);
  CheckRange("nonrigid.convergence_energy_ratio", convergence_energy_ratio, 0.0, 1.0);
  CheckRange("nonrigid.max_step_rotation_deg", max_step_rotation_deg, 0.0, 180.0);
  CheckRange("nonrigid.catch_up_icp_iterations", catch_up_icp_iterations, 0, 1000);
  CheckPositiveUpTo("nonrigid.catch_up_step", catch_up_step, 1.0);
  CheckRange("nonrigid.catch_up_fraction", catch_up_fraction, 0.0, 1.0);
  CheckRange("nonrigid.damping", damping, 0.0, 1e6);
  CheckRange("nonrigid.lm_lambda", lm_lambda, 0.0, 1e6);
  CheckRange("nonrigid.coarse_cluster_size", coarse_cluster_size, 0, 1000000);
}

namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6f = Eigen::Matrix<float, 6, 1>;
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

// Inverse of a symmetric positive definite 6x6 matrix by Cholesky, in plain loops: Eigen's
// LLT::solve(Identity) goes through its general matrix kernels, which cost more than the whole
// Gauss-Newton block at this size (once per point per step). False when A is not definite.
bool InverseSpd6(const Matrix6d& A, Matrix6d* inv) {
  double L[6][6] = {};
  for (int j = 0; j < 6; ++j) {
    double d = A(j, j);
    for (int k = 0; k < j; ++k) d -= L[j][k] * L[j][k];
    if (!(d > 0)) return false;
    L[j][j] = std::sqrt(d);
    for (int i = j + 1; i < 6; ++i) {
      double v = A(i, j);
      for (int k = 0; k < j; ++k) v -= L[i][k] * L[j][k];
      L[i][j] = v / L[j][j];
    }
  }
  double Li[6][6] = {};  // L^-1, lower triangular
  for (int j = 0; j < 6; ++j) {
    Li[j][j] = 1.0 / L[j][j];
    for (int i = j + 1; i < 6; ++i) {
      double v = 0;
      for (int k = j; k < i; ++k) v -= L[i][k] * Li[k][j];
      Li[i][j] = v / L[i][i];
    }
  }
  for (int i = 0; i < 6; ++i)  // A^-1 = L^-T L^-1
    for (int j = 0; j <= i; ++j) {
      double v = 0;
      for (int k = i; k < 6; ++k) v += Li[k][i] * Li[k][j];
      (*inv)(i, j) = (*inv)(j, i) = v;
    }
  return true;
}

bool HasColors(const PointCloud& c) { return !c.colors.empty() && c.colors.size() == c.points.size(); }

}  // namespace

Eigen::Vector3f Chromaticity(const Eigen::Vector3f& rgb) {
  const float sum = rgb.sum();
  return sum > 0.05f ? Eigen::Vector3f(rgb / sum) : Eigen::Vector3f::Constant(1.f / 3.f);
}

Eigen::Matrix3d EulerToRotation(double alpha, double beta, double gamma) {
  return (Eigen::AngleAxisd(gamma, Vector3d::UnitZ()) * Eigen::AngleAxisd(beta, Vector3d::UnitY()) *
          Eigen::AngleAxisd(alpha, Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Isometry3d WarpParamsToIsometry(const Vector6d& params, const Eigen::Vector3d& x) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const Matrix3d R = EulerToRotation(params[0], params[1], params[2]);
  T.linear() = R;
  T.translation() = x + params.tail<3>() - R * x;
  return T;
}

Vector6d IsometryToWarpParams(const Eigen::Isometry3d& T, const Eigen::Vector3d& x) {
  const Matrix3d R = T.linear();
  // R = Rz(g) Ry(b) Rx(a): R(2,0) = -sin b, R(2,1) = cos b sin a, R(2,2) = cos b cos a,
  // R(1,0) = sin g cos b, R(0,0) = cos g cos b.
  Vector6d p;
  p[1] = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
  p[0] = std::atan2(R(2, 1), R(2, 2));
  p[2] = std::atan2(R(1, 0), R(0, 0));
  p.tail<3>() = T.translation() - x + R * x;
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
  // In one parallel pass over fixed chunks (a frame has up to 307k points, checked every frame):
  // the first bad point of each chunk and its sums of d and d d^T, d = p - p_0 (about a point
  // of the cloud, so that the covariance S/n - m m^T loses nothing to cancellation in double),
  // then the chunks' results in chunk order.
  constexpr int kCheckChunk = 4096;
  const int chunks = static_cast<int>((n + kCheckChunk - 1) / kCheckChunk);
  std::vector<long long> bad(chunks, -1);
  std::vector<char> bad_normal(chunks, 0);
  std::vector<Eigen::Vector3d> sums(chunks, Eigen::Vector3d::Zero());
  std::vector<Eigen::Matrix3d> outer(chunks, Eigen::Matrix3d::Zero());
  const Eigen::Vector3d p0 = cloud.points[0].cast<double>();
#pragma omp parallel for schedule(static)
  for (int ch = 0; ch < chunks; ++ch) {
    const size_t end = std::min(n, static_cast<size_t>(ch + 1) * kCheckChunk);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    Eigen::Matrix3d out = Eigen::Matrix3d::Zero();
    for (size_t i = static_cast<size_t>(ch) * kCheckChunk; i < end; ++i) {
      const bool finite = cloud.points[i].allFinite() && cloud.normals[i].allFinite();
      if (!finite || !(cloud.normals[i].squaredNorm() > 0.25f)) {
        bad[ch] = static_cast<long long>(i);
        bad_normal[ch] = finite;
        break;
      }
      const Eigen::Vector3d d = cloud.points[i].cast<double>() - p0;
      sum += d;
      out.noalias() += d * d.transpose();
    }
    sums[ch] = sum;
    outer[ch] = out;
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int ch = 0; ch < chunks; ++ch) {
    if (bad[ch] >= 0) {
      throw std::invalid_argument(std::string(what) + (bad_normal[ch] ? ": normal " : ": point ") +
                                  std::to_string(bad[ch]) + (bad_normal[ch] ? " is not a unit vector" : " is not finite"));
    }
    mean += sums[ch];
    cov += outer[ch];
  }
  mean /= static_cast<double>(n);
  cov = cov / static_cast<double>(n) - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d ev = es.eigenvalues();  // ascending
  // Spread across the line below ~1 um (or 1e-6 of the extent): the points are collinear and
  // a warp field (or even a rigid pose) is not determined.
  if (!(ev[1] > 1e-12 && ev[1] > 1e-12 * ev[2])) {
    throw std::invalid_argument(std::string(what) + ": all points are collinear (or coincide); cannot register");
  }
}

StiffnessGraph BuildStiffnessGraph(const std::vector<Eigen::Vector3f>& points, const NonRigidIcpOptions& options,
                                   const std::vector<Eigen::Vector3f>* normals) {
  options.Check();
  if (normals && normals->size() != points.size()) {
    throw std::invalid_argument("stiffness graph: " + std::to_string(normals->size()) + " normals for " +
                                std::to_string(points.size()) + " points");
  }
  const bool cut_creases = normals && options.concave_crease_deg > 0;
  const float cos_crease = static_cast<float>(std::cos(options.concave_crease_deg * M_PI / 180.0));
  // Concave: the normals converge along the edge. Needs consistently oriented normals.
  auto across_concave_crease = [&](int i, int j) {
    const Eigen::Vector3f& ni = (*normals)[i];
    const Eigen::Vector3f& nj = (*normals)[j];
    return ni.dot(nj) < cos_crease && (nj - ni).dot(points[j] - points[i]) < 0;
  };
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
        if (d2[m] > r2 || (cut_creases && across_concave_crease(i, j))) continue;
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
  int E = 0;

  // Buffers, sized once in the constructor (no allocation per iteration or per frame).
  std::vector<Vector6d> theta;    // current parameters (angles, displacement) about the state points
  std::vector<EulerRotation> rot;  // R and its derivatives at theta, per point
  std::vector<Matrix3d> M;        // data block m m^T + w_point I (zero without a pair)
  std::vector<Matrix6d> Pinv;     // block-Jacobi preconditioner: inverse of the diagonal block
  double diag_damping = 0;        // added to every diagonal entry: damping + LM lambda
  std::vector<Vector6d> theta_saved;
  std::vector<Matrix3d> Rbuf;     // rotations for energy evaluation
  bool rbuf_at_theta = false;     // Rbuf holds theta's rotations (the warp reuses them)
  double lm = 0;                  // current Levenberg-Marquardt factor
  std::vector<Vector6d> s;        // per edge: IRLS stiffness weight of each component
  std::vector<Vector6d> sd;       // per edge: s (.) residual
  std::vector<Vector3d> h;        // per edge: (x_j - x_i) / 2 in the current state
  // Matrix-free product, edge by edge: each edge's weights and half vector in float (so the CG
  // streams through them), its weighted linearized residual change S_e w_e per product, and per
  // adjacency entry (CSR order) the edge index, negated (~e) where the point is the edge's j.
  struct EdgeEntry {
    float s[6];
    float h[3];
  };
  std::vector<EdgeEntry> edge_coef;
  struct EdgeProduct {
    float sr[3];   // S_rot w_rot
    float st[3];   // S_t w_t
    float hst[3];  // h x S_t w_t
  };
  std::vector<EdgeProduct> edge_prod;
  std::vector<int> adj_edge;
  Eigen::VectorXd g, x, r, z, p, q;  // 6n each
  Eigen::VectorXf pf;                // p in float, for the edge pass
  std::vector<double> partial_a, partial_b, partial_c;
  std::vector<int> partial_count;
  std::vector<int> corr;
  std::vector<Vector3f> warped, warped_n;

  // Coarse level of the preconditioner: aggregates of graph-connected points, each moved by
  // one rigid increment (prolongation P_i u = (u_rot, u_t + u_rot x (x_i - c_a))), which the
  // stiffness term does not penalize inside an aggregate. A_c = P^T H P is solved exactly
  // (sparse Cholesky, pattern analysed once). The low-frequency modes of the stiff graph,
  // which block-Jacobi CG needs hundreds of iterations for, live in this space.
  int na = 0;
  std::vector<int> agg, agg_offsets, agg_members;
  std::vector<int> cpair_a, cpair_b, cpair_offsets, cpair_edges;
  std::vector<int> agg_pair_offsets, agg_pairs;
  std::vector<Vector3d> agg_centre;
  std::vector<Vector3d> lever;     // per point: x_i - c_a, the arm of its aggregate's rotation
  Eigen::SparseMatrix<double> Ac;  // lower triangle
  std::vector<int> diag_index;     // 21 per aggregate (r >= c)
  std::vector<int> off_index;      // 36 per coarse pair: block (b, a), b > a
  std::vector<Matrix6d> pair_aa, pair_bb, pair_ba;
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>, Eigen::Lower> llt;
  Eigen::VectorXd rc, uc;
  bool coarse_ok = false;
  bool coarse_cut = false;    // aggregates were cut along the warm start's discontinuities
  std::vector<char> cut;      // per edge
  std::vector<char> torn_edges;       // per edge, set by TearEdges (empty: none torn)
  std::vector<double> weight_untorn;  // the graph's weights before any TearEdges
  // Visibility test and projective search: the frame's depth and point index on a grid of
  // pixel_stride cells (0 and -1 = no point there).
  bool has_camera = false;
  Camera camera;
  int cell = 1, grid_w = 0, grid_h = 0;
  std::vector<float> grid_z;
  std::vector<int> grid_index;
  // Chromaticities of the current frame and state (color_space = chromaticity), set by Run().
  std::vector<Eigen::Vector3f> frame_chroma, state_chroma;

  explicit Impl(const PointCloud& model, const NonRigidIcpOptions& o) : opt(o) {
    opt.Check();
    CheckRegistrationCloud(model, "non-rigid ICP model");
    n = static_cast<int>(model.size());
    graph = BuildStiffnessGraph(model.points, opt, &model.normals);
    E = static_cast<int>(graph.edges());
    theta.assign(n, Vector6d::Zero());
    rot.resize(n);
    M.resize(n);
    Pinv.resize(n);
    theta_saved.resize(n);
    Rbuf.resize(n);
    s.resize(E);
    sd.resize(E);
    h.resize(E);
    edge_coef.resize(E);
    edge_prod.resize(E);
    adj_edge.resize(graph.adjacent.size());
    for (int k = 0; k < n; ++k)
      for (int a = graph.offsets[k]; a < graph.offsets[k + 1]; ++a) {
        const int e = graph.adjacent_edge[a];
        adj_edge[a] = graph.edge_i[e] == k ? e : ~e;
      }
    for (Eigen::VectorXd* v : {&g, &x, &r, &z, &p, &q}) v->setZero(6 * static_cast<Eigen::Index>(n));
    pf.setZero(6 * static_cast<Eigen::Index>(n));
    partial_a.resize(std::max(Chunks(n), Chunks(E)));
    partial_b.resize(partial_a.size());
    partial_c.resize(partial_a.size());
    partial_count.resize(partial_a.size());
    corr.assign(n, -1);
    warped.resize(n);
    warped_n.resize(n);
    BuildCoarse();
  }

  // Aggregates grow only through edges not marked in `cut` (null: none cut).
  void BuildCoarse(const std::vector<char>* cut = nullptr) {
    const int target = opt.coarse_cluster_size;
    na = 0;
    coarse_cut = cut != nullptr && cut != &torn_edges;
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
          if (agg[j] < 0 && !(cut && (*cut)[graph.adjacent_edge[a]])) {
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
        if (cut && (*cut)[graph.adjacent_edge[k]]) continue;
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
    // Coarse pairs: aggregates joined by at least one fine edge, with their fine edges, in
    // order of (lower aggregate, higher aggregate, edge): each edge bucketed by its lower
    // aggregate in edge order, then each bucket sorted by the higher one.
    std::vector<int> bucket_offsets(na + 1, 0);
    for (int e = 0; e < E; ++e) {
      const int a = agg[graph.edge_i[e]], b = agg[graph.edge_j[e]];
      if (a != b) ++bucket_offsets[std::min(a, b) + 1];
    }
    for (int a = 0; a < na; ++a) bucket_offsets[a + 1] += bucket_offsets[a];
    std::vector<std::pair<int, int>> bucketed(bucket_offsets[na]);  // (higher aggregate, edge)
    {
      std::vector<int> fill(bucket_offsets.begin(), bucket_offsets.end() - 1);
      for (int e = 0; e < E; ++e) {
        const int a = agg[graph.edge_i[e]], b = agg[graph.edge_j[e]];
        if (a != b) bucketed[fill[std::min(a, b)]++] = {std::max(a, b), e};
      }
    }
    cpair_a.clear();
    cpair_b.clear();
    cpair_offsets.assign(1, 0);
    cpair_edges.clear();
    std::vector<int> pairs_below(na + 1, 0);  // pairs [pairs_below[a], pairs_below[a + 1]) have lower aggregate a
    for (int a = 0; a < na; ++a) {
      pairs_below[a] = static_cast<int>(cpair_a.size());
      const auto begin = bucketed.begin() + bucket_offsets[a], end = bucketed.begin() + bucket_offsets[a + 1];
      std::sort(begin, end);
      for (auto it = begin; it != end; ++it) {
        if (it == begin || it->first != (it - 1)->first) {
          if (!cpair_edges.empty()) cpair_offsets.push_back(static_cast<int>(cpair_edges.size()));
          cpair_a.push_back(a);
          cpair_b.push_back(it->first);
        }
        cpair_edges.push_back(it->second);
      }
    }
    if (!cpair_edges.empty()) cpair_offsets.push_back(static_cast<int>(cpair_edges.size()));
    const int np = static_cast<int>(cpair_a.size());
    pairs_below[na] = np;
    agg_pair_offsets.assign(na + 1, 0);
    for (int k = 0; k < np; ++k) {
      ++agg_pair_offsets[cpair_a[k] + 1];
      ++agg_pair_offsets[cpair_b[k] + 1];
    }
    for (int a = 0; a < na; ++a) agg_pair_offsets[a + 1] += agg_pair_offsets[a];
    agg_pairs.resize(agg_pair_offsets[na]);
    {
      std::vector<int> fill(agg_pair_offsets.begin(), agg_pair_offsets.end() - 1);
      for (int k = 0; k < np; ++k) {
        agg_pairs[fill[cpair_a[k]]++] = k;
        agg_pairs[fill[cpair_b[k]]++] = k;
      }
    }
    // Sparsity pattern (lower triangle), built column by column: column 6a+c holds rows
    // 6a+c..6a+5 of the diagonal block, then the 6 rows of each pair (b, a), b ascending.
    Ac.resize(6 * na, 6 * na);
    Ac.resizeNonZeros(21 * na + 36 * np);
    int* outer = Ac.outerIndexPtr();
    int* inner = Ac.innerIndexPtr();
    double* value = Ac.valuePtr();
    diag_index.resize(static_cast<size_t>(na) * 21);
    off_index.resize(static_cast<size_t>(np) * 36);
    int nz = 0;
    for (int a = 0; a < na; ++a)
      for (int c = 0; c < 6; ++c) {
        const int col = 6 * a + c;
        outer[col] = nz;
        for (int rr = c; rr < 6; ++rr) {
          diag_index[21 * a + rr * (rr + 1) / 2 + c] = nz;  // (rr, c) in row-major lower order
          inner[nz] = 6 * a + rr;
          value[nz++] = 1.0;
        }
        for (int k = pairs_below[a]; k < pairs_below[a + 1]; ++k)
          for (int rr = 0; rr < 6; ++rr) {
            off_index[36 * k + 6 * rr + c] = nz;
            inner[nz] = 6 * cpair_b[k] + rr;
            value[nz++] = 0.0;
          }
      }
    outer[6 * na] = nz;
    pair_aa.resize(np);
    pair_bb.resize(np);
    pair_ba.resize(np);
    agg_centre.resize(na);
    lever.resize(n);
    llt.analyzePattern(Ac);
    rc.setZero(6 * na);
    uc.setZero(6 * na);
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
    rbuf_at_theta = false;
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

  // Per-state geometry: half edge vectors.
  void PrepareState(const PointCloud& state) {
#pragma omp parallel for schedule(static)
    for (int e = 0; e < E; ++e) {
      h[e] = 0.5 * (state.points[graph.edge_j[e]] - state.points[graph.edge_i[e]]).cast<double>();
    }
  }

  // Centres of the current aggregates in the state (the pivots of their rigid increments):
  // after any BuildCoarse, since the aggregates may have changed.
  void CentreAggregates(const PointCloud& state) {
#pragma omp parallel for schedule(static)
    for (int a = 0; a < na; ++a) {
      Vector3d c = Vector3d::Zero();
      for (int k = agg_offsets[a]; k < agg_offsets[a + 1]; ++k) c += state.points[agg_members[k]].cast<double>();
      agg_centre[a] = c / static_cast<double>(agg_offsets[a + 1] - agg_offsets[a]);
      for (int k = agg_offsets[a]; k < agg_offsets[a + 1]; ++k) {
        const int i = agg_members[k];
        lever[i] = state.points[i].cast<double>() - agg_centre[a];
      }
    }
  }

  void ComputeWarp(const PointCloud& state) {
    const bool reuse = rbuf_at_theta;
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      if (!reuse) Rbuf[i] = EulerToRotation(theta[i][0], theta[i][1], theta[i][2]);
      const Matrix3d& R = Rbuf[i];
      warped[i] = (state.points[i].cast<double>() + theta[i].tail<3>()).cast<float>();
      warped_n[i] = (R * state.normals[i].cast<double>()).cast<float>();
    }
    rbuf_at_theta = true;
  }

  static void ToChromaticity(const std::vector<Eigen::Vector3f>& rgb, std::vector<Eigen::Vector3f>* out) {
    out->resize(rgb.size());
    const long long count = static_cast<long long>(rgb.size());
#pragma omp parallel for schedule(static)
    for (long long k = 0; k < count; ++k) (*out)[k] = Chromaticity(rgb[k]);
  }

  // Frame depth and point per grid cell (the nearest, the first of equals, where several share
  // one), for the visibility test and the projective search. Each thread fills its own band of
  // grid rows, in point order: the same cells as one pass, without atomics.
  void BuildFrameGrid(const PointCloud& frame) {
    grid_w = (camera.width + cell - 1) / cell;
    grid_h = (camera.height + cell - 1) / cell;
    grid_z.assign(static_cast<size_t>(grid_w) * grid_h, 0.f);
    grid_index.assign(grid_z.size(), -1);
    if (frame.pixels.size() != frame.size()) return;  // no pixels: every point counts as visible
    const size_t count = frame.size();
#pragma omp parallel
    {
      const int t = omp_get_thread_num(), threads = omp_get_num_threads();
      const int v_begin = static_cast<int>(static_cast<long long>(grid_h) * t / threads);
      const int v_end = static_cast<int>(static_cast<long long>(grid_h) * (t + 1) / threads);
      for (size_t k = 0; k < count; ++k) {
        const int gv = frame.pixels[k].y() / cell;
        if (gv < v_begin || gv >= v_end) continue;
        const int gu = frame.pixels[k].x() / cell;
        if (gu < 0 || gu >= grid_w) continue;
        const size_t c = static_cast<size_t>(gv) * grid_w + gu;
        if (grid_z[c] == 0.f || frame.points[k].z() < grid_z[c]) {
          grid_z[c] = frame.points[k].z();
          grid_index[c] = static_cast<int>(k);
        }
      }
    }
  }

  // Grid cell of a point's projection; false outside the image (or behind the camera).
  bool CellOf(const Eigen::Vector3f& p, int* gu, int* gv) const {
    if (p.z() <= 0.f) return false;
    const Eigen::Vector2f uv = camera.Project(p);
    if (!camera.InImage(uv.x(), uv.y())) return false;
    *gu = static_cast<int>(uv.x() + 0.5f) / cell;
    *gv = static_cast<int>(uv.y() + 0.5f) / cell;
    return *gu < grid_w && *gv < grid_h;
  }

  // False when the point is outside the image or behind a frame surface by more than the margin.
  bool Visible(const Eigen::Vector3f& p) const {
    int gu, gv;
    if (!CellOf(p, &gu, &gv)) return false;
    const float z = grid_z[static_cast<size_t>(gv) * grid_w + gu];
    return z == 0.f || z >= p.z() - static_cast<float>(opt.occlusion_margin);  // no depth there: unknown, keep
  }

  // Pairs for the warped model: through the kd-tree, or (tree null) by projective search.
  int UpdateCorrespondences(const PointCloud& state, const PointCloud& frame, const PointKdTree* tree) {
    const bool visibility = has_camera && opt.occlusion_margin > 0;
    const float max_d2 = static_cast<float>(opt.max_distance * opt.max_distance);
    const float min_cos = static_cast<float>(std::cos(opt.max_normal_angle_deg * M_PI / 180.0));
    const bool use_color = opt.max_color_difference < 1.8 && HasColors(state) && HasColors(frame);
    const bool chroma = opt.color_space == "chromaticity";  // then Run() filled the *_chroma arrays
    const std::vector<Eigen::Vector3f>& ca = chroma ? state_chroma : state.colors;
    const std::vector<Eigen::Vector3f>& cb = chroma ? frame_chroma : frame.colors;
    const float max_c2 = static_cast<float>(opt.max_color_difference * opt.max_color_difference);
    const bool use_intensity = opt.max_intensity_ratio > 0 && HasColors(state) && HasColors(frame);
    const float ratio = static_cast<float>(opt.max_intensity_ratio);
    // Brightness within the ratio; near black (sum < 0.05) the ratio means nothing: accepted.
    auto similar_brightness = [&](int i, int j) {
      const float a = state.colors[i].sum(), b = frame.colors[j].sum();
      if (a < 0.05f || b < 0.05f) return true;
      return a <= ratio * b && b <= ratio * a;
    };
    const int k_max = opt.correspondence_candidates;
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      if (visibility && !Visible(warped[i])) {
        corr[i] = -1;
        continue;
      }
      auto compatible = [&](int j) {
        return warped_n[i].dot(frame.normals[j]) >= min_cos &&
               (!use_color || (ca[i] - cb[j]).squaredNorm() <= max_c2) && (!use_intensity || similar_brightness(i, j));
      };
      if (!tree) {
        // The closest compatible frame point among the cells around the projection.
        int gu, gv;
        int best = -1;
        if (CellOf(warped[i], &gu, &gv)) {
          float best_d2 = max_d2;
          const int r = opt.projective_search_radius;
          for (int v = std::max(0, gv - r); v <= std::min(grid_h - 1, gv + r); ++v)
            for (int u = std::max(0, gu - r); u <= std::min(grid_w - 1, gu + r); ++u) {
              const int j = grid_index[static_cast<size_t>(v) * grid_w + u];
              if (j < 0) continue;
              const float d2 = (warped[i] - frame.points[j]).squaredNorm();
              if (d2 < best_d2 && compatible(j)) {
                best_d2 = d2;
                best = j;
              }
            }
        }
        corr[i] = best;
        continue;
      }
      // The nearest first: it is compatible for most points, and then it is the answer. The
      // previous pair bounds its distance (points move little between ICP iterations), which
      // prunes the search; the bound is an upper one, so the answer is the same.
      float bound = max_d2;
      if (corr[i] >= 0) bound = std::min(bound, (warped[i] - frame.points[corr[i]]).squaredNorm() * 1.0001f + 1e-12f);
      int j = tree->Nearest(warped[i], bound);
      const bool look_further = j >= 0 && !compatible(j) && k_max > 1;  // none within reach: none further
      if (j >= 0 && !compatible(j)) j = -1;
      if (look_further) {
        int idx[kMaxCandidates];
        float d2[kMaxCandidates];
        const int found = tree->Knn(warped[i], k_max, idx, d2);
        for (int c = 0; c < found && d2[c] < max_d2; ++c) {
          if (compatible(idx[c])) {
            j = idx[c];
            break;
          }
        }
      }
      corr[i] = j;
    }
    return static_cast<int>(std::count_if(corr.begin(), corr.end(), [](int j) { return j >= 0; }));
  }

  // Stiffness residual of edge e at theta: (angles_i - angles_j, d_i - d_j + (R_i + R_j - 2I) h).
  Vector6d EdgeResidual(int e, const std::vector<Vector6d>& th, const Matrix3d& Ri, const Matrix3d& Rj) const {
    const int i = graph.edge_i[e], j = graph.edge_j[e];
    Vector6d d;
    d.head<3>() = th[i].head<3>() - th[j].head<3>();
    d.tail<3>() = th[i].tail<3>() - th[j].tail<3>() + (Ri + Rj - 2.0 * Matrix3d::Identity()) * h[e];
    return d;
  }

  // Linearizes E at theta: fills M, g, Pinv, s, sd and returns E(theta).
  //
  // Data pair (i, y, normal m): r = x_i + d_i - y, energy r^T (m m^T + w_point I) r; only d_i
  // enters, so the block is M_i on the displacement part and the gradient half is M_i r.
  // Edge e = (i, j), residual D (above), energy w_stiff W_e sum_c L(D_c). IRLS replaces L(D_c) by
  // w_c D_c^2 / 2 (same gradient), giving per component s_c = w_stiff W_e w_c / 2 in the halved
  // normal equations. Jacobians: dD/dtheta_i = [[I, 0], [G_i, I]], dD/dtheta_j = [[-I, 0], [G_j, -I]]
  // with G_k = [dR_k/dalpha h, dR_k/dbeta h, dR_k/dgamma h]. The gradient uses these exactly; the
  // Gauss-Newton matrix uses G_k at zero angles, G0 v = v x h (per-frame angles are small, and
  // the matrix stays SPD and cheap to apply: only s and h per edge).
  double Assemble(const PointCloud& state, const PointCloud& frame) {
    const double wpt = opt.point_to_point_weight;
    const int chunks = Chunks(n), echunks = Chunks(E);
    const double delta = opt.huber_delta, ws = opt.stiffness_weight;
    diag_damping = opt.damping + lm;
    // One parallel region, three passes (points, edges, points again); the energy's chunk sums
    // (data into partial_a, stiffness into partial_b) are added after it, in chunk order.
#pragma omp parallel
    {
#pragma omp for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      double e_sum = 0;
      const int end = std::min(n, (ch + 1) * kChunk);
      for (int i = ch * kChunk; i < end; ++i) {
        rot[i] = EulerWithDerivatives(theta[i][0], theta[i][1], theta[i][2]);
        auto gi = g.segment<6>(6 * i);
        gi.setZero();
        const int j = corr[i];
        if (j < 0) {
          M[i].setZero();
          continue;
        }
        const Vector3d res = state.points[i].cast<double>() + theta[i].tail<3>() - frame.points[j].cast<double>();
        const Vector3d m = frame.normals[j].cast<double>();
        Matrix3d Mi = m * m.transpose();
        Mi.diagonal().array() += wpt;
        M[i] = Mi;
        gi.tail<3>() = Mi * res;
        const double rn = m.dot(res);
        e_sum += rn * rn + wpt * res.squaredNorm();
      }
      partial_a[ch] = e_sum;
    }

#pragma omp for schedule(static)
    for (int ch = 0; ch < echunks; ++ch) {
      double e_sum = 0;
      const int end = std::min(E, (ch + 1) * kChunk);
      for (int e = ch * kChunk; e < end; ++e) {
        const Vector6d d = EdgeResidual(e, theta, rot[graph.edge_i[e]].R, rot[graph.edge_j[e]].R);
        const double W = ws * graph.weight[e];
        double L = 0;
        for (int k = 0; k < 6; ++k) {
          L += Huber(d[k], delta);
          s[e][k] = 0.5 * W * HuberWeight(d[k], delta);
        }
        sd[e] = s[e].cwiseProduct(d);
        EdgeEntry& ec = edge_coef[e];
        for (int k = 0; k < 6; ++k) ec.s[k] = static_cast<float>(s[e][k]);
        for (int k = 0; k < 3; ++k) ec.h[k] = static_cast<float>(h[e][k]);
        e_sum += W * L;
      }
      partial_b[ch] = e_sum;
    }

    // Stiffness into each point's gradient and diagonal block; block-Jacobi preconditioner.
#pragma omp for schedule(static)
    for (int k = 0; k < n; ++k) {
      Vector6d grad = Vector6d::Zero();
      const EulerRotation& er = rot[k];
      // Exact gradient: J_k^T S D = (sg sd_rot + G_k^T sd_t, sg sd_t), where
      // (G_k^T sd_t)_a = sd_t . (dR/da h) = <dR/da, sd_t h^T>: the outer products summed over the
      // point's edges first, the three derivatives applied once.
      Matrix3d outer = Matrix3d::Zero();
      // Gauss-Newton block J0^T S J0 = [[S_r + G0^T S_t G0, sg G0^T S_t], [sg S_t G0, S_t]] with
      // G0 v = v x h, i.e. G0 = [[0, hz, -hy], [-hz, 0, hx], [hy, -hx, 0]], summed entry by entry
      // instead of through 3x3 products (which mostly multiply zeros). Only the lower triangle,
      // which InverseSpd6 reads; each entry's terms are those of the 3x3 products, added in
      // their order, so the block is the same to the last bit.
      double t00 = 0, t10 = 0, t11 = 0, t20 = 0, t21 = 0, t22 = 0;  // S_r + G0^T S_t G0
      double c01 = 0, c02 = 0, c10 = 0, c12 = 0, c20 = 0, c21 = 0;  // sg S_t G0
      double b0 = M[k](0, 0), b1 = M[k](1, 1), b2 = M[k](2, 2);     // M + S_t, diagonal
      for (int a = graph.offsets[k]; a < graph.offsets[k + 1]; ++a) {
        const int e = graph.adjacent_edge[a];
        const double sg = graph.edge_i[e] == k ? 1.0 : -1.0;
        const Vector3d& he = h[e];
        const Vector6d& sde = sd[e];
        outer.noalias() += sde.tail<3>() * he.transpose();
        grad.head<3>() += sg * sde.head<3>();
        grad.tail<3>() += sg * sde.tail<3>();
        const Vector6d& se = s[e];
        const double hx = he.x(), hy = he.y(), hz = he.z(), s0 = se[3], s1 = se[4], s2 = se[5];
        t00 = (t00 + (hz * (s1 * hz) + hy * (s2 * hy))) + se[0];
        t11 = (t11 + (hz * (s0 * hz) + hx * (s2 * hx))) + se[1];
        t22 = (t22 + (hy * (s0 * hy) + hx * (s1 * hx))) + se[2];
        t10 += -hx * (s2 * hy);
        t20 += hx * (s1 * -hz);
        t21 += -hy * (s0 * hz);
        c01 += sg * (s0 * hz);
        c02 += sg * (s0 * -hy);
        c10 += sg * (s1 * -hz);
        c12 += sg * (s1 * hx);
        c20 += sg * (s2 * hy);
        c21 += sg * (s2 * -hx);
        b0 += s0;
        b1 += s1;
        b2 += s2;
      }
      Matrix6d H;
      H.topLeftCorner<3, 3>() << t00, t10, t20, t10, t11, t21, t20, t21, t22;
      H.bottomLeftCorner<3, 3>() << 0, c01, c02, c10, 0, c12, c20, c21, 0;
      H.topRightCorner<3, 3>() = H.bottomLeftCorner<3, 3>().transpose();
      H.bottomRightCorner<3, 3>() = M[k];
      H(3, 3) = b0;
      H(4, 4) = b1;
      H(5, 5) = b2;
      grad[0] += er.dA.cwiseProduct(outer).sum();
      grad[1] += er.dB.cwiseProduct(outer).sum();
      grad[2] += er.dG.cwiseProduct(outer).sum();
      g.segment<6>(6 * k) += grad;
      H.diagonal().array() += diag_damping;
      if (!InverseSpd6(H, &Pinv[k])) Pinv[k] = H.diagonal().cwiseMax(1e-12).cwiseInverse().asDiagonal();
    }
    }
    double energy = 0;
    for (int ch = 0; ch < chunks; ++ch) energy += partial_a[ch];
    for (int ch = 0; ch < echunks; ++ch) energy += partial_b[ch];
    return energy;
  }

  // Matrix-free q = H v in two passes: per edge e = (i, j) the linearized residual change
  // w = J0_i v_i + J0_j v_j = (v_i,r - v_j,r, (v_i,r + v_j,r) x h + v_i,t - v_j,t), weighted by S_e
  // (computed once per edge, not once per end); then per point k
  // (H v)_k = lambda v_k + (0, M_k v_k,t) + sum_e J0_k^T S_e w_e, J0_k^T u = (sg u_r + h x u_t, sg u_t).
  // The edge pass reads its vector in float (vf, a copy of v): it waits on these scattered loads.
  void EdgeProductsChunk(const Eigen::VectorXf& vf, int begin, int end) {
    for (int e = begin; e < end; ++e) {
      const EdgeEntry& ec = edge_coef[e];
      const Vector6f vi = vf.segment<6>(6 * graph.edge_i[e]), vj = vf.segment<6>(6 * graph.edge_j[e]);
      const Eigen::Vector3f he(ec.h[0], ec.h[1], ec.h[2]);
      const Eigen::Vector3f wr = vi.head<3>() - vj.head<3>();
      const Eigen::Vector3f wt = (vi.head<3>() + vj.head<3>()).cross(he) + vi.tail<3>() - vj.tail<3>();
      const Eigen::Vector3f st(ec.s[3] * wt[0], ec.s[4] * wt[1], ec.s[5] * wt[2]);
      const Eigen::Vector3f hst = he.cross(st);
      EdgeProduct& ep = edge_prod[e];
      for (int c = 0; c < 3; ++c) {
        ep.sr[c] = ec.s[c] * wr[c];
        ep.st[c] = st[c];
        ep.hst[c] = hst[c];
      }
    }
  }

  // Second pass over a chunk of points; returns sum v . q over the chunk.
  double GatherChunk(const Eigen::VectorXd& v, int begin, int end) {
    double dot = 0;
    for (int k = begin; k < end; ++k) {
      const Vector6d vk = v.segment<6>(6 * k);
      Vector6d out = diag_damping * vk;
      out.tail<3>() += M[k] * vk.tail<3>();
      Eigen::Vector3f rot_sum = Eigen::Vector3f::Zero(), t_sum = Eigen::Vector3f::Zero();
      for (int a = graph.offsets[k]; a < graph.offsets[k + 1]; ++a) {
        const int code = adj_edge[a];
        const bool is_i = code >= 0;
        const EdgeProduct& ep = edge_prod[is_i ? code : ~code];
        const Eigen::Vector3f sr(ep.sr[0], ep.sr[1], ep.sr[2]), st(ep.st[0], ep.st[1], ep.st[2]);
        rot_sum += Eigen::Vector3f(ep.hst[0], ep.hst[1], ep.hst[2]) + (is_i ? sr : Eigen::Vector3f(-sr));
        t_sum += is_i ? st : Eigen::Vector3f(-st);
      }
      out.head<3>() += rot_sum.cast<double>();
      out.tail<3>() += t_sum.cast<double>();
      q.segment<6>(6 * k) = out;
      dot += vk.dot(out);
    }
    return dot;
  }

  // The CG's steps below run inside its one parallel region (orphaned worksharing: a fork and a
  // join per step cost more than the steps' barriers). Each thread sums the chunks' partials
  // itself, in chunk order, after the barrier: all get the same value, on any thread count.
  static double SumOf(const std::vector<double>& partial, int chunks) {
    double sum = 0;
    for (int ch = 0; ch < chunks; ++ch) sum += partial[ch];
    return sum;
  }

  // q = H v (vf: v in float); returns v . q.
  double Apply(const Eigen::VectorXd& v, const Eigen::VectorXf& vf) {
    const int echunks = Chunks(E), chunks = Chunks(n);
#pragma omp for schedule(static)
    for (int ch = 0; ch < echunks; ++ch) EdgeProductsChunk(vf, ch * kChunk, std::min(E, (ch + 1) * kChunk));
#pragma omp for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) partial_c[ch] = GatherChunk(v, ch * kChunk, std::min(n, (ch + 1) * kChunk));
    return SumOf(partial_c, chunks);
  }

  // Fills A_c = P^T H P from the current weights and factorizes it. P_i = [[I, 0], [B_i, I]],
  // B_i u = u x (x_i - c_a). Edges inside an aggregate contribute nothing (a rigid increment
  // leaves their linearized residual at zero); an edge between aggregates adds K^T S K with
  // K_k = J0_k P_k = [[sg I, 0], [G0 + sg B_k, sg I]].
  void FactorCoarse() {
    coarse_ok = false;
    if (na == 0) return;
    double* val = Ac.valuePtr();
    const int np = static_cast<int>(cpair_a.size());
    auto K_of = [&](int k, int e, double sg) {
      const Vector3d& he = h[e];
      Matrix3d G0;
      G0 << 0, he.z(), -he.y(), -he.z(), 0, he.x(), he.y(), -he.x(), 0;
      const Vector3d& qv = lever[k];
      Matrix3d B;  // B u = u x q
      B << 0, qv.z(), -qv.y(), -qv.z(), 0, qv.x(), qv.y(), -qv.x(), 0;
      Matrix6d K = Matrix6d::Zero();
      K.topLeftCorner<3, 3>().diagonal().setConstant(sg);
      K.bottomRightCorner<3, 3>().diagonal().setConstant(sg);
      K.bottomLeftCorner<3, 3>() = G0 + sg * B;
      return K;
    };
#pragma omp parallel for schedule(static)
    for (int k = 0; k < np; ++k) {
      Matrix6d aa = Matrix6d::Zero(), bb = Matrix6d::Zero(), ba = Matrix6d::Zero();
      for (int m = cpair_offsets[k]; m < cpair_offsets[k + 1]; ++m) {
        const int e = cpair_edges[m];
        const int i = graph.edge_i[e], j = graph.edge_j[e];
        const Matrix6d Ki = K_of(i, e, 1.0), Kj = K_of(j, e, -1.0);
        const Eigen::DiagonalMatrix<double, 6> S(s[e]);
        const bool i_in_a = agg[i] == cpair_a[k];
        const Matrix6d& Ka = i_in_a ? Ki : Kj;
        const Matrix6d& Kb = i_in_a ? Kj : Ki;
        const Matrix6d SKa = S * Ka, SKb = S * Kb;
        aa += Ka.transpose() * SKa;
        bb += Kb.transpose() * SKb;
        ba += Kb.transpose() * SKa;
      }
      pair_aa[k] = aa;
      pair_bb[k] = bb;
      pair_ba[k] = ba;
      for (int rr = 0; rr < 6; ++rr)
        for (int c = 0; c < 6; ++c) val[off_index[36 * k + 6 * rr + c]] = ba(rr, c);
    }
#pragma omp parallel for schedule(static)
    for (int a = 0; a < na; ++a) {
      Matrix6d D = Matrix6d::Zero();
      for (int m = agg_offsets[a]; m < agg_offsets[a + 1]; ++m) {
        const int i = agg_members[m];
        const Vector3d& qv = lever[i];
        Matrix3d B;
        B << 0, qv.z(), -qv.y(), -qv.z(), 0, qv.x(), qv.y(), -qv.x(), 0;
        Matrix3d Mt = M[i];
        Mt.diagonal().array() += diag_damping;
        // P^T diag(lambda I, M + lambda I) P.
        const Matrix3d MB = Mt * B;
        D.topLeftCorner<3, 3>() += B.transpose() * MB;
        D.topLeftCorner<3, 3>().diagonal().array() += diag_damping;
        D.topRightCorner<3, 3>() += MB.transpose();
        D.bottomLeftCorner<3, 3>() += MB;
        D.bottomRightCorner<3, 3>() += Mt;
      }
      for (int m = agg_pair_offsets[a]; m < agg_pair_offsets[a + 1]; ++m) {
        const int k = agg_pairs[m];
        D += cpair_a[k] == a ? pair_aa[k] : pair_bb[k];
      }
      int m = 0;
      for (int rr = 0; rr < 6; ++rr)
        for (int c = 0; c <= rr; ++c) val[diag_index[21 * a + m++]] = D(rr, c);
    }
    llt.factorize(Ac);
    coarse_ok = llt.info() == Eigen::Success;
  }

  // z = M^-1 r (block-Jacobi + coarse correction); returns r . z.
  double Precondition(const PointCloud& state) {
    const int chunks = Chunks(n);
    if (coarse_ok) {
#pragma omp for schedule(static)
      for (int a = 0; a < na; ++a) {
        Vector6d sum = Vector6d::Zero();
        for (int k = agg_offsets[a]; k < agg_offsets[a + 1]; ++k) {
          const int i = agg_members[k];
          const Vector3d rt = r.segment<3>(6 * i + 3);
          // The lever from the state's floats, not from `lever`: 24 more bytes per point to read
          // here made the CG slower (reports/experiments/nonrigid.md, 2026-12-13).
          const Vector3d qv = state.points[i].cast<double>() - agg_centre[a];
          sum.head<3>() += r.segment<3>(6 * i) + qv.cross(rt);  // B^T r_t = q x r_t
          sum.tail<3>() += rt;
        }
        rc.segment<6>(6 * a) = sum;
      }
#pragma omp single
      uc = llt.solve(rc);
    }
#pragma omp for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      double sz = 0;
      const int end = std::min(n, (ch + 1) * kChunk);
      for (int i = ch * kChunk; i < end; ++i) {
        Vector6d zi = Pinv[i] * r.segment<6>(6 * i);
        if (coarse_ok) {
          const int a = agg[i];
          const Vector3d ur = uc.segment<3>(6 * a);
          zi.head<3>() += ur;
          zi.tail<3>() += uc.segment<3>(6 * a + 3) + ur.cross(state.points[i].cast<double>() - agg_centre[a]);
        }
        z.segment<6>(6 * i) = zi;
        sz += r.segment<6>(6 * i).dot(zi);
      }
      partial_b[ch] = sz;
    }
    return SumOf(partial_b, chunks);
  }

  // Preconditioned CG on H x = -g from x = 0. Returns iterations; rel = |r| / |g| at exit.
  // One parallel region; every thread takes the same branches (the same sums, above).
  int ConjugateGradient(const PointCloud& state, double* rel) {
    const int chunks = Chunks(n);
    int iterations = 0;
    double rel_out = 0;
#pragma omp parallel
    {
#pragma omp for schedule(static)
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
      const double bnorm = std::sqrt(SumOf(partial_a, chunks));
      if (bnorm > 0) {
        double rz = Precondition(state);
#pragma omp for schedule(static)
        for (int i = 0; i < n; ++i) {
          p.segment<6>(6 * i) = z.segment<6>(6 * i);
          pf.segment<6>(6 * i) = p.segment<6>(6 * i).cast<float>();
        }
        const double tol = opt.cg_tolerance * bnorm;
        double rnorm = bnorm;
        int it = 0;
        while (it < opt.max_cg_iterations) {
          const double pq = Apply(p, pf);
          if (!(pq > 0)) break;
          const double alpha = rz / pq;
#pragma omp for schedule(static)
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
          ++it;
          rnorm = std::sqrt(SumOf(partial_a, chunks));
          if (rnorm <= tol) break;
          const double rz_new = Precondition(state);
          const double beta = rz_new / rz;
          rz = rz_new;
#pragma omp for schedule(static)
          for (int i = 0; i < n; ++i) {
            p.segment<6>(6 * i) = z.segment<6>(6 * i) + beta * p.segment<6>(6 * i);
            pf.segment<6>(6 * i) = p.segment<6>(6 * i).cast<float>();
          }
        }
#pragma omp master
        {
          iterations = it;
          rel_out = rnorm / bnorm;
        }
      }
    }
    *rel = rel_out;
    return iterations;
  }

  // theta += x, each point's step scaled down to the rotation trust region. Returns the largest
  // displacement change of a point in the step; *max_turn_out its largest rotation [rad],
  // *moving_out the number of points displaced by more than catch_up_step.
  double ApplyStep(double* max_turn_out, int* moving_out) {
    rbuf_at_theta = false;  // theta moves
    const int chunks = Chunks(n);
    const double max_turn = opt.max_step_rotation_deg * M_PI / 180.0;
    const double moving_step = opt.catch_up_step;
#pragma omp parallel for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      double mx = 0, mt = 0;
      int moving = 0;
      const int end = std::min(n, (ch + 1) * kChunk);
      for (int i = ch * kChunk; i < end; ++i) {
        Vector6d dx = x.segment<6>(6 * i);
        double turn = dx.head<3>().norm();
        if (max_turn > 0 && turn > max_turn) {
          dx *= max_turn / turn;
          turn = max_turn;
        }
        theta[i] += dx;
        const double step = dx.tail<3>().norm();
        mx = std::max(mx, step);
        mt = std::max(mt, turn);
        moving += step > moving_step ? 1 : 0;
      }
      partial_a[ch] = mx;
      partial_b[ch] = mt;
      partial_count[ch] = moving;
    }
    double mx = 0, mt = 0;
    int moving = 0;
    for (int ch = 0; ch < chunks; ++ch) {
      mx = std::max(mx, partial_a[ch]);
      mt = std::max(mt, partial_b[ch]);
      moving += partial_count[ch];
    }
    *max_turn_out = mt;
    *moving_out = moving;
    return mx;
  }

  NonRigidIcpResult Run(const PointCloud& state, const PointCloud& frame, const std::vector<int>* fixed_corr,
                        const std::vector<Vector6d>& initial, const NonRigidCallback& callback) {
    Stopwatch total;
    CheckInput(state, frame);
    SetInitial(initial);
    NonRigidIcpResult res;
    std::unique_ptr<PointKdTree> tree;
    if (fixed_corr) {
      CheckCorrespondences(*fixed_corr, frame);
      corr = *fixed_corr;
    } else {
      Stopwatch sw;
      corr.assign(n, -1);  // indices into the previous frame mean nothing here
      res.projective_search = has_camera && opt.projective_search_radius > 0 && frame.pixels.size() == frame.size();
      if (!res.projective_search) tree = std::make_unique<PointKdTree>(frame.points);
      if (has_camera && (opt.occlusion_margin > 0 || res.projective_search)) BuildFrameGrid(frame);
      if (opt.color_space == "chromaticity" && HasColors(state) && HasColors(frame)) {
        ToChromaticity(frame.colors, &frame_chroma);
        ToChromaticity(state.colors, &state_chroma);
      }
      res.seconds_index = sw.seconds();
    }
    PrepareState(state);
    if (opt.coarse_cluster_size > 1 && !initial.empty()) {
      // Warm start: aggregates must not straddle what already moves apart (a door against its
      // wall), or the coarse correction drags one side with the other. Cut the graph where
      // the starting parameters differ by more than 10 delta in any component.
      cut.assign(E, 0);
      const double limit = 10.0 * opt.huber_delta;
#pragma omp parallel for schedule(static)
      for (int i = 0; i < n; ++i) Rbuf[i] = EulerToRotation(theta[i][0], theta[i][1], theta[i][2]);
      rbuf_at_theta = true;
#pragma omp parallel for schedule(static)
      for (int e = 0; e < E; ++e) {
        const Vector6d d = EdgeResidual(e, theta, Rbuf[graph.edge_i[e]], Rbuf[graph.edge_j[e]]);
        cut[e] = d.cwiseAbs().maxCoeff() > limit || (!torn_edges.empty() && torn_edges[e]) ? 1 : 0;
      }
      Stopwatch sb;
      BuildCoarse(&cut);
      res.seconds_coarse += sb.seconds();
    } else if (coarse_cut) {
      BuildCoarse(torn_edges.empty() ? nullptr : &torn_edges);
    }
    CentreAggregates(state);
    lm = opt.lm_lambda;
    int count = static_cast<int>(std::count_if(corr.begin(), corr.end(), [](int j) { return j >= 0; }));
    int step = 0;
    // Catch-up: past the cap, more correspondence updates while the last step still moved a
    // share of the points by more than catch_up_step (a reaching hand behind its frame), up to
    // catch_up_icp_iterations more. Not with fixed correspondences (Solve runs a fixed budget).
    const int catch_up_points = static_cast<int>(std::ceil(opt.catch_up_fraction * n));
    bool catching_up = false;
    for (int icp = 0; !res.converged; ++icp) {
      if (icp >= opt.max_icp_iterations) {
        if (fixed_corr || !catching_up || icp >= opt.max_icp_iterations + opt.catch_up_icp_iterations) break;
        ++res.catch_up_iterations;
      }
      if (!fixed_corr) {
        Stopwatch sw;
        ComputeWarp(state);
        count = UpdateCorrespondences(state, frame, tree.get());
        res.seconds_correspondences += sw.seconds();
      }
      res.icp_iterations = icp + 1;
      if (count == 0) break;  // nothing to pull on: keep the start
      for (int gn = 0; gn < opt.gauss_newton_iterations; ++gn) {
        NonRigidIteration it;
        it.icp_iteration = icp;
        it.gauss_newton_iteration = step++;
        it.correspondences = count;
        it.lm_lambda = lm;
        Stopwatch sa;
        it.energy = Assemble(state, frame);
        res.seconds_assembly += sa.seconds();
        Stopwatch sk;
        FactorCoarse();
        res.seconds_coarse += sk.seconds();
        Stopwatch sc;
        it.cg_iterations = ConjugateGradient(state, &it.cg_relative_residual);
        res.seconds_cg += sc.seconds();
        Stopwatch se;
        theta_saved = theta;
        double max_turn = 0;
        it.max_step = ApplyStep(&max_turn, &it.points_moving);
        it.max_step_rotation_deg = max_turn * 180.0 / M_PI;
        catching_up = it.points_moving >= catch_up_points;
        it.energy_after = EnergyOf(state, frame, corr, theta);
        res.seconds_assembly += se.seconds();
        if (!std::isfinite(it.energy_after) || it.energy_after > it.energy) {
          // The linear model was wrong over this step: undo it, damp harder.
          theta = theta_saved;
          rbuf_at_theta = false;
          it.accepted = false;
          lm = std::max(lm * 5.0, 1e-6);
        } else {
          lm = lm / 3.0;
        }
        res.energy.push_back(it.energy);
        res.iterations.push_back(it);
        res.cg_iterations += it.cg_iterations;
        res.cg_relative_residual = it.cg_relative_residual;
        res.gauss_newton_iterations = step;
        if (callback) callback(it);
        // Converged: no point moves (accepted, or even tiny steps raise E: at the minimum
        // within rounding), or the step changes E by a negligible fraction, either way.
        const bool negligible_change = std::abs(it.energy - it.energy_after) < opt.convergence_energy_ratio * it.energy;
        if (it.max_step < opt.convergence_threshold || negligible_change) {
          res.converged = true;
          break;
        }
        if (lm > 1e8) break;  // no descent found
      }
    }
    res.correspondences = count;
    ComputeWarp(state);
    res.energy.push_back(EnergyOf(state, frame, corr, theta));
    res.parameters = theta;
    res.correspondence = corr;
    res.warped_points = warped;
    res.warped_normals = warped_n;
    res.transforms.resize(n);
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) res.transforms[i] = WarpParamsToIsometry(theta[i], state.points[i].cast<double>()).cast<float>();
    res.seconds_total = total.seconds();
    return res;
  }

  void CheckCorrespondences(const std::vector<int>& cr, const PointCloud& frame) const {
    if (static_cast<int>(cr.size()) != n) {
      throw std::invalid_argument("non-rigid ICP: " + std::to_string(cr.size()) + " correspondences for " +
                                  std::to_string(n) + " points");
    }
    for (int j : cr) {
      if (j < -1 || j >= static_cast<int>(frame.size())) {
        throw std::invalid_argument("non-rigid ICP: correspondence index " + std::to_string(j) + " out of range");
      }
    }
  }

  // E(th); leaves th's rotations in Rbuf (so rbuf_at_theta says whether th is theta).
  double EnergyOf(const PointCloud& state, const PointCloud& frame, const std::vector<int>& cr,
                  const std::vector<Vector6d>& th) {
    rbuf_at_theta = &th == &theta;
    const double wpt = opt.point_to_point_weight;
    const int chunks = Chunks(n);
    std::vector<double>& pa = partial_a;
    std::vector<Matrix3d>& R = Rbuf;
    const int echunks = Chunks(E);
    std::vector<double>& pb = partial_b;
#pragma omp parallel
    {
#pragma omp for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      double e_sum = 0;
      const int end = std::min(n, (ch + 1) * kChunk);
      for (int i = ch * kChunk; i < end; ++i) {
        R[i] = EulerToRotation(th[i][0], th[i][1], th[i][2]);
        const int j = cr[i];
        if (j < 0) continue;
        const Vector3d res = state.points[i].cast<double>() + th[i].tail<3>() - frame.points[j].cast<double>();
        const double rn = frame.normals[j].cast<double>().dot(res);
        e_sum += rn * rn + wpt * res.squaredNorm();
      }
      pa[ch] = e_sum;
    }
#pragma omp for schedule(static)
    for (int ch = 0; ch < echunks; ++ch) {
      double e_sum = 0;
      const int end = std::min(E, (ch + 1) * kChunk);
      for (int e = ch * kChunk; e < end; ++e) {
        const Vector6d d = EdgeResidual(e, th, R[graph.edge_i[e]], R[graph.edge_j[e]]);
        double L = 0;
        for (int k = 0; k < 6; ++k) L += Huber(d[k], opt.huber_delta);
        e_sum += opt.stiffness_weight * graph.weight[e] * L;
      }
      pb[ch] = e_sum;
    }
    }
    double energy = 0;
    for (int ch = 0; ch < chunks; ++ch) energy += pa[ch];
    for (int ch = 0; ch < echunks; ++ch) energy += pb[ch];
    return energy;
  }
};

NonRigidIcp::NonRigidIcp(const PointCloud& model, const NonRigidIcpOptions& options)
    : impl_(std::make_unique<Impl>(model, options)) {}
NonRigidIcp::~NonRigidIcp() = default;

const NonRigidIcpOptions& NonRigidIcp::options() const { return impl_->opt; }
void NonRigidIcp::SetCamera(const Camera& camera, int pixel_stride) {
  camera.Check();
  CheckPositive("pixel_stride", pixel_stride);
  impl_->camera = camera;
  impl_->cell = pixel_stride;
  impl_->has_camera = true;
}
void NonRigidIcp::TearEdges(const std::vector<char>& torn) {
  Impl& m = *impl_;
  if (torn.size() != m.graph.edges()) {
    throw std::invalid_argument("non-rigid ICP: " + std::to_string(torn.size()) + " edge flags for " +
                                std::to_string(m.graph.edges()) + " graph edges");
  }
  if (torn == m.torn_edges) return;
  if (m.weight_untorn.empty()) m.weight_untorn = m.graph.weight;
  for (size_t e = 0; e < torn.size(); ++e) m.graph.weight[e] = torn[e] ? 0.0 : m.weight_untorn[e];
  m.torn_edges = torn;
  m.BuildCoarse(&m.torn_edges);
}
const StiffnessGraph& NonRigidIcp::graph() const { return impl_->graph; }
const std::vector<int>& NonRigidIcp::aggregates() const { return impl_->agg; }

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
                           const std::vector<Vector6d>& parameters) const {
  impl_->CheckInput(state, frame);
  impl_->CheckCorrespondences(correspondence, frame);
  if (static_cast<int>(parameters.size()) != impl_->n) {
    throw std::invalid_argument("non-rigid ICP energy: " + std::to_string(parameters.size()) + " parameter vectors for " +
                                std::to_string(impl_->n) + " points");
  }
  impl_->PrepareState(state);
  return impl_->EnergyOf(state, frame, correspondence, parameters);
}

NonRigidIcpResult RegisterNonRigid(const PointCloud& model, const PointCloud& frame, const NonRigidIcpOptions& options,
                                   const NonRigidCallback& callback) {
  NonRigidIcp icp(model, options);
  return icp.Register(model, frame, {}, callback);
}

}  // namespace cmx
