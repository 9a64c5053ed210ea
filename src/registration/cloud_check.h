#pragma once
// What a registration (rigid or non-rigid ICP) requires of its clouds.
#include "core/point_cloud.h"

namespace cmx {

/// Throws std::invalid_argument naming `what` when a cloud cannot be registered: empty, fewer
/// than 3 points, non-finite values, zero normals, or all points on one line.
void CheckRegistrationCloud(const PointCloud& cloud, const char* what);

}  // namespace cmx
