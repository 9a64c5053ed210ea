#pragma once
// What a registration (rigid or non-rigid ICP) requires of its clouds.
#include <vector>

#include "core/point_cloud.h"

namespace cmx {

/// Throws std::invalid_argument naming `what` when a cloud cannot be registered: empty, fewer
/// than 3 points, non-finite values, zero normals, or all points on one line.
void CheckRegistrationCloud(const PointCloud& cloud, const char* what);

/// The non-rigid ICP's inputs (both warps): the model's state has the model's `points` points
/// and both clouds can be registered.
void CheckNonRigidInput(const PointCloud& state, int points, const PointCloud& frame);
/// Pairs of the non-rigid ICP: one frame index per model point (`points`), -1 = none.
void CheckNonRigidPairs(const std::vector<int>& pairs, int points, const PointCloud& frame);

}  // namespace cmx
