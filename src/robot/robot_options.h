#pragma once
// Options of the robot stage ("robot.key"): handle detection, grasp primitive, articulation
// model and the robot-ready exports (paper §5). Defaults are for the synthetic standard scenes
// (handle bars 1-2 cm thick standing 3-6 cm off a door / drawer front) and hold with kinect noise.
#include <string>

namespace cmx {

struct RobotOptions {
  unsigned long seed = 1;                 ///< seed of every RANSAC draw in this stage

  // Handle detection (§5.1.1).
  std::string handle_rule = "auto";       ///< "auto" | "plane" (plane outliers) | "near_contact"
  double plane_distance_threshold = 0.006;  ///< plane inlier distance, at least (widened with the noise) [m]
  int plane_iterations = 500;             ///< plane RANSAC iterations
  int plane_max_points = 5000;            ///< plane hypotheses are scored on a seeded subset of this size
  double planar_min_inlier_fraction = 0.5;  ///< auto: plane rule if this share of the segment is on the plane
  double off_plane_min_distance = 0.012;  ///< handle candidates stand at least this far (and 3 noise sigmas) in front of the plane [m]
  double off_plane_max_distance = 0.15;   ///< ... and at most this far [m]
  double cluster_tolerance = 0.015;       ///< Euclidean clustering of handle candidates: neighbour distance [m]
  int min_handle_points = 15;             ///< fewer candidate / cylinder points than this: no handle
  double contact_radius = 0.08;           ///< plane rule: the handle cluster must come this close to the contact point [m]
  double near_contact_radius = 0.06;      ///< near_contact rule: points within this radius of the contact [m]
  double cylinder_distance_threshold = 0.004;  ///< cylinder inlier distance, at least (widened with the noise) [m]
  double noise_factor = 2.5;              ///< plane / cylinder thresholds and joint tolerances widen to this many estimated noise sigmas (0 = fixed)
  double cylinder_normal_weight = 0.02;   ///< weight of the normal angle [rad] against the distance [m] in PCL's RANSAC score [0, 1]
  int cylinder_iterations = 1000;         ///< cylinder RANSAC iterations
  double cylinder_min_radius = 0.004;     ///< grasp primitive radius lower limit [m]
  double cylinder_max_radius = 0.04;      ///< grasp primitive radius upper limit [m]
  double cylinder_min_inlier_fraction = 0.3;  ///< fewer inliers (share of the candidates): no handle
  bool refine_cylinder = true;            ///< refine the RANSAC cylinder with Ceres (robust loss)
  double length_percentile = 1.0;         ///< handle length = percentile range of inlier projections [%]
  bool require_handle = false;            ///< AnalyzeInteraction throws when no handle is found (else reports it)
  double dense_radius = 0.015;            ///< with a dense cloud: its points this close to the segment are used [m]

  // Articulation model.
  int min_frames = 5;                     ///< fewer frames (after trimming) is an error
  int trim_frames = 1;                    ///< frames left out of the fit at each end (noisy contact start/end)
  double outlier_sigma = 3.0;             ///< robust refit: frames beyond this many robust sigmas are outliers
  double position_tolerance = 0.015;      ///< rms residual at the contact point a joint may have [m]
  double rotation_tolerance_deg = 3.0;    ///< rms rotation residual a joint may have [deg]
  double prismatic_max_rotation_deg = 5.0;  ///< a slide rotates less than this [deg]
  double min_motion = 0.005;              ///< less motion of the contact point than this: no joint [m]
  int range_smoothing = 5;                ///< moving-median window for the joint range and the model path [frames, 1 = off]

  // Exports.
  double approach_distance = 0.10;        ///< pre-grasp stand-off along the approach direction [m]

  template <class F>
  void ForEachField(F&& f) {
    f("seed", seed, "seed of the RANSAC draws");
    f("handle_rule", handle_rule, "handle detection rule: auto | plane | near_contact");
    f("plane_distance_threshold", plane_distance_threshold, "plane inlier distance, lower bound [m]");
    f("plane_iterations", plane_iterations, "plane RANSAC iterations");
    f("plane_max_points", plane_max_points, "score plane hypotheses on at most this many points");
    f("planar_min_inlier_fraction", planar_min_inlier_fraction, "auto rule: min plane inlier share for the plane rule [0,1]");
    f("off_plane_min_distance", off_plane_min_distance, "handle candidates: min distance in front of the plane [m]");
    f("off_plane_max_distance", off_plane_max_distance, "handle candidates: max distance in front of the plane [m]");
    f("cluster_tolerance", cluster_tolerance, "handle clustering neighbour distance [m]");
    f("min_handle_points", min_handle_points, "min handle candidate / cylinder points");
    f("contact_radius", contact_radius, "plane rule: max distance of the handle cluster to the contact [m]");
    f("near_contact_radius", near_contact_radius, "near_contact rule: neighbourhood radius of the contact [m]");
    f("cylinder_distance_threshold", cylinder_distance_threshold, "cylinder inlier distance, lower bound [m]");
    f("noise_factor", noise_factor, "plane / cylinder thresholds and joint tolerances widen to this many noise sigmas (0 = fixed)");
    f("cylinder_normal_weight", cylinder_normal_weight, "cylinder distance: weight of the normal angle [0,1]");
    f("cylinder_iterations", cylinder_iterations, "cylinder RANSAC iterations");
    f("cylinder_min_radius", cylinder_min_radius, "grasp primitive min radius [m]");
    f("cylinder_max_radius", cylinder_max_radius, "grasp primitive max radius [m]");
    f("cylinder_min_inlier_fraction", cylinder_min_inlier_fraction, "min cylinder inlier share of the candidates [0,1]");
    f("refine_cylinder", refine_cylinder, "refine the cylinder with Ceres");
    f("length_percentile", length_percentile, "handle length from this percentile range of projections [%]");
    f("require_handle", require_handle, "fail the interaction when no handle is found");
    f("dense_radius", dense_radius, "dense cloud points within this of the segment are used [m]");
    f("min_frames", min_frames, "min frames for the articulation fit");
    f("trim_frames", trim_frames, "frames left out at each end of the interaction");
    f("outlier_sigma", outlier_sigma, "robust refit threshold [robust sigmas]");
    f("position_tolerance", position_tolerance, "joint rms residual at the contact point [m]");
    f("rotation_tolerance_deg", rotation_tolerance_deg, "joint rms rotation residual [deg]");
    f("prismatic_max_rotation_deg", prismatic_max_rotation_deg, "max rotation of a slide [deg]");
    f("min_motion", min_motion, "min motion of the contact point for a joint [m]");
    f("range_smoothing", range_smoothing, "moving-median window for the joint range and model path [frames]");
    f("approach_distance", approach_distance, "pre-grasp stand-off [m]");
  }
  void Check() const;
};

}  // namespace cmx
