#pragma once
// Preconditioned conjugate gradient on a symmetric positive definite system of 6-blocks,
// deterministic on any thread count (chunked reductions, registration/parallel_chunks.h).
// The whole solve is one OpenMP parallel region: the system's product and preconditioner are
// called by every thread and share the work with orphaned `omp for` loops (a fork and a join
// per step cost more than the steps' barriers). A System provides
//   int blocks() const;                                        // n: the unknowns are 6n
//   double Apply(const VectorXd& p, const VectorXf& pf, VectorXd* q);  // q = A p, returns p . q
//   double Precondition(const VectorXd& r, VectorXd* z);                // z = M^-1 r, returns r . z
// both returning the same value on every thread; pf is p in float, for a bandwidth-bound product.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <vector>

#include "registration/parallel_chunks.h"

namespace cmx {

struct PcgOptions {
  int max_iterations = 10;
  double tolerance = 1e-3;  ///< stop at |r| <= tolerance |b|
};

/// The solver's vectors, sized once for n blocks.
struct PcgWorkspace {
  Eigen::VectorXd x, r, z, p, q;  // 6n each
  Eigen::VectorXf pf;             // p in float
  std::vector<double> partial;
  void Resize(int blocks) {
    for (Eigen::VectorXd* v : {&x, &r, &z, &p, &q}) v->setZero(6 * static_cast<Eigen::Index>(blocks));
    pf.setZero(6 * static_cast<Eigen::Index>(blocks));
    partial.resize(Chunks(blocks));
  }
};

struct PcgResult {
  int iterations = 0;
  double relative_residual = 0;  ///< |r| / |b| at exit (0 when b = 0)
};

/// Solves A x = -g from x = 0 into w->x (g: the gradient of a quadratic model, 6n). Every
/// thread takes the same branches (the same sums), so the loop needs no extra barrier.
template <class System>
PcgResult SolvePcg(System& system, const Eigen::VectorXd& g, const PcgOptions& options, PcgWorkspace* w) {
  const int n = system.blocks();
  const int chunks = Chunks(n);
  Eigen::VectorXd &x = w->x, &r = w->r, &z = w->z, &p = w->p, &q = w->q;
  Eigen::VectorXf& pf = w->pf;
  std::vector<double>& partial = w->partial;
  PcgResult out;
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
      partial[ch] = sb;
    }
    const double bnorm = std::sqrt(SumOf(partial, chunks));
    if (bnorm > 0) {
      double rz = system.Precondition(r, &z);
#pragma omp for schedule(static)
      for (int i = 0; i < n; ++i) {
        p.segment<6>(6 * i) = z.segment<6>(6 * i);
        pf.segment<6>(6 * i) = p.segment<6>(6 * i).template cast<float>();
      }
      const double tol = options.tolerance * bnorm;
      double rnorm = bnorm;
      int it = 0;
      while (it < options.max_iterations) {
        const double pq = system.Apply(p, pf, &q);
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
          partial[ch] = sr;
        }
        ++it;
        rnorm = std::sqrt(SumOf(partial, chunks));
        if (rnorm <= tol) break;
        const double rz_new = system.Precondition(r, &z);
        const double beta = rz_new / rz;
        rz = rz_new;
#pragma omp for schedule(static)
        for (int i = 0; i < n; ++i) {
          p.segment<6>(6 * i) = z.segment<6>(6 * i) + beta * p.segment<6>(6 * i);
          pf.segment<6>(6 * i) = p.segment<6>(6 * i).template cast<float>();
        }
      }
#pragma omp master
      {
        out.iterations = it;
        out.relative_residual = rnorm / bnorm;
      }
    }
  }
  return out;
}

}  // namespace cmx
