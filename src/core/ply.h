#pragma once
// PLY point clouds (binary little endian), readable by MeshLab and CloudCompare.
#include <cstdint>
#include <string>
#include <vector>

#include "core/point_cloud.h"

namespace cmx {

/// Writes x y z nx ny nz red green blue, plus `label` (uint8), `u`, `v` (int32) and
/// `first_row` (int32: the trajectory row from which the point is tracked) when given.
void WritePly(const std::string& path, const PointCloud& cloud, const std::vector<uint8_t>* labels = nullptr,
              const std::vector<int>* first_rows = nullptr);
/// Reads what WritePly wrote (labels, first_rows empty when absent).
PointCloud ReadPly(const std::string& path, std::vector<uint8_t>* labels = nullptr,
                   std::vector<int>* first_rows = nullptr);

}  // namespace cmx
