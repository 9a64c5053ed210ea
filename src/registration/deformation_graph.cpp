#include "registration/deformation_graph.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "core/check.h"
#include "core/log.h"
#include "registration/cloud_check.h"
#include "registration/correspondence.h"
#include "registration/graph_blend.h"
#include "registration/graph_preconditioner.h"
#include "registration/icp_loop.h"
#include "registration/parallel_chunks.h"
#include "registration/pcg.h"
#include "registration/voxel_subset.h"

namespace cmx {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using Eigen::Vector3f;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// The node graph's options: edges and weights that span the node spacing.
NonRigidIcpOptions NodeGraphOptions(const NonRigidIcpOptions& o) {
  NonRigidIcpOptions g = o;
  g.neighbour_radius = std::max(o.neighbour_radius, 2.5 * o.node_spacing);
  g.sigma_reg = std::max(o.sigma_reg, o.node_spacing);
  return g;
}

}  // namespace

struct DeformationGraphIcp::Impl {
  NonRigidIcpOptions opt;
  NonRigidIcpOptions node_opt;
  int n = 0, m = 0;
  std::vector<int> nodes;
  StiffnessGraph graph;
  std::vector<double> weight_untorn;  // the node graph's edge weights before any tear
  std::vector<char> torn;  // per edge, set by TearEdges
  // The node edges' weight: in Huber's linear regime a smooth motion's stiffness energy per area
  // grows as 1 / edge length, so node edges weigh sqrt(points per node) to match the paper's.
  double stiffness_scale = 1;
  NodeBlend blend;
  // The normal equations' block pattern: per node row k the blocks (k, l), l <= k, in
  // increasing l; the block of a point's slots (a, b) and of a graph adjacency entry.
  std::vector<int> row_offsets, block_column;
  std::vector<std::array<int, kBlendNodes * kBlendNodes>> point_block;  // -1: l > k
  std::vector<int> adjacency_block, diagonal_block;               // -1 for adjacency: other > k
  std::vector<Matrix6d> blocks;
  // Per node row k the blocks (l, k), l > k, whose transposes complete the row: their rows l.
  std::vector<int> upper_offsets, upper_block, upper_row;
  GraphPreconditioner pre;
  Eigen::VectorXd g;
  PcgOptions pcg_options;
  PcgWorkspace pcg;
  std::vector<double> partial_dot;
  CorrespondenceSearch search;

  // Per solve.
  std::vector<Vector6d> theta, theta_saved;
  std::vector<EulerRotation> rot;
  std::vector<Eigen::Quaterniond> quat;
  std::vector<Vector3d> centre;  // node positions in the state
  std::vector<int> corr;
  std::vector<Vector3f> warped, warped_n, warped_before;
  std::vector<Matrix3d> data_block;
  std::vector<Vector3d> data_gradient;            // M r per paired point
  // Per point and slot: d x_i' / d theta_k = w_ik [G_ik | I], G_ik = [dR_k/d angle (x_i - g_k)].
  std::vector<std::array<Matrix3d, kBlendNodes>> G;
  std::vector<double> partial_a, partial_b;

  Impl(const PointCloud& model, const NonRigidIcpOptions& o) : opt(o), node_opt(NodeGraphOptions(o)), search(opt) {
    opt.Check();
    if (!(opt.node_spacing > 0)) throw std::logic_error("deformation graph: node_spacing must be positive");
    CheckRegistrationCloud(model, "non-rigid ICP model");
    n = static_cast<int>(model.size());
    nodes = VoxelSubset(model.points, opt.node_spacing);
    m = static_cast<int>(nodes.size());
    const PointCloud node_cloud = model.Select(nodes);
    graph = BuildStiffnessGraph(node_cloud.points, node_opt, &node_cloud.normals);
    stiffness_scale = std::sqrt(static_cast<double>(n) / m);
    blend = NodeBlend::Build(model, node_cloud, graph, opt.node_spacing);
    BuildPattern();
    theta.assign(m, Vector6d::Zero());
    rot.resize(m);
    quat.resize(m);
    centre.resize(m);
    corr.assign(n, -1);
    warped.resize(n);
    warped_n.resize(n);
    data_block.resize(n);
    data_gradient.resize(n);
    G.resize(n);
    partial_a.resize(Chunks(std::max(n, static_cast<int>(graph.edges()))));
    partial_b.resize(partial_a.size());
  }

  // Block (k, l), l <= k, wherever a point blends both nodes or a graph edge joins them; the
  // sparse matrix (lower triangle) is laid out once, and each block entry knows its place.
  void BuildPattern() {
    std::vector<std::vector<int>> cols(m);
    for (int k = 0; k < m; ++k) cols[k].push_back(k);
    for (int i = 0; i < n; ++i)
      for (int a = 0; a < kBlendNodes; ++a)
        for (int b = 0; b < kBlendNodes; ++b) {
          const int k = blend.node[i][a], l = blend.node[i][b];
          if (blend.weight[i][a] > 0 && blend.weight[i][b] > 0 && l < k) cols[k].push_back(l);
        }
    for (size_t e = 0; e < graph.edges(); ++e) cols[graph.edge_j[e]].push_back(graph.edge_i[e]);
    row_offsets.assign(m + 1, 0);
    for (int k = 0; k < m; ++k) {
      std::sort(cols[k].begin(), cols[k].end());
      cols[k].erase(std::unique(cols[k].begin(), cols[k].end()), cols[k].end());
      row_offsets[k + 1] = row_offsets[k] + static_cast<int>(cols[k].size());
    }
    block_column.resize(row_offsets[m]);
    for (int k = 0; k < m; ++k) std::copy(cols[k].begin(), cols[k].end(), block_column.begin() + row_offsets[k]);
    auto block_of = [&](int k, int l) {
      const auto begin = block_column.begin() + row_offsets[k], end = block_column.begin() + row_offsets[k + 1];
      return static_cast<int>(std::lower_bound(begin, end, l) - block_column.begin());
    };
    point_block.resize(n);
    for (int i = 0; i < n; ++i)
      for (int a = 0; a < kBlendNodes; ++a)
        for (int b = 0; b < kBlendNodes; ++b) {
          const int k = blend.node[i][a], l = blend.node[i][b];
          point_block[i][a * kBlendNodes + b] = blend.weight[i][a] > 0 && blend.weight[i][b] > 0 && l <= k ? block_of(k, l) : -1;
        }
    adjacency_block.resize(graph.adjacent.size());
    diagonal_block.resize(m);
    for (int k = 0; k < m; ++k) {
      diagonal_block[k] = block_of(k, k);
      for (int a = graph.offsets[k]; a < graph.offsets[k + 1]; ++a)
        adjacency_block[a] = graph.adjacent[a] < k ? block_of(k, graph.adjacent[a]) : -1;
    }
    upper_offsets.assign(m + 1, 0);
    for (int k = 0; k < m; ++k)
      for (int b = row_offsets[k]; b < row_offsets[k + 1]; ++b)
        if (block_column[b] < k) ++upper_offsets[block_column[b] + 1];
    for (int k = 0; k < m; ++k) upper_offsets[k + 1] += upper_offsets[k];
    upper_block.resize(upper_offsets[m]);
    upper_row.resize(upper_offsets[m]);
    std::vector<int> fill(upper_offsets.begin(), upper_offsets.end() - 1);
    for (int k = 0; k < m; ++k)  // rows in increasing order: each list is sorted by row
      for (int b = row_offsets[k]; b < row_offsets[k + 1]; ++b)
        if (block_column[b] < k) {
          const int at = fill[block_column[b]]++;
          upper_block[at] = b;
          upper_row[at] = k;
        }
    blocks.assign(block_column.size(), Matrix6d::Zero());
    BuildPreconditioner();
    g.setZero(6 * m);
    pcg.Resize(m);
    partial_dot.resize(Chunks(m));
    pcg_options.max_iterations = opt.node_cg_iterations;
    pcg_options.tolerance = opt.cg_tolerance;
  }

  // Aggregates of the coarse level: coarse_cluster_size nodes each, not across torn edges.
  void BuildPreconditioner() {
    pre.Build(graph, opt.coarse_cluster_size, row_offsets, block_column, upper_offsets, upper_block, upper_row);
  }

  // The CG's system: the block rows' product and the two-level preconditioner (SolvePcg
  // calls both from every thread of its parallel region).
  struct System {
    Impl& s;
    int blocks() const { return s.m; }
    double Apply(const Eigen::VectorXd& p, const Eigen::VectorXf&, Eigen::VectorXd* q) {
      const int chunks = Chunks(s.m);
#pragma omp for schedule(static)
      for (int ch = 0; ch < chunks; ++ch) {
        double dot = 0;
        for (int k = ch * kChunk, end = std::min(s.m, (ch + 1) * kChunk); k < end; ++k) {
          Vector6d y = Vector6d::Zero();
          for (int b = s.row_offsets[k]; b < s.row_offsets[k + 1]; ++b) {
            const int l = s.block_column[b];
            y.noalias() += s.blocks[b] * p.segment<6>(6 * l);
          }
          for (int u = s.upper_offsets[k]; u < s.upper_offsets[k + 1]; ++u)
            y.noalias() += s.blocks[s.upper_block[u]].transpose() * p.segment<6>(6 * s.upper_row[u]);
          q->segment<6>(6 * k) = y;
          dot += p.segment<6>(6 * k).dot(y);
        }
        s.partial_dot[ch] = dot;
      }
      return SumOf(s.partial_dot, chunks);
    }
    double Precondition(const Eigen::VectorXd& r, Eigen::VectorXd* z) { return s.pre.Apply(r, z); }
  };

  void SetStart(const PointCloud& state, const std::vector<Vector6d>& initial) {
    if (!initial.empty() && static_cast<int>(initial.size()) != n) {
      throw std::invalid_argument("non-rigid ICP: initial parameters for " + std::to_string(initial.size()) +
                                  " points, the model has " + std::to_string(n));
    }
    for (int k = 0; k < m; ++k) {
      theta[k] = initial.empty() ? Vector6d::Zero() : initial[nodes[k]];
      if (!theta[k].allFinite()) throw std::invalid_argument("non-rigid ICP: initial parameters are not finite");
      centre[k] = state.points[nodes[k]].cast<double>();
    }
  }



  // The nodes' rotations at theta (with derivatives when the step needs them).
  void Rotations(bool derivatives) {
#pragma omp parallel for schedule(static)
    for (int k = 0; k < m; ++k) {
      if (derivatives) {
        rot[k] = EulerWithDerivatives(theta[k][0], theta[k][1], theta[k][2]);
      } else {
        rot[k].R = EulerToRotation(theta[k][0], theta[k][1], theta[k][2]);
      }
      quat[k] = Eigen::Quaterniond(rot[k].R);
    }
  }

  Vector3d WarpPoint(const PointCloud& state, int i) const {
    const Vector3d x = state.points[i].cast<double>();
    Vector3d out = Vector3d::Zero();
    for (int a = 0; a < kBlendNodes; ++a) {
      const int k = blend.node[i][a];
      out += blend.weight[i][a] * (rot[k].R * (x - centre[k]) + centre[k] + theta[k].tail<3>());
    }
    return out;
  }

  // The weighted mean of a point's node rotations (quaternions aligned with the nearest's).
  Matrix3d BlendedRotation(int i) const {
    const Eigen::Quaterniond& q0 = quat[blend.node[i][0]];
    Eigen::Vector4d sum = Eigen::Vector4d::Zero();
    for (int a = 0; a < kBlendNodes; ++a) {
      const Eigen::Quaterniond& q = quat[blend.node[i][a]];
      sum += blend.weight[i][a] * (q.coeffs().dot(q0.coeffs()) < 0 ? -q.coeffs() : q.coeffs());
    }
    return Eigen::Quaterniond(sum.normalized()).toRotationMatrix();
  }

  // Warped points (and normals) at theta, rotations current.
  void Warp(const PointCloud& state, bool normals) {
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      warped[i] = WarpPoint(state, i).cast<float>();
      if (normals) warped_n[i] = (BlendedRotation(i) * state.normals[i].cast<double>()).normalized().cast<float>();
    }
  }

  Vector6d EdgeResidual(int e, const std::vector<Vector6d>& th, Vector3d* h) const {
    const int a = graph.edge_i[e], b = graph.edge_j[e];
    *h = 0.5 * (centre[b] - centre[a]);
    Vector6d d;
    d.head<3>() = th[a].head<3>() - th[b].head<3>();
    d.tail<3>() = th[a].tail<3>() - th[b].tail<3>() + (rot[a].R + rot[b].R - 2.0 * Matrix3d::Identity()) * *h;
    return d;
  }

  // E at theta, warped points current.
  double Energy(const PointCloud& frame, const std::vector<int>& cr) {
    const double wpt = opt.point_to_point_weight;
    const int chunks = Chunks(n), E = static_cast<int>(graph.edges()), echunks = Chunks(E);
    const double ws = opt.stiffness_weight * stiffness_scale;
#pragma omp parallel
    {
#pragma omp for schedule(static)
      for (int ch = 0; ch < chunks; ++ch) {
        double sum = 0;
        for (int i = ch * kChunk, end = std::min(n, (ch + 1) * kChunk); i < end; ++i) {
          const int j = cr[i];
          if (j < 0) continue;
          const Vector3d r = (warped[i] - frame.points[j]).cast<double>();
          const double rn = frame.normals[j].cast<double>().dot(r);
          sum += rn * rn + wpt * r.squaredNorm();
        }
        partial_a[ch] = sum;
      }
#pragma omp for schedule(static)
      for (int ch = 0; ch < echunks; ++ch) {
        double sum = 0;
        for (int e = ch * kChunk, end = std::min(E, (ch + 1) * kChunk); e < end; ++e) {
          Vector3d h;
          const Vector6d d = EdgeResidual(e, theta, &h);
          double L = 0;
          for (int c = 0; c < 6; ++c) L += Huber(d[c], opt.huber_delta);
          sum += ws * graph.weight[e] * L;
        }
        partial_b[ch] = sum;
      }
    }
    return SumOf(partial_a, chunks) + SumOf(partial_b, echunks);
  }

  // The halved Gauss-Newton system at theta (rotations with derivatives, warped points current):
  // data r = x_i' - y with M = m m^T + w_point I, stiffness by IRLS with the edge Jacobians
  // dD/dtheta_a = [[I, 0], [G_a, I]], dD/dtheta_b = [[-I, 0], [G_b, -I]], G = [dR/d angle h].
  void Assemble(const PointCloud& state, const PointCloud& frame, const std::vector<int>& cr, double lm) {
    const double wpt = opt.point_to_point_weight;
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      const int j = cr[i];
      if (j < 0) continue;
      const Vector3d mn = frame.normals[j].cast<double>();
      data_block[i] = mn * mn.transpose() + wpt * Matrix3d::Identity();
      data_gradient[i] = data_block[i] * (warped[i] - frame.points[j]).cast<double>();
      const Vector3d x = state.points[i].cast<double>();
      for (int a = 0; a < kBlendNodes; ++a) {
        const int k = blend.node[i][a];
        const Vector3d v = x - centre[k];
        G[i][a].col(0) = rot[k].dA * v;
        G[i][a].col(1) = rot[k].dB * v;
        G[i][a].col(2) = rot[k].dG * v;
      }
    }
    const double ws = opt.stiffness_weight * stiffness_scale, delta = opt.huber_delta;
    const double diag = opt.damping + lm;
#pragma omp parallel for schedule(dynamic, 16)
    for (int k = 0; k < m; ++k) {
      for (int b = row_offsets[k]; b < row_offsets[k + 1]; ++b) blocks[b].setZero();
      Vector6d gk = Vector6d::Zero();
      for (int p = blend.moved_offsets[k]; p < blend.moved_offsets[k + 1]; ++p) {
        const int i = blend.moved[p][0], a = blend.moved[p][1];
        if (cr[i] < 0) continue;
        // J_a^T M J_c = w_a w_c [[G_a^T M G_c, G_a^T M], [M G_c, M]].
        const double wa = blend.weight[i][a];
        const Matrix3d& M = data_block[i];
        const Matrix3d GtM = wa * G[i][a].transpose() * M;
        const Matrix3d wM = wa * M;
        gk.head<3>() += wa * G[i][a].transpose() * data_gradient[i];
        gk.tail<3>() += wa * data_gradient[i];
        for (int c = 0; c < kBlendNodes; ++c) {
          const int blk = point_block[i][a * kBlendNodes + c];
          if (blk < 0) continue;
          const double wc = blend.weight[i][c];
          Matrix6d& B = blocks[blk];
          B.topLeftCorner<3, 3>().noalias() += wc * (GtM * G[i][c]);
          B.topRightCorner<3, 3>() += wc * GtM;
          B.bottomLeftCorner<3, 3>().noalias() += wc * (wM * G[i][c]);
          B.bottomRightCorner<3, 3>() += wc * wM;
        }
      }
      for (int q = graph.offsets[k]; q < graph.offsets[k + 1]; ++q) {
        const int e = graph.adjacent_edge[q], o = graph.adjacent[q];
        if (graph.weight[e] == 0) continue;
        Vector3d h;
        const Vector6d d = EdgeResidual(e, theta, &h);
        Vector6d s;
        for (int c = 0; c < 6; ++c) s[c] = 0.5 * ws * graph.weight[e] * HuberWeight(d[c], delta);
        auto jacobian = [&](int node) {
          const double sign = graph.edge_i[e] == node ? 1.0 : -1.0;
          Matrix6d Jn = Matrix6d::Zero();
          Jn.topLeftCorner<3, 3>() = sign * Matrix3d::Identity();
          Jn.block<3, 1>(3, 0) = rot[node].dA * h;
          Jn.block<3, 1>(3, 1) = rot[node].dB * h;
          Jn.block<3, 1>(3, 2) = rot[node].dG * h;
          Jn.bottomRightCorner<3, 3>() = sign * Matrix3d::Identity();
          return Jn;
        };
        const Matrix6d Jk = jacobian(k);
        const Matrix6d JkS = Jk.transpose() * s.asDiagonal();
        gk += JkS * d;
        blocks[diagonal_block[k]] += JkS * Jk;
        if (adjacency_block[q] >= 0) blocks[adjacency_block[q]] += JkS * jacobian(o);
      }
      blocks[diagonal_block[k]].diagonal().array() += diag;
      g.segment<6>(6 * k) = gk;
    }
  }

  // theta += dx, each node's step scaled down to the rotation trust region; the largest turn [rad].
  double ApplyStep() {
    const double max_turn = opt.max_step_rotation_deg * M_PI / 180.0;
    double largest = 0;
    for (int k = 0; k < m; ++k) {
      Vector6d step = pcg.x.segment<6>(6 * k);
      double turn = step.head<3>().norm();
      if (max_turn > 0 && turn > max_turn) {
        step *= max_turn / turn;
        turn = max_turn;
      }
      theta[k] += step;
      largest = std::max(largest, turn);
    }
    return largest;
  }

  // The largest point displacement between warped_before and warped.
  double StepSize() {
    const int chunks = Chunks(n);
#pragma omp parallel for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      double mx = 0;
      for (int i = ch * kChunk, end = std::min(n, (ch + 1) * kChunk); i < end; ++i)
        mx = std::max(mx, static_cast<double>((warped[i] - warped_before[i]).norm()));
      partial_a[ch] = mx;
    }
    double mx = 0;
    for (int ch = 0; ch < chunks; ++ch) mx = std::max(mx, partial_a[ch]);
    return mx;
  }

  // The loop's steps (registration/icp_loop.h) on this solver's state.
  struct LoopHooks {
    Impl& m;
    const PointCloud& state;
    const PointCloud& frame;
    const std::vector<int>* given_pairs;
    bool solved = false;
    int UpdatePairs() {
      m.Rotations(false);
      m.Warp(state, true);
      const int count = m.search.Update(m.warped, m.warped_n, state, frame, &m.corr);
      return given_pairs ? OverlayPairs(*given_pairs, &m.corr) : count;
    }
    double Linearize(double lm, NonRigidIcpResult* res) {
      Stopwatch sa;
      m.Rotations(true);
      m.Warp(state, false);
      const double energy = m.Energy(frame, m.corr);
      m.Assemble(state, frame, m.corr, lm);
      res->seconds_assembly += sa.seconds();
      Stopwatch sk;
      m.pre.Factor(m.blocks, m.diagonal_block);
      res->seconds_coarse += sk.seconds();
      return energy;
    }
    PcgResult SolveStep(NonRigidIcpResult* res) {
      Stopwatch sc;
      System system{m};
      const PcgResult cg = SolvePcg(system, m.g, m.pcg_options, &m.pcg);
      solved = m.pcg.x.allFinite();
      res->seconds_cg += sc.seconds();
      return cg;
    }
    double TakeStep(NonRigidIteration* it) {
      m.theta_saved = m.theta;
      m.warped_before = m.warped;
      if (!solved) return std::numeric_limits<double>::infinity();
      it->max_step_rotation_deg = m.ApplyStep() * 180.0 / M_PI;
      m.Rotations(false);
      m.Warp(state, false);
      it->max_step = m.StepSize();
      return m.Energy(frame, m.corr);
    }
    void UndoStep() { m.theta = m.theta_saved; }
  };

  NonRigidIcpResult Run(const PointCloud& state, const PointCloud& frame, const std::vector<int>* fixed_corr,
                        const std::vector<Vector6d>& initial, const NonRigidCallback& callback,
                        const std::vector<int>* given_pairs) {
    Stopwatch total;
    CheckNonRigidInput(state, n, frame);
    SetStart(state, initial);
    pre.Centre(centre);
    if (given_pairs) CheckNonRigidPairs(*given_pairs, n, frame);
    NonRigidIcpResult res;
    if (fixed_corr) {
      CheckNonRigidPairs(*fixed_corr, n, frame);
      corr = *fixed_corr;
    } else {
      Stopwatch sw;
      corr.assign(n, -1);
      search.Prepare(state, frame);
      res.seconds_index = sw.seconds();
    }
    LoopHooks hooks{*this, state, frame, given_pairs};
    const int count = RunIcpLoop(hooks, opt, fixed_corr != nullptr, CountPairs(corr), callback, &res);
    search.Release();
    res.correspondences = count;
    Rotations(false);
    Warp(state, true);
    res.energy.push_back(Energy(frame, corr));
    res.correspondence = corr;
    res.warped_points = warped;
    res.warped_normals = warped_n;
    res.transforms.resize(n);
    res.parameters.resize(n);
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      const Vector3d x = state.points[i].cast<double>();
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = BlendedRotation(i);
      T.translation() = warped[i].cast<double>() - T.linear() * x;
      res.transforms[i] = T.cast<float>();
      res.parameters[i] = IsometryToWarpParams(T, x);
    }
    res.seconds_total = total.seconds();
    return res;
  }
};

DeformationGraphIcp::DeformationGraphIcp(const PointCloud& model, const NonRigidIcpOptions& options)
    : impl_(std::make_unique<Impl>(model, options)) {}
DeformationGraphIcp::~DeformationGraphIcp() = default;

const NonRigidIcpOptions& DeformationGraphIcp::options() const { return impl_->opt; }
void DeformationGraphIcp::SetCamera(const Camera& camera, int pixel_stride) { impl_->search.SetCamera(camera, pixel_stride); }
const StiffnessGraph& DeformationGraphIcp::graph() const { return impl_->graph; }
const std::vector<int>& DeformationGraphIcp::nodes() const { return impl_->nodes; }

void DeformationGraphIcp::TearEdges(const std::vector<char>& torn) {
  Impl& m = *impl_;
  if (!TearGraphEdges(torn, &m.graph, &m.weight_untorn, &m.torn)) return;
  m.blend.Cut(m.graph, m.torn);
  m.BuildPreconditioner();
}

NonRigidIcpResult DeformationGraphIcp::Run(const PointCloud& state, const PointCloud& frame,
                                           const std::vector<int>* fixed_corr, const std::vector<Vector6d>& initial,
                                           const NonRigidCallback& callback, const std::vector<int>* given_pairs) {
  return impl_->Run(state, frame, fixed_corr, initial, callback, given_pairs);
}

double DeformationGraphIcp::Energy(const PointCloud& state, const PointCloud& frame,
                                   const std::vector<int>& correspondence, const std::vector<Vector6d>& parameters) {
  Impl& m = *impl_;
  CheckNonRigidInput(state, m.n, frame);
  CheckNonRigidPairs(correspondence, m.n, frame);
  if (static_cast<int>(parameters.size()) != m.n) {
    throw std::invalid_argument("non-rigid ICP energy: " + std::to_string(parameters.size()) +
                                " parameter vectors for " + std::to_string(m.n) + " points");
  }
  m.SetStart(state, parameters);
  m.Rotations(false);
  m.Warp(state, false);
  return m.Energy(frame, correspondence);
}

}  // namespace cmx
