#include "registration/two_level_preconditioner.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "registration/parallel_chunks.h"

namespace cmx {

using Eigen::Matrix3d;
using Eigen::Vector3d;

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

void TwoLevelPreconditioner::Resize(int points) {
  Pinv.resize(points);
  partial.resize(Chunks(points));
}

// Aggregates grow only through edges not marked in `cut` (null: none cut).
void TwoLevelPreconditioner::BuildAggregates(const StiffnessGraph& graph, int target, const std::vector<char>* cut) {
  const int n = graph.points, E = static_cast<int>(graph.edges());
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

// Centres of the current aggregates in the state (the pivots of their rigid increments):
// after any BuildCoarse, since the aggregates may have changed.
void TwoLevelPreconditioner::CentreAggregates(const PointCloud& state) {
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

// Fills A_c = P^T H P from the current weights and factorizes it. P_i = [[I, 0], [B_i, I]],
// B_i u = u x (x_i - c_a). Edges inside an aggregate contribute nothing (a rigid increment
// leaves their linearized residual at zero); an edge between aggregates adds K^T S K with
// K_k = J0_k P_k = [[sg I, 0], [G0 + sg B_k, sg I]].
void TwoLevelPreconditioner::Factor(const StiffnessGraph& graph, const std::vector<Vector3d>& h,
                                    const std::vector<Vector6d>& s, const std::vector<Matrix3d>& M,
                                    double diag_damping) {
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
double TwoLevelPreconditioner::Apply(const Eigen::VectorXd& r, const PointCloud& state, Eigen::VectorXd* z_out) {
  Eigen::VectorXd& z = *z_out;
  const int n = static_cast<int>(Pinv.size());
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
    partial[ch] = sz;
  }
  return SumOf(partial, chunks);
}

}  // namespace cmx
