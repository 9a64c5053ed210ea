#pragma once
// A model that grows (beyond the paper; DynamicFusion-class model updating): surfaces that a
// frame sees and the tracked model lacks (a handle coming into view, the side of a hand that
// turns, the table behind a hand that moved) join the model as new points from that frame on.
// Their rows before it are carried back by the motion of their nearest model points.
#include <Eigen/Geometry>
#include <array>
#include <vector>

#include "core/point_cloud.h"
#include "core/trajectories.h"

namespace cmx {

struct GrowthOptions {
  double distance = 0.02;  ///< frame points farther than this from every model point are unexplained [m]
  double spacing = 0.01;   ///< at most one new point per voxel of this edge [m]
  int min_points = 30;     ///< an unexplained surface has at least this many pixel-connected frame points
  /// Neighbouring pixels continue one surface when their chromaticities (correspondence.h) differ
  /// by at most this (largest channel), besides lying within `distance`; a hand that grasps a
  /// pitcher touches it in depth but not in colour. 0 = depth alone.
  double max_color_difference = 0.05;
};

/// The model points nearest a new point when it appears (nearest first): they carry its rows
/// before then.
constexpr int kGrowthAnchors = 6;
using GrowthAnchors = std::array<int, kGrowthAnchors>;

struct UnexplainedPoints {
  std::vector<int> frame_points;       ///< indices into the frame, increasing
  std::vector<GrowthAnchors> anchors;  ///< per such point, its nearest points of the state
};

/// The first `frame_points` points of `frame` (later points, e.g. appended flow targets, are not
/// the frame's) that `state` lacks: farther than options.distance from every state point, in
/// sets connected through 4-neighbouring pixels of the frame's pixel step that continue one
/// surface (closer than options.distance in 3D, colours alike), of at least options.min_points points; one per options.spacing
/// voxel, at most max_points of them (the lowest frame indices).
UnexplainedPoints FindUnexplainedPoints(const PointCloud& state, const PointCloud& frame, int frame_points,
                                        const GrowthOptions& options, int max_points);

/// The rows before each point's first row (`first_rows`, per point; anchors[i - first_grown] of
/// point i >= first_grown, whose anchors are points of lower index that exist at its first row):
/// per earlier row r, the rigid motion that best carries its anchors' positions at its first row
/// to theirs at r (least squares; their mean translation when they are collinear) applied to it.
/// Normals (one per point at its first row; may be null) are rotated into row 0 the same way.
void CarryBackGrownPoints(const std::vector<int>& first_rows, int first_grown, const std::vector<GrowthAnchors>& anchors,
                          PointTrajectories* trajectories, std::vector<Eigen::Vector3f>* row0_normals);

}  // namespace cmx
