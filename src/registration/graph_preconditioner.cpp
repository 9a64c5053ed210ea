#include "registration/graph_preconditioner.h"

#include <algorithm>

#include "registration/parallel_chunks.h"
#include "registration/two_level_preconditioner.h"

namespace cmx {

using Eigen::Matrix3d;
using Eigen::Vector3d;

namespace {

Matrix3d Skew(const Vector3d& v) {
  Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

// P_k^T H P_l for P = [[I, 0], [L, I]], L = -[lever]x, H = [[A, B], [C, D]] in 3x3 blocks.
GraphPreconditioner::Matrix6d Prolonged(const GraphPreconditioner::Matrix6d& H, const Matrix3d& Lk, const Matrix3d& Ll) {
  const Matrix3d A = H.topLeftCorner<3, 3>(), B = H.topRightCorner<3, 3>();
  const Matrix3d C = H.bottomLeftCorner<3, 3>(), D = H.bottomRightCorner<3, 3>();
  const Matrix3d CDL = C + D * Ll;
  GraphPreconditioner::Matrix6d out;
  out.topLeftCorner<3, 3>() = A + B * Ll + Lk.transpose() * CDL;
  out.topRightCorner<3, 3>() = B + Lk.transpose() * D;
  out.bottomLeftCorner<3, 3>() = CDL;
  out.bottomRightCorner<3, 3>() = D;
  return out;
}

}  // namespace

void GraphPreconditioner::Build(const StiffnessGraph& graph, int target, const std::vector<int>& row_offsets,
                                const std::vector<int>& block_column, const std::vector<int>& upper_offsets,
                                const std::vector<int>& upper_block, const std::vector<int>& upper_row) {
  m_ = graph.points;
  row_offsets_ = &row_offsets;
  block_column_ = &block_column;
  upper_offsets_ = &upper_offsets;
  upper_block_ = &upper_block;
  upper_row_ = &upper_row;
  inverse_.resize(m_);
  partial_.resize(Chunks(m_));
  na_ = 0;
  coarse_ok_ = false;
  if (target <= 1 || m_ < 2 * target) return;
  // Breadth-first growth from seeds in node order, through edges that are not torn.
  agg_.assign(m_, -1);
  std::vector<int> queue;
  for (int seed = 0; seed < m_; ++seed) {
    if (agg_[seed] >= 0) continue;
    const int id = na_++;
    queue.assign(1, seed);
    agg_[seed] = id;
    for (size_t head = 0; head < queue.size() && static_cast<int>(queue.size()) < target; ++head) {
      const int k = queue[head];
      for (int a = graph.offsets[k]; a < graph.offsets[k + 1] && static_cast<int>(queue.size()) < target; ++a) {
        const int l = graph.adjacent[a];
        if (agg_[l] < 0 && graph.weight[graph.adjacent_edge[a]] > 0) {
          agg_[l] = id;
          queue.push_back(l);
        }
      }
    }
  }
  agg_offsets_.assign(na_ + 1, 0);
  for (int k = 0; k < m_; ++k) ++agg_offsets_[agg_[k] + 1];
  for (int a = 0; a < na_; ++a) agg_offsets_[a + 1] += agg_offsets_[a];
  agg_members_.resize(m_);
  std::vector<int> fill(agg_offsets_.begin(), agg_offsets_.end() - 1);
  for (int k = 0; k < m_; ++k) agg_members_[fill[agg_[k]]++] = k;
  // Coarse pattern: (A, B), B <= A, wherever a fine block joins the two aggregates.
  std::vector<std::vector<int>> cols(na_);
  for (int k = 0; k < m_; ++k)
    for (int b = row_offsets[k]; b < row_offsets[k + 1]; ++b) {
      const int A = agg_[k], B = agg_[block_column[b]];
      cols[std::max(A, B)].push_back(std::min(A, B));
    }
  coarse_offsets_.assign(na_ + 1, 0);
  for (int a = 0; a < na_; ++a) {
    std::sort(cols[a].begin(), cols[a].end());
    cols[a].erase(std::unique(cols[a].begin(), cols[a].end()), cols[a].end());
    coarse_offsets_[a + 1] = coarse_offsets_[a] + static_cast<int>(cols[a].size());
  }
  coarse_column_.resize(coarse_offsets_[na_]);
  for (int a = 0; a < na_; ++a) std::copy(cols[a].begin(), cols[a].end(), coarse_column_.begin() + coarse_offsets_[a]);
  std::vector<Eigen::Triplet<double>> entries;
  for (int a = 0; a < na_; ++a)
    for (int b = coarse_offsets_[a]; b < coarse_offsets_[a + 1]; ++b)
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c < 6; ++c)
          if (coarse_column_[b] < a || c <= r) entries.emplace_back(6 * a + r, 6 * coarse_column_[b] + c, 1.0);
  Ac_.resize(6 * na_, 6 * na_);
  Ac_.setFromTriplets(entries.begin(), entries.end());
  Ac_.makeCompressed();
  coarse_blocks_.assign(coarse_column_.size(), Matrix6d::Zero());
  coarse_value_.assign(36 * coarse_column_.size(), -1);
  const int* outer = Ac_.outerIndexPtr();
  const int* inner = Ac_.innerIndexPtr();
  for (int a = 0; a < na_; ++a)
    for (int b = coarse_offsets_[a]; b < coarse_offsets_[a + 1]; ++b)
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c < 6; ++c) {
          if (coarse_column_[b] == a && c > r) continue;
          const int col = 6 * coarse_column_[b] + c, row = 6 * a + r;
          coarse_value_[36 * b + 6 * r + c] =
              static_cast<int>(std::lower_bound(inner + outer[col], inner + outer[col + 1], row) - inner);
        }
  llt_.analyzePattern(Ac_);
  centre_.assign(na_, Vector3d::Zero());
  lever_.assign(m_, Vector3d::Zero());
  rc_.setZero(6 * na_);
  uc_.setZero(6 * na_);
}

void GraphPreconditioner::Centre(const std::vector<Vector3d>& nodes) {
  for (int a = 0; a < na_; ++a) {
    Vector3d sum = Vector3d::Zero();
    for (int p = agg_offsets_[a]; p < agg_offsets_[a + 1]; ++p) sum += nodes[agg_members_[p]];
    centre_[a] = sum / (agg_offsets_[a + 1] - agg_offsets_[a]);
    for (int p = agg_offsets_[a]; p < agg_offsets_[a + 1]; ++p) lever_[agg_members_[p]] = nodes[agg_members_[p]] - centre_[a];
  }
}

void GraphPreconditioner::Factor(const std::vector<Matrix6d>& blocks, const std::vector<int>& diagonal_block) {
#pragma omp parallel for schedule(static)
  for (int k = 0; k < m_; ++k) {
    const Matrix6d& D = blocks[diagonal_block[k]];
    if (!InverseSpd6(D, &inverse_[k])) inverse_[k] = D.diagonal().cwiseMax(1e-12).cwiseInverse().asDiagonal();
  }
  coarse_ok_ = false;
  if (na_ == 0) return;
  const std::vector<int>& ro = *row_offsets_;
  const std::vector<int>& bc = *block_column_;
  const std::vector<int>& uo = *upper_offsets_;
  const std::vector<int>& ub = *upper_block_;
  const std::vector<int>& ur = *upper_row_;
  // Row A of A_c: sum over its nodes k and every block (k, l) with l in an aggregate B <= A.
#pragma omp parallel for schedule(dynamic, 4)
  for (int A = 0; A < na_; ++A) {
    for (int b = coarse_offsets_[A]; b < coarse_offsets_[A + 1]; ++b) coarse_blocks_[b].setZero();
    auto add = [&](int k, int l, const Matrix6d& H) {
      const int B = agg_[l];
      if (B > A) return;
      const auto begin = coarse_column_.begin() + coarse_offsets_[A], end = coarse_column_.begin() + coarse_offsets_[A + 1];
      const int cb = static_cast<int>(std::lower_bound(begin, end, B) - coarse_column_.begin());
      coarse_blocks_[cb] += Prolonged(H, -Skew(lever_[k]), -Skew(lever_[l]));
    };
    for (int p = agg_offsets_[A]; p < agg_offsets_[A + 1]; ++p) {
      const int k = agg_members_[p];
      for (int b = ro[k]; b < ro[k + 1]; ++b) add(k, bc[b], blocks[b]);
      for (int u = uo[k]; u < uo[k + 1]; ++u) add(k, ur[u], blocks[ub[u]].transpose());
    }
  }
  double* values = Ac_.valuePtr();
  const int nb = static_cast<int>(coarse_blocks_.size());
  for (int b = 0; b < nb; ++b)
    for (int rc = 0; rc < 36; ++rc)
      if (coarse_value_[36 * b + rc] >= 0) values[coarse_value_[36 * b + rc]] = coarse_blocks_[b](rc / 6, rc % 6);
  llt_.factorize(Ac_);
  coarse_ok_ = llt_.info() == Eigen::Success;
}

double GraphPreconditioner::Apply(const Eigen::VectorXd& r, Eigen::VectorXd* z_out) {
  Eigen::VectorXd& z = *z_out;
  const int chunks = Chunks(m_);
  if (coarse_ok_) {
#pragma omp for schedule(static)
    for (int a = 0; a < na_; ++a) {
      Vector6d sum = Vector6d::Zero();
      for (int p = agg_offsets_[a]; p < agg_offsets_[a + 1]; ++p) {
        const int k = agg_members_[p];
        const Vector3d rt = r.segment<3>(6 * k + 3);
        sum.head<3>() += r.segment<3>(6 * k) + lever_[k].cross(rt);  // L^T r_t = lever x r_t
        sum.tail<3>() += rt;
      }
      rc_.segment<6>(6 * a) = sum;
    }
#pragma omp single
    uc_ = llt_.solve(rc_);
  }
#pragma omp for schedule(static)
  for (int ch = 0; ch < chunks; ++ch) {
    double dot = 0;
    for (int k = ch * kChunk, end = std::min(m_, (ch + 1) * kChunk); k < end; ++k) {
      Vector6d zk = inverse_[k] * r.segment<6>(6 * k);
      if (coarse_ok_) {
        const int a = agg_[k];
        const Vector3d u_rot = uc_.segment<3>(6 * a);
        zk.head<3>() += u_rot;
        zk.tail<3>() += uc_.segment<3>(6 * a + 3) + u_rot.cross(lever_[k]);
      }
      z.segment<6>(6 * k) = zk;
      dot += r.segment<6>(6 * k).dot(zk);
    }
    partial_[ch] = dot;
  }
  return SumOf(partial_, chunks);
}

}  // namespace cmx
