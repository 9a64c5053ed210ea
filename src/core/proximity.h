#pragma once
// The proximity graph of a point set (an edge where two points are closer than a threshold):
// its connected components and region growing over it. Used by the actor segmentation and the
// contact detection.
#include <Eigen/Core>
#include <vector>

namespace cmx {

/// Connected components of the proximity graph (edge when |p_i - p_j| < threshold), numbered by
/// decreasing size (ties by lowest point index). Returns the component id per point.
std::vector<int> ProximityComponents(const std::vector<Eigen::Vector3f>& points, double threshold,
                                     std::vector<int>* sizes = nullptr);
/// Region growing from a seed over the same graph: the model indices reached, ascending.
std::vector<int> GrowRegion(const std::vector<Eigen::Vector3f>& points, int seed, double threshold);

}  // namespace cmx
