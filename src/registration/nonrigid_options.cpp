#include "registration/nonrigid_options.h"

#include <stdexcept>

#include "core/check.h"

namespace cmx {

void NonRigidIcpOptions::Check() const {
  CheckRange("nonrigid.point_to_point_weight", point_to_point_weight, 0.0, 1e6);
  CheckRange("nonrigid.stiffness_weight", stiffness_weight, 0.0, 1e6);
  CheckPositiveUpTo("nonrigid.huber_delta", huber_delta, 1.0);
  CheckRange("nonrigid.neighbours", neighbours, 1, 64);
  CheckPositiveUpTo("nonrigid.sigma_reg", sigma_reg, 1.0);
  CheckPositiveUpTo("nonrigid.neighbour_radius", neighbour_radius, 0.5);
  CheckRange("nonrigid.concave_crease_deg", concave_crease_deg, 0.0, 180.0);
  if (node_spacing != 0) CheckRange("nonrigid.node_spacing", node_spacing, 0.002, 0.5);
  CheckRange("nonrigid.node_cg_iterations", node_cg_iterations, 1, 100000);
  CheckPositiveUpTo("nonrigid.max_distance", max_distance, 1.0);
  CheckRange("nonrigid.correspondence_candidates", correspondence_candidates, 1, kMaxCorrespondenceCandidates);
  CheckRange("nonrigid.occlusion_margin", occlusion_margin, 0.0, 10.0);
  CheckRange("nonrigid.max_normal_angle_deg", max_normal_angle_deg, 0.0, 180.0);
  CheckRange("nonrigid.max_color_difference", max_color_difference, 0.0, 2.0);
  if (color_space != "rgb" && color_space != "chromaticity")
    throw std::invalid_argument("nonrigid.color_space must be rgb or chromaticity, got '" + color_space + "'");
  CheckRange("nonrigid.max_icp_iterations", max_icp_iterations, 1, 1000);
  CheckRange("nonrigid.gauss_newton_iterations", gauss_newton_iterations, 1, 100);
  CheckRange("nonrigid.max_cg_iterations", max_cg_iterations, 1, 100000);
  CheckRange("nonrigid.cg_tolerance", cg_tolerance, 1e-12, 1.0);
  CheckRange("nonrigid.convergence_threshold", convergence_threshold, 0.0, 1.0);
  CheckRange("nonrigid.convergence_energy_ratio", convergence_energy_ratio, 0.0, 1.0);
  CheckRange("nonrigid.max_step_rotation_deg", max_step_rotation_deg, 0.0, 180.0);
  CheckRange("nonrigid.damping", damping, 0.0, 1e6);
  CheckRange("nonrigid.lm_lambda", lm_lambda, 0.0, 1e6);
  CheckRange("nonrigid.coarse_cluster_size", coarse_cluster_size, 0, 1000000);
}

}  // namespace cmx
