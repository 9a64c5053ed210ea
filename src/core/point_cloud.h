#pragma once
// Colored point cloud with normals, structure of arrays. Every point remembers the pixel (u, v)
// of the frame it was back-projected from (eval maps model points to ground truth through it).
#include <Eigen/Core>
#include <cstddef>
#include <vector>

namespace cmx {

struct PointCloud {
  std::vector<Eigen::Vector3f> points;   ///< camera frame [m]
  std::vector<Eigen::Vector3f> normals;  ///< unit, oriented towards the camera
  std::vector<Eigen::Vector3f> colors;   ///< RGB in [0, 1]
  std::vector<Eigen::Vector2i> pixels;   ///< source pixel (u, v)

  size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  void reserve(size_t n);
  void clear();
  /// Appends point i of another cloud.
  void push_back_from(const PointCloud& other, size_t i);
  /// The subset at the given indices, in order.
  PointCloud Select(const std::vector<int>& indices) const;
  /// Throws std::invalid_argument if the arrays differ in length or hold non-finite values.
  void CheckConsistent() const;
};

}  // namespace cmx
