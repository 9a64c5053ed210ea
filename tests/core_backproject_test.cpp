#include <gtest/gtest.h>

#include <cmath>

#include "core/backproject.h"

namespace cmx {
namespace {

// Depth image of the plane n . p = d seen by `cam` (n unit, facing the camera).
RgbdFrame PlaneFrame(const Camera& cam, const Eigen::Vector3d& n, double d) {
  RgbdFrame f;
  f.depth = DepthImage(cam.width, cam.height);
  f.color = ColorImage(cam.width, cam.height, 90);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d ray((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      *f.depth.at(u, v) = static_cast<float>(d / n.dot(ray));
    }
  return f;
}

TEST(BackProject, PlaneAtKnownDistanceGivesPointsOnItWithItsNormal) {
  const Camera cam;
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.2, -1.0).normalized();  // faces the camera
  const double d = -1.2;  // n . p = d for points in front of the camera
  const RgbdFrame frame = PlaneFrame(cam, n, d);
  const PointCloud cloud = BackProjectFrame(frame, cam);
  ASSERT_GT(cloud.size(), 300000u);
  double max_dist = 0, max_angle = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    max_dist = std::max(max_dist, std::abs(n.dot(cloud.points[i].cast<double>()) - d));
    const double c = std::clamp(n.dot(cloud.normals[i].cast<double>()), -1.0, 1.0);
    max_angle = std::max(max_angle, std::acos(c) * 180 / M_PI);
  }
  EXPECT_LT(max_dist, 1e-4);
  EXPECT_LT(max_angle, 1.0);
}

TEST(BackProject, KnnNormalsAgreeOnAPlane) {
  Camera cam;
  cam.width = 80;
  cam.height = 60;
  cam.cx = 39.5;
  cam.cy = 29.5;
  cam.fx = cam.fy = 70;
  const Eigen::Vector3d n = Eigen::Vector3d(-0.1, 0.4, -1.0).normalized();
  BackProjectOptions o;
  o.normals = "knn";
  const PointCloud cloud = BackProjectFrame(PlaneFrame(cam, n, -0.9), cam, o);
  ASSERT_EQ(cloud.size(), 80u * 60u);
  for (size_t i = 0; i < cloud.size(); ++i) ASSERT_GT(n.dot(cloud.normals[i].cast<double>()), std::cos(M_PI / 180));
}

TEST(BackProject, StrideSkipsInvalidDepthAndKeepsSourcePixels) {
  Camera cam;
  cam.width = 40;
  cam.height = 30;
  cam.cx = 19.5;
  cam.cy = 14.5;
  cam.fx = cam.fy = 40;
  RgbdFrame f = PlaneFrame(cam, Eigen::Vector3d(0, 0, -1), -1.0);
  *f.depth.at(10, 10) = 0;  // missing
  BackProjectOptions o;
  o.pixel_stride = 2;
  const PointCloud cloud = BackProjectFrame(f, cam, o);
  EXPECT_EQ(cloud.size(), 20u * 15u - 1u);
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector2i uv = cloud.pixels[i];
    EXPECT_EQ(uv.x() % 2, 0);
    EXPECT_EQ(uv.y() % 2, 0);
    EXPECT_FALSE(uv.x() == 10 && uv.y() == 10);
    const Eigen::Vector2f proj = cam.Project(cloud.points[i]);
    EXPECT_NEAR(proj.x(), uv.x(), 1e-3);
    EXPECT_NEAR(proj.y(), uv.y(), 1e-3);
  }
}

TEST(BackProject, VoxelDownsamplingBoundsDensityAndKeepsRealPoints) {
  const Camera cam;
  const RgbdFrame f = PlaneFrame(cam, Eigen::Vector3d(0, 0, -1), -1.0);
  BackProjectOptions o;
  o.voxel_size = 0.02;
  const PointCloud cloud = BackProjectFrame(f, cam, o);
  // The 1 m plane covers about 1.22 x 0.91 m: roughly 61 x 46 voxels of 2 cm.
  EXPECT_GT(cloud.size(), 2500u);
  EXPECT_LT(cloud.size(), 3300u);
  for (size_t i = 0; i < cloud.size(); ++i) EXPECT_NEAR(cloud.points[i].z(), 1.0, 1e-6);
}

TEST(BackProject, RejectsBadOptionsAndMismatchedImages) {
  const Camera cam;
  RgbdFrame f = PlaneFrame(cam, Eigen::Vector3d(0, 0, -1), -1.0);
  BackProjectOptions o;
  o.pixel_stride = 0;
  EXPECT_THROW(BackProjectFrame(f, cam, o), std::invalid_argument);
  o = {};
  o.normals = "magic";
  EXPECT_THROW(BackProjectFrame(f, cam, o), std::invalid_argument);
  f.color = ColorImage(10, 10);
  EXPECT_THROW(BackProjectFrame(f, cam), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
