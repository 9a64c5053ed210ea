#include "core/trajectory_io.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "core/fs.h"

namespace cmx {

void WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses) {
  std::string out;
  char line[256];
  for (const StampedPose& s : poses) {
    const Eigen::Vector3d t = s.pose.translation();
    const Eigen::Quaterniond q(s.pose.rotation());
    std::snprintf(line, sizeof line, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", s.timestamp, t.x(), t.y(), t.z(), q.x(),
                  q.y(), q.z(), q.w());
    out += line;
  }
  WriteTextFile(path, out);
}

std::vector<StampedPose> ReadTumTrajectory(const std::string& path) {
  RequireRegularFile(path);  // a FIFO would block the reader forever
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open trajectory (missing or unreadable)");
  std::vector<StampedPose> poses;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    double v[8];
    for (double& x : v)
      if (!(s >> x) || !std::isfinite(x))
        throw std::runtime_error(path + ": line " + std::to_string(line_no) + " is not \"timestamp tx ty tz qx qy qz qw\"");
    Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (std::abs(q.norm() - 1) > 1e-3)
      throw std::runtime_error(path + ": line " + std::to_string(line_no) + " has a non-unit quaternion");
    StampedPose p;
    p.timestamp = v[0];
    p.pose.linear() = q.normalized().toRotationMatrix();
    p.pose.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    poses.push_back(p);
  }
  return poses;
}

}  // namespace cmx
