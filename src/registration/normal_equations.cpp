#include "registration/normal_equations.h"

#include <algorithm>

#include "registration/parallel_chunks.h"

namespace cmx {

using Vector6f = Eigen::Matrix<float, 6, 1>;
using Eigen::Matrix3d;
using Eigen::Vector3d;

NonRigidNormalEquations::NonRigidNormalEquations(const StiffnessGraph& graph_, const NonRigidIcpOptions& options)
    : graph(graph_), opt(options) {
  const int n = graph.points, E = static_cast<int>(graph.edges());
  rot.resize(n);
  M.resize(n);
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
  g.setZero(6 * static_cast<Eigen::Index>(n));
  partial_data.resize(Chunks(n));
  partial_stiff.resize(Chunks(E));
  partial_dot.resize(Chunks(n));
}

void NonRigidNormalEquations::SetState(const PointCloud& state) {
  const int E = static_cast<int>(graph.edges());
#pragma omp parallel for schedule(static)
  for (int e = 0; e < E; ++e) {
    h[e] = 0.5 * (state.points[graph.edge_j[e]] - state.points[graph.edge_i[e]]).cast<double>();
  }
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
double NonRigidNormalEquations::Linearize(const PointCloud& state, const PointCloud& frame, const std::vector<int>& corr,
                                          const std::vector<Vector6d>& theta, double lm,
                                          TwoLevelPreconditioner* pre) {
  const double wpt = opt.point_to_point_weight;
  const int n = graph.points, E = static_cast<int>(graph.edges());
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
    partial_data[ch] = e_sum;
  }

#pragma omp for schedule(static)
  for (int ch = 0; ch < echunks; ++ch) {
    double e_sum = 0;
    const int end = std::min(E, (ch + 1) * kChunk);
    for (int e = ch * kChunk; e < end; ++e) {
      const Vector6d d = StiffnessResidual(graph, e, theta, rot[graph.edge_i[e]].R, rot[graph.edge_j[e]].R, h[e]);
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
    partial_stiff[ch] = e_sum;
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
    pre->SetBlock(k, H);
  }
  }
  double energy = 0;
  for (int ch = 0; ch < chunks; ++ch) energy += partial_data[ch];
  for (int ch = 0; ch < echunks; ++ch) energy += partial_stiff[ch];
  return energy;
}

// Matrix-free q = H v in two passes: per edge e = (i, j) the linearized residual change
// w = J0_i v_i + J0_j v_j = (v_i,r - v_j,r, (v_i,r + v_j,r) x h + v_i,t - v_j,t), weighted by S_e
// (computed once per edge, not once per end); then per point k
// (H v)_k = lambda v_k + (0, M_k v_k,t) + sum_e J0_k^T S_e w_e, J0_k^T u = (sg u_r + h x u_t, sg u_t).
// The edge pass reads its vector in float (vf, a copy of v): it waits on these scattered loads.
void NonRigidNormalEquations::EdgeProductsChunk(const Eigen::VectorXf& vf, int begin, int end) {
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
double NonRigidNormalEquations::GatherChunk(const Eigen::VectorXd& v, int begin, int end, Eigen::VectorXd* q_out) {
  Eigen::VectorXd& q = *q_out;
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

// q = H v (vf: v in float); returns v . q.
double NonRigidNormalEquations::Apply(const Eigen::VectorXd& v, const Eigen::VectorXf& vf, Eigen::VectorXd* q) {
  const int n = graph.points, E = static_cast<int>(graph.edges());
  const int echunks = Chunks(E), chunks = Chunks(n);
#pragma omp for schedule(static)
  for (int ch = 0; ch < echunks; ++ch) EdgeProductsChunk(vf, ch * kChunk, std::min(E, (ch + 1) * kChunk));
#pragma omp for schedule(static)
  for (int ch = 0; ch < chunks; ++ch) partial_dot[ch] = GatherChunk(v, ch * kChunk, std::min(n, (ch + 1) * kChunk), q);
  return SumOf(partial_dot, chunks);
}

double NonRigidNormalEquations::Energy(const PointCloud& state, const PointCloud& frame, const std::vector<int>& cr,
                                       const std::vector<Vector6d>& th, std::vector<Matrix3d>* rotations) {
  const double wpt = opt.point_to_point_weight;
  const int n = graph.points, E = static_cast<int>(graph.edges());
  const int chunks = Chunks(n);
  std::vector<double>& pa = partial_data;
  std::vector<Matrix3d>& R = *rotations;
  const int echunks = Chunks(E);
  std::vector<double>& pb = partial_stiff;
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
      const Vector6d d = StiffnessResidual(graph, e, th, R[graph.edge_i[e]], R[graph.edge_j[e]], h[e]);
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
}  // namespace cmx
