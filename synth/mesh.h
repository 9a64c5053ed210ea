#pragma once
// Procedural triangle meshes in a part's own frame (metres), and exact mesh-to-mesh distance.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <vector>

namespace cmx::synth {

struct TriMesh {
  std::vector<Eigen::Vector3f> vertices;  ///< part frame [m]
  std::vector<Eigen::Vector3f> normals;   ///< per vertex, unit (smooth shading)
  std::vector<Eigen::Vector3i> triangles; ///< counter-clockwise seen from outside

  /// Appends `other` moved by T (vertices and normals).
  void Append(const TriMesh& other, const Eigen::Isometry3f& T = Eigen::Isometry3f::Identity());
  Eigen::AlignedBox3f Bounds() const;
};

/// Axis-aligned box of the given full size, centred at the origin (flat-shaded: 24 vertices).
TriMesh MakeBox(const Eigen::Vector3f& size);
/// Box given by its min and max corner.
TriMesh MakeBoxMinMax(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi);
/// Frustum along +z from z = 0 (radius r0) to z = length (radius r1), closed by flat caps.
TriMesh MakeCylinder(float r0, float r1, float length, int segments, bool caps = true);
TriMesh MakeSphere(float radius, int segments);
/// Surface of revolution about +z of a profile (radius, z), bottom to top; closes the bottom
/// and top with flat discs when the end radius is > 0.
TriMesh MakeRevolution(const std::vector<Eigen::Vector2f>& profile, int segments);
/// Cylinder between two points (with spherical caps when `round_ends`).
TriMesh MakeRod(const Eigen::Vector3f& a, const Eigen::Vector3f& b, float radius, int segments, bool round_ends);

struct MeshDistance {
  double distance = 0;         ///< minimum distance [m] (0 when touching)
  Eigen::Vector3d point_a{0, 0, 0};  ///< closest point on mesh a (frame given by T_a)
  Eigen::Vector3d point_b{0, 0, 0};
  bool exact = true;           ///< false: the meshes' boxes are farther apart than the cutoff and
                               ///< `distance` is that box distance (a lower bound)
};
/// Exact minimum distance between two triangle meshes placed by T_a and T_b (triangle-triangle:
/// vertex-triangle and edge-edge pairs; intersecting meshes report their closest non-crossing
/// pairs, i.e. an upper bound). Deterministic.
MeshDistance MinDistance(const TriMesh& a, const Eigen::Isometry3d& T_a, const TriMesh& b, const Eigen::Isometry3d& T_b,
                         double cutoff = std::numeric_limits<double>::infinity());

/// Centre of the contact patch: mesh a's surface, sampled every `spacing` (area-weighted), where
/// it is within `limit` of mesh b; the mean of those samples' midpoints with their closest
/// points on b. A palm flat against a bar is equally close all along it, so the single closest
/// pair of MinDistance lands anywhere on the grip; this centre does not. False when no sample
/// is within the limit. Deterministic.
bool ContactPatchCentre(const TriMesh& a, const Eigen::Isometry3d& T_a, const TriMesh& b, const Eigen::Isometry3d& T_b,
                        double limit, double spacing, Eigen::Vector3d* centre);

}  // namespace cmx::synth
