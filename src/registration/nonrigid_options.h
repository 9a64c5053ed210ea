#pragma once
// Options of the non-rigid ICP (registration/nonrigid_icp.h): the paper's energy, the stiffness
// graph, the correspondence tests and the solver. The tracker's own are TrackerOptions.
#include <string>

namespace cmx {

/// Bound of correspondence_candidates (the search's stack buffers).
constexpr int kMaxCorrespondenceCandidates = 32;

struct NonRigidIcpOptions {
  // The paper's energy.
  double point_to_point_weight = 0.1;  ///< w_point: weight of the point-to-point term
  double stiffness_weight = 200.0;     ///< w_stiff: weight of the stiffness term
  double huber_delta = 1e-4;           ///< delta of the Huber loss on parameter differences [rad | m]
  // Stiffness graph: fixed, built once on the frame-0 model.
  int neighbours = 6;              ///< k of the kNN graph on the model
  double sigma_reg = 0.02;         ///< radial extent of the stiffness weights w_ij [m]
  double neighbour_radius = 0.06;  ///< graph edges longer than this are dropped [m]
  /// Graph edges across a concave crease sharper than this are dropped (0 = keep all) [deg].
  /// Where one object rests on another (a pitcher on a table) the surfaces meet in a concave
  /// crease; an object's own edges are mostly convex (n_j - n_i).(x_j - x_i) > 0.
  double concave_crease_deg = 30;
  /// Deformation-graph mode (registration/deformation_graph.h): one 6DOF node per voxel of this
  /// edge, every point moved by a blend of its nearest nodes, the stiffness term between nodes;
  /// 0 = one transform per point, the paper [m].
  double node_spacing = 0;
  /// Graph mode: conjugate-gradient iterations per Gauss-Newton step (its unknowns are few, so
  /// each iteration is cheap; the stiff node graph needs more of them than the paper mode's).
  int node_cg_iterations = 30;
  // Correspondences: each warped model point -> the closest of its nearest frame points that
  // passes the distance, normal and colour tests (and the visibility test with a camera).
  double max_distance = 0.03;         ///< reject pairs farther apart than this [m]
  double max_normal_angle_deg = 60;   ///< reject pairs whose normals differ by more [deg]
  double max_color_difference = 0.05; ///< reject pairs whose colours differ by more (Euclidean, in color_space); >= 1.8 = off
  /// "rgb": RGB in [0, 1]; "chromaticity": rgb / (r + g + b), blind to shading (a door turning
  /// away from the light darkens by 0.2-0.3 in RGB but keeps its chromaticity).
  std::string color_space = "chromaticity";
  /// Nearest neighbours examined per model point when the nearest fails the normal or colour
  /// test: the closest that passes is its pair, not nothing (drawer at 320x240: object EPE
  /// 4.3 -> 0.7 mm). 1 = the nearest or nothing.
  int correspondence_candidates = 8;
  /// Visibility (needs SetCamera): a warped model point whose pixel shows a frame surface more
  /// than this much closer is occluded (the hand in front of the handle) and gets no pair, as
  /// does a point outside the image; 0 = off [m].
  double occlusion_margin = 0.02;
  // Solver.
  int max_icp_iterations = 5;        ///< correspondence updates per frame
  int gauss_newton_iterations = 1;   ///< Gauss-Newton steps per correspondence update
  int max_cg_iterations = 10;        ///< conjugate-gradient iterations per Gauss-Newton step
  double cg_tolerance = 1e-3;        ///< CG stops at this residual relative to the right-hand side
  double convergence_threshold = 1e-4;  ///< stop when no point moves more than this in a step [m]
  /// Also stop when a step changes E by less than this fraction of E (0 = off). On noisy depth
  /// some point always moves more than convergence_threshold (its pair flips between noisy
  /// neighbours), so that test alone never holds; the energy says when the rest is noise.
  double convergence_energy_ratio = 1e-3;
  /// Trust region per point: a step that turns a point by more than this is scaled down to it
  /// (0 = off) [deg]. The Gauss-Newton matrix is linearized at zero angle; points that only a
  /// few graph edges constrain (no pair, at a silhouette) took 30-330 deg steps there, which
  /// raised E and got the whole step undone.
  double max_step_rotation_deg = 5;
  double damping = 1e-6;             ///< added to the diagonal of the normal equations (keeps them definite)
  /// Levenberg-Marquardt: lambda * I is added to the Gauss-Newton matrix; a step that raises E
  /// is undone and lambda multiplied by 5, an accepted one divides lambda by 3.
  double lm_lambda = 1e-4;
  /// Two-level preconditioner: block-Jacobi plus an exact solve on aggregates of about this many
  /// graph-connected points (one shared 6D increment each); 0 = block-Jacobi only.
  int coarse_cluster_size = 64;
  template <class F>
  void ForEachField(F&& f) {
    f("point_to_point_weight", point_to_point_weight, "w_point, point-to-point weight (paper 0.1)");
    f("stiffness_weight", stiffness_weight, "w_stiff, stiffness weight (paper 200)");
    f("huber_delta", huber_delta, "Huber delta of the stiffness term [rad | m] (paper 1e-4)");
    f("neighbours", neighbours, "k of the fixed kNN stiffness graph on the frame-0 model");
    f("sigma_reg", sigma_reg, "stiffness weight radius sigma_reg [m]");
    f("neighbour_radius", neighbour_radius, "drop graph edges longer than this [m]");
    f("concave_crease_deg", concave_crease_deg, "drop graph edges across concave creases sharper than this (0 = off) [deg]");
    f("node_spacing", node_spacing, "deformation-graph mode: one node per voxel of this edge moves the points near it (0 = a transform per point, the paper) [m]");
    f("node_cg_iterations", node_cg_iterations, "graph mode: conjugate-gradient iterations per Gauss-Newton step");
    f("max_distance", max_distance, "correspondence rejection distance [m]");
    f("max_normal_angle_deg", max_normal_angle_deg, "correspondence rejection normal angle [deg]");
    f("max_color_difference", max_color_difference, "correspondence rejection colour distance in color_space (>= 1.8 off)");
    f("color_space", color_space, "colour compared by the rejection: rgb | chromaticity");
    f("correspondence_candidates", correspondence_candidates, "nearest frame points examined per model point; the closest compatible one pairs");
    f("occlusion_margin", occlusion_margin, "a model point is occluded when the frame is this much closer at its pixel (0 = off) [m]");
    f("max_icp_iterations", max_icp_iterations, "correspondence updates per frame");
    f("gauss_newton_iterations", gauss_newton_iterations, "Gauss-Newton steps per correspondence update");
    f("max_cg_iterations", max_cg_iterations, "conjugate-gradient iterations per Gauss-Newton step");
    f("cg_tolerance", cg_tolerance, "CG relative residual at which it stops");
    f("convergence_threshold", convergence_threshold, "stop when no point moves more than this in a step [m]");
    f("convergence_energy_ratio", convergence_energy_ratio, "also stop when a step changes E by less than this fraction of E (0 = off)");
    f("max_step_rotation_deg", max_step_rotation_deg, "per point, a step turning it by more is scaled down to this (0 = off) [deg]");
    f("damping", damping, "diagonal added to the normal equations");
    f("lm_lambda", lm_lambda, "initial Levenberg-Marquardt damping added to the diagonal (0 = plain Gauss-Newton until a step fails)");
    f("coarse_cluster_size", coarse_cluster_size, "points per aggregate of the coarse CG preconditioner level (0 = block-Jacobi only)");
  }
  void Check() const;
};

}  // namespace cmx
