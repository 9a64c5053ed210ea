#pragma once
// One point per voxel of a grid: the subsets of the model that the coarse level
// (registration/coarse_level.h) registers and that the deformation graph
// (registration/deformation_graph.h) takes as its nodes.
#include <Eigen/Core>
#include <vector>

namespace cmx {

/// Per voxel of edge `voxel` [m], the index of the point nearest the voxel's centroid (ties: the
/// lower index); in increasing index.
std::vector<int> VoxelSubset(const std::vector<Eigen::Vector3f>& points, double voxel);

}  // namespace cmx
