#pragma once
// PLY point clouds (binary little endian), readable by MeshLab and CloudCompare.
#include <cstdint>
#include <string>
#include <vector>

#include "core/point_cloud.h"

namespace cmx {

/// Writes x y z nx ny nz red green blue, plus `label` (uint8) and `u`, `v` (int32) when given.
void WritePly(const std::string& path, const PointCloud& cloud, const std::vector<uint8_t>* labels = nullptr);
/// Reads what WritePly wrote (labels empty when absent).
PointCloud ReadPly(const std::string& path, std::vector<uint8_t>* labels = nullptr);

}  // namespace cmx
