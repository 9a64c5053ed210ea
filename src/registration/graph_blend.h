#pragma once
// The deformation graph's blend (registration/deformation_graph.h): which nodes move each model
// point and by how much, fixed at frame 0. A point blends its nearest node whose normal is
// within 60 degrees of its own, then up to three more of the nearest such nodes that a graph
// edge joins to that one (none across a concave crease, so a pitcher's bottom does not follow
// the table's nodes), with Gaussian weights in the node spacing.
#include <array>
#include <vector>

#include "core/point_cloud.h"
#include "registration/stiffness_graph.h"

namespace cmx {

constexpr int kBlendNodes = 4;  ///< nodes blended per point

struct NodeBlend {
  /// Per point its nodes (unused slots repeat the first, with weight 0) and their weights (sum 1).
  std::vector<std::array<int, kBlendNodes>> node;
  std::vector<std::array<double, kBlendNodes>> weight;
  /// Per node the (point, slot) pairs it moves at frame 0, in increasing point order.
  std::vector<int> moved_offsets;
  std::vector<std::array<int, 2>> moved;

  /// The blend of `model`'s points on the nodes `nodes` (their points, normals and graph).
  static NodeBlend Build(const PointCloud& model, const PointCloud& nodes, const StiffnessGraph& graph, double spacing);
  /// A torn edge also cuts the blend: each point drops the nodes that a torn edge (one flag per
  /// graph edge) separates from its first node, e.g. a wall point by a hinge stops following
  /// the door's nodes; the others' weights are scaled back to sum 1.
  void Cut(const StiffnessGraph& graph, const std::vector<char>& torn);

 private:
  std::vector<std::array<double, kBlendNodes>> untorn_;  // frame 0's weights
};

}  // namespace cmx
