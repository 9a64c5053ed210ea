#include "registration/nonrigid_icp.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "core/check.h"
#include "core/log.h"
#include "registration/cloud_check.h"
#include "registration/correspondence.h"
#include "registration/deformation_graph.h"
#include "registration/icp_loop.h"
#include "registration/normal_equations.h"
#include "registration/parallel_chunks.h"
#include "registration/pcg.h"
#include "registration/two_level_preconditioner.h"

namespace cmx {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using Eigen::Vector3f;

NonRigidIcpOptions Checked(const NonRigidIcpOptions& o) {
  o.Check();
  return o;
}

StiffnessGraph ModelGraph(const PointCloud& model, const NonRigidIcpOptions& o) {
  CheckRegistrationCloud(model, "non-rigid ICP model");
  return BuildStiffnessGraph(model.points, o, &model.normals);
}

// The Gauss-Newton system as the CG sees it: H's matrix-free product and the preconditioner.
struct NewtonSystem {
  NonRigidNormalEquations& eq;
  TwoLevelPreconditioner& pre;
  const PointCloud& state;
  int n;
  int blocks() const { return n; }
  double Apply(const Eigen::VectorXd& p, const Eigen::VectorXf& pf, Eigen::VectorXd* q) { return eq.Apply(p, pf, q); }
  double Precondition(const Eigen::VectorXd& r, Eigen::VectorXd* z) { return pre.Apply(r, state, z); }
};

}  // namespace

// The parameters (theta), the warp they give, the pairs, and the Levenberg-Marquardt loop;
// the energy's terms, the preconditioner, the CG and the search are their own classes.
struct NonRigidIcp::Impl {
  NonRigidIcpOptions opt;
  StiffnessGraph graph;
  int n = 0;
  int E = 0;
  NonRigidNormalEquations eq;
  TwoLevelPreconditioner pre;
  PcgOptions pcg_options;
  PcgWorkspace pcg;
  CorrespondenceSearch search;

  // Buffers, sized once in the constructor (no allocation per iteration or per frame).
  std::vector<Vector6d> theta;    // current parameters (angles, displacement) about the state points
  std::vector<Vector6d> theta_saved;
  std::vector<Matrix3d> Rbuf;     // rotations for energy evaluation
  bool rbuf_at_theta = false;     // Rbuf holds theta's rotations (the warp reuses them)
  std::vector<double> partial_a, partial_b;
  std::vector<int> corr;
  std::vector<Vector3f> warped, warped_n;
  bool coarse_cut = false;    // aggregates were cut along the start's discontinuities
  std::vector<char> cut;      // per edge
  std::vector<char> torn_edges;       // per edge, set by TearEdges (empty: none torn)
  std::vector<double> weight_untorn;  // the graph's weights before any TearEdges

  Impl(const PointCloud& model, const NonRigidIcpOptions& o) : Impl(ModelGraph(model, Checked(o)), o) {}
  Impl(StiffnessGraph g, const NonRigidIcpOptions& o)
      : opt(Checked(o)),
        graph(std::move(g)),
        n(graph.points),
        E(static_cast<int>(graph.edges())),
        eq(graph, opt),
        search(opt) {
    pcg_options.max_iterations = opt.max_cg_iterations;
    pcg_options.tolerance = opt.cg_tolerance;
    theta.assign(n, Vector6d::Zero());
    theta_saved.resize(n);
    Rbuf.resize(n);
    pre.Resize(n);
    pcg.Resize(n);
    partial_a.resize(Chunks(n));
    partial_b.resize(partial_a.size());
    corr.assign(n, -1);
    warped.resize(n);
    warped_n.resize(n);
    BuildCoarse();
  }

  // Aggregates of the preconditioner's coarse level grow only through edges not marked in
  // `cut` (null: none cut).
  void BuildCoarse(const std::vector<char>* cut_edges = nullptr) {
    coarse_cut = cut_edges != nullptr && cut_edges != &torn_edges;
    pre.BuildAggregates(graph, opt.coarse_cluster_size, cut_edges);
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

  // theta += x, each point's step scaled down to the rotation trust region. Returns the largest
  // displacement change of a point in the step; *max_turn_out its largest rotation [rad].
  double ApplyStep(double* max_turn_out) {
    rbuf_at_theta = false;  // theta moves
    const int chunks = Chunks(n);
    const double max_turn = opt.max_step_rotation_deg * M_PI / 180.0;
#pragma omp parallel for schedule(static)
    for (int ch = 0; ch < chunks; ++ch) {
      double mx = 0, mt = 0;
      const int end = std::min(n, (ch + 1) * kChunk);
      for (int i = ch * kChunk; i < end; ++i) {
        Vector6d dx = pcg.x.segment<6>(6 * i);
        double turn = dx.head<3>().norm();
        if (max_turn > 0 && turn > max_turn) {
          dx *= max_turn / turn;
          turn = max_turn;
        }
        theta[i] += dx;
        const double step = dx.tail<3>().norm();
        mx = std::max(mx, step);
        mt = std::max(mt, turn);
      }
      partial_a[ch] = mx;
      partial_b[ch] = mt;
    }
    double mx = 0, mt = 0;
    for (int ch = 0; ch < chunks; ++ch) {
      mx = std::max(mx, partial_a[ch]);
      mt = std::max(mt, partial_b[ch]);
    }
    *max_turn_out = mt;
    return mx;
  }

  // The loop's steps (registration/icp_loop.h) on this solver's state.
  struct LoopHooks {
    Impl& m;
    const PointCloud& state;
    const PointCloud& frame;
    const std::vector<int>* given_pairs;
    int UpdatePairs() {
      m.ComputeWarp(state);
      const int count = m.search.Update(m.warped, m.warped_n, state, frame, &m.corr);
      return given_pairs ? OverlayPairs(*given_pairs, &m.corr) : count;
    }
    double Linearize(double lm, NonRigidIcpResult* res) {
      Stopwatch sa;
      const double energy = m.eq.Linearize(state, frame, m.corr, m.theta, lm, &m.pre);
      res->seconds_assembly += sa.seconds();
      Stopwatch sk;
      m.pre.Factor(m.graph, m.eq.half_edges(), m.eq.edge_weights(), m.eq.data_blocks(), m.eq.diagonal());
      res->seconds_coarse += sk.seconds();
      return energy;
    }
    PcgResult SolveStep(NonRigidIcpResult* res) {
      Stopwatch sc;
      NewtonSystem system{m.eq, m.pre, state, m.n};
      const PcgResult cg = SolvePcg(system, m.eq.gradient(), m.pcg_options, &m.pcg);
      res->seconds_cg += sc.seconds();
      return cg;
    }
    double TakeStep(NonRigidIteration* it) {
      m.theta_saved = m.theta;
      double max_turn = 0;
      it->max_step = m.ApplyStep(&max_turn);
      it->max_step_rotation_deg = max_turn * 180.0 / M_PI;
      return m.EnergyAt(state, frame, m.corr, m.theta);
    }
    void UndoStep() {
      m.theta = m.theta_saved;
      m.rbuf_at_theta = false;
    }
  };

  // fixed_corr: Solve's pairs for every step; given_pairs: pairs that replace the searched ones
  // where given, in every update (not with fixed_corr).
  NonRigidIcpResult Run(const PointCloud& state, const PointCloud& frame, const std::vector<int>* fixed_corr,
                        const std::vector<Vector6d>& initial, const NonRigidCallback& callback,
                        const std::vector<int>* given_pairs = nullptr) {
    Stopwatch total;
    CheckNonRigidInput(state, n, frame);
    SetInitial(initial);
    if (given_pairs) CheckNonRigidPairs(*given_pairs, n, frame);
    NonRigidIcpResult res;
    if (fixed_corr) {
      CheckNonRigidPairs(*fixed_corr, n, frame);
      corr = *fixed_corr;
    } else {
      Stopwatch sw;
      corr.assign(n, -1);  // indices into the previous frame mean nothing here
      search.Prepare(state, frame);
      res.seconds_index = sw.seconds();
    }
    eq.SetState(state);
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
        const Vector6d d = StiffnessResidual(graph, e, theta, Rbuf[graph.edge_i[e]], Rbuf[graph.edge_j[e]], eq.half_edges()[e]);
        cut[e] = d.cwiseAbs().maxCoeff() > limit || (!torn_edges.empty() && torn_edges[e]) ? 1 : 0;
      }
      Stopwatch sb;
      BuildCoarse(&cut);
      res.seconds_coarse += sb.seconds();
    } else if (coarse_cut) {
      BuildCoarse(torn_edges.empty() ? nullptr : &torn_edges);
    }
    pre.CentreAggregates(state);
    LoopHooks hooks{*this, state, frame, given_pairs};
    const int count = RunIcpLoop(hooks, opt, fixed_corr != nullptr, CountPairs(corr), callback, &res);
    search.Release();
    res.correspondences = count;
    ComputeWarp(state);
    res.energy.push_back(EnergyAt(state, frame, corr, theta));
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


  // E(th); leaves th's rotations in Rbuf (so rbuf_at_theta says whether th is theta).
  double EnergyAt(const PointCloud& state, const PointCloud& frame, const std::vector<int>& cr,
                  const std::vector<Vector6d>& th) {
    rbuf_at_theta = &th == &theta;
    return eq.Energy(state, frame, cr, th, &Rbuf);
  }
};

NonRigidIcp::NonRigidIcp(const PointCloud& model, const NonRigidIcpOptions& options) {
  if (options.node_spacing > 0) {
    graph_ = std::make_unique<DeformationGraphIcp>(model, options);
    graph_points_ = graph_->nodes();
  } else {
    impl_ = std::make_unique<Impl>(model, options);
    graph_points_.resize(impl_->n);
    for (int i = 0; i < impl_->n; ++i) graph_points_[i] = i;
  }
}
NonRigidIcp::NonRigidIcp(StiffnessGraph graph, const NonRigidIcpOptions& options) {
  if (options.node_spacing > 0)
    throw std::invalid_argument("non-rigid ICP: a given graph needs the paper's warp (nonrigid.node_spacing = 0)");
  impl_ = std::make_unique<Impl>(std::move(graph), options);
  graph_points_.resize(impl_->n);
  for (int i = 0; i < impl_->n; ++i) graph_points_[i] = i;
}
NonRigidIcp::~NonRigidIcp() = default;

const NonRigidIcpOptions& NonRigidIcp::options() const { return graph_ ? graph_->options() : impl_->opt; }
void NonRigidIcp::SetCamera(const Camera& camera, int pixel_stride) {
  camera.Check();
  CheckPositive("pixel_stride", pixel_stride);
  if (graph_) {
    graph_->SetCamera(camera, pixel_stride);
  } else {
    impl_->search.SetCamera(camera, pixel_stride);
  }
}
void NonRigidIcp::TearEdges(const std::vector<char>& torn) {
  if (graph_) return graph_->TearEdges(torn);
  Impl& m = *impl_;
  if (TearGraphEdges(torn, &m.graph, &m.weight_untorn, &m.torn_edges)) m.BuildCoarse(&m.torn_edges);
}
const StiffnessGraph& NonRigidIcp::graph() const { return graph_ ? graph_->graph() : impl_->graph; }
const std::vector<int>& NonRigidIcp::aggregates() const {
  static const std::vector<int> none;
  return graph_ ? none : impl_->pre.aggregates();
}

NonRigidIcpResult NonRigidIcp::Register(const PointCloud& state, const PointCloud& frame,
                                        const std::vector<Vector6d>& initial, const NonRigidCallback& callback) {
  if (graph_) return graph_->Run(state, frame, nullptr, initial, callback, nullptr);
  return impl_->Run(state, frame, nullptr, initial, callback);
}

NonRigidIcpResult NonRigidIcp::RegisterWithPairs(const PointCloud& state, const PointCloud& frame,
                                                const std::vector<int>& given_pairs,
                                                const std::vector<Vector6d>& initial, const NonRigidCallback& callback) {
  if (graph_) return graph_->Run(state, frame, nullptr, initial, callback, &given_pairs);
  return impl_->Run(state, frame, nullptr, initial, callback, &given_pairs);
}

NonRigidIcpResult NonRigidIcp::Solve(const PointCloud& state, const PointCloud& frame,
                                     const std::vector<int>& correspondence, const std::vector<Vector6d>& initial,
                                     const NonRigidCallback& callback) {
  if (graph_) return graph_->Run(state, frame, &correspondence, initial, callback, nullptr);
  return impl_->Run(state, frame, &correspondence, initial, callback);
}

double NonRigidIcp::Energy(const PointCloud& state, const PointCloud& frame, const std::vector<int>& correspondence,
                           const std::vector<Vector6d>& parameters) const {
  if (graph_) return graph_->Energy(state, frame, correspondence, parameters);
  CheckNonRigidInput(state, impl_->n, frame);
  CheckNonRigidPairs(correspondence, impl_->n, frame);
  if (static_cast<int>(parameters.size()) != impl_->n) {
    throw std::invalid_argument("non-rigid ICP energy: " + std::to_string(parameters.size()) + " parameter vectors for " +
                                std::to_string(impl_->n) + " points");
  }
  impl_->eq.SetState(state);
  return impl_->EnergyAt(state, frame, correspondence, parameters);
}

NonRigidIcpResult RegisterNonRigid(const PointCloud& model, const PointCloud& frame, const NonRigidIcpOptions& options,
                                   const NonRigidCallback& callback) {
  NonRigidIcp icp(model, options);
  return icp.Register(model, frame, {}, callback);
}

}  // namespace cmx
