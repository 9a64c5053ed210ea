#pragma once
// TUM trajectory files: "timestamp tx ty tz qx qy qz qw" per line, %.6f timestamps,
// quaternion w last, no trailing delimiter (evo and the TUM tools read them).
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace cmx {

struct StampedPose {
  double timestamp = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};

void WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses);
/// Throws naming the file and line on malformed content.
std::vector<StampedPose> ReadTumTrajectory(const std::string& path);

}  // namespace cmx
