#pragma once
// The non-rigid ICP's outer loop, shared by the paper's per-point warp (nonrigid_icp.cpp) and
// the deformation graph (deformation_graph.cpp): correspondence updates up to
// max_icp_iterations, each followed by gauss_newton_iterations Levenberg-Marquardt steps. A step
// that raises E is undone and lambda multiplied by 5 (at least 1e-6), an accepted one divides it
// by 3; the loop stops when a step moves no point by more than convergence_threshold or changes
// E by less than convergence_energy_ratio of E, or when lambda passes 1e8. A Solver provides
//   int UpdatePairs();                               // warp its state, pair it; the pair count
//   double Linearize(double lm, NonRigidIcpResult*); // E now; assembles the step's system
//   PcgResult SolveStep(NonRigidIcpResult*);         // solves it
//   double TakeStep(NonRigidIteration*);             // saves and steps the parameters (sets
//                                                    // max_step, max_step_rotation_deg);
//                                                    // E after the step
//   void UndoStep();                                 // back to the saved parameters
// Linearize and SolveStep add their own time to the result's phases.
#include <algorithm>
#include <cmath>

#include "core/log.h"
#include "registration/nonrigid_icp.h"
#include "registration/pcg.h"

namespace cmx {

/// Runs the loop from `count` pairs (fixed_pairs: the solver's pairs stay, no updates); fills
/// the result's counters, energies and iterations and returns the pairs of the last step.
template <class Solver>
int RunIcpLoop(Solver& s, const NonRigidIcpOptions& opt, bool fixed_pairs, int count,
               const NonRigidCallback& callback, NonRigidIcpResult* res) {
  double lm = opt.lm_lambda;
  int step = 0;
  for (int icp = 0; icp < opt.max_icp_iterations && !res->converged; ++icp) {
    if (!fixed_pairs) {
      Stopwatch sw;
      count = s.UpdatePairs();
      res->seconds_correspondences += sw.seconds();
    }
    res->icp_iterations = icp + 1;
    if (count == 0) break;  // nothing to pull on: keep the start
    for (int gn = 0; gn < opt.gauss_newton_iterations; ++gn) {
      NonRigidIteration it;
      it.icp_iteration = icp;
      it.gauss_newton_iteration = step++;
      it.correspondences = count;
      it.lm_lambda = lm;
      it.energy = s.Linearize(lm, res);
      const PcgResult cg = s.SolveStep(res);
      it.cg_iterations = cg.iterations;
      it.cg_relative_residual = cg.relative_residual;
      Stopwatch se;
      it.energy_after = s.TakeStep(&it);
      res->seconds_assembly += se.seconds();
      if (!std::isfinite(it.energy_after) || it.energy_after > it.energy) {
        s.UndoStep();  // the linear model was wrong over this step: damp harder
        it.accepted = false;
        lm = std::max(lm * 5.0, 1e-6);
      } else {
        lm = lm / 3.0;
      }
      res->energy.push_back(it.energy);
      res->iterations.push_back(it);
      res->cg_iterations += it.cg_iterations;
      res->cg_relative_residual = it.cg_relative_residual;
      res->gauss_newton_iterations = step;
      if (callback) callback(it);
      // Converged: no point moves (accepted, or even tiny steps raise E: at the minimum within
      // rounding), or the step changes E by a negligible fraction, either way.
      const bool negligible_change = std::abs(it.energy - it.energy_after) < opt.convergence_energy_ratio * it.energy;
      if (it.max_step < opt.convergence_threshold || negligible_change) {
        res->converged = true;
        break;
      }
      if (lm > 1e8) break;  // no descent found
    }
  }
  return count;
}

}  // namespace cmx
