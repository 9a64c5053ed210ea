#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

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

// Kinect-like depth noise (2 mm, independent per pixel) on a plane 1 m away: the raw image
// normals scatter by tens of degrees, the bilateral filter's by a few; it keeps the plane.
TEST(BackProject, BilateralFilterSteadiesNormalsOfNoisyDepth) {
  const Camera cam;
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, 0.1, -1.0).normalized();
  const double d = -1.0;
  RgbdFrame frame = PlaneFrame(cam, n, d);
  uint64_t state = 12345;
  auto gaussian = [&state] {  // Irwin-Hall approximation from a 64-bit LCG: no std:: distribution differences
    double sum = 0;
    for (int k = 0; k < 12; ++k) {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      sum += static_cast<double>(state >> 11) / 9007199254740992.0;
    }
    return sum - 6.0;
  };
  for (float& z : frame.depth.data) z += static_cast<float>(0.002 * gaussian());
  auto median_angle_and_distance = [&](const PointCloud& c) {
    std::vector<double> angle, dist;
    for (size_t i = 0; i < c.size(); ++i) {
      angle.push_back(std::acos(std::clamp(n.dot(c.normals[i].cast<double>()), -1.0, 1.0)) * 180 / M_PI);
      dist.push_back(std::abs(n.dot(c.points[i].cast<double>()) - d));
    }
    std::nth_element(angle.begin(), angle.begin() + angle.size() / 2, angle.end());
    std::nth_element(dist.begin(), dist.begin() + dist.size() / 2, dist.end());
    return std::make_pair(angle[angle.size() / 2], dist[dist.size() / 2]);
  };
  // 2 mm of white noise: a mean |second difference| of about 2 mm * sqrt(6) * sqrt(2 / pi).
  EXPECT_NEAR(DepthNoise(frame.depth), 0.002 * std::sqrt(6.0) * std::sqrt(2.0 / M_PI), 2e-4);
  BackProjectOptions o;
  o.pixel_stride = 2;
  const auto raw = median_angle_and_distance(BackProjectFrame(frame, cam, o));
  o.depth_filter_radius = 3.0 / cam.fx;
  o.depth_filter_sigma = 0.015;
  const auto filtered = median_angle_and_distance(BackProjectFrame(frame, cam, o));
  std::printf("median normal error raw %.2f deg, filtered %.2f deg; distance to the plane %.3f / %.3f mm\n", raw.first,
              filtered.first, 1e3 * raw.second, 1e3 * filtered.second);
  EXPECT_GT(raw.first, 15.0);
  EXPECT_LT(filtered.first, 6.0);
  EXPECT_LT(filtered.second, 0.5 * raw.second);
}

// A 10 cm depth step with a hole, filtered though noise-free (min_noise 0): the filter does
// not blend the two sides, fills no hole, and gives the same bits on one and two threads; off
// (radius 0, or noise below min_noise) it leaves the depth as it is.
TEST(BackProject, BilateralFilterKeepsDepthStepsAndHoles) {
  const Camera cam;
  RgbdFrame frame = PlaneFrame(cam, Eigen::Vector3d(0, 0, -1), -1.0);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      if (u >= 320) *frame.depth.at(u, v) = 1.1f;
      if (u >= 100 && u < 110 && v >= 100 && v < 110) *frame.depth.at(u, v) = 0.f;
    }
  BackProjectOptions o;
  o.depth_filter_radius = 3.0 / cam.fx;
  o.depth_filter_sigma = 0.015;
  o.depth_filter_min_noise = 0;
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  const PointCloud one = BackProjectFrame(frame, cam, o);
  omp_set_num_threads(2);
  const PointCloud two = BackProjectFrame(frame, cam, o);
  omp_set_num_threads(saved);
  ASSERT_EQ(one.size(), two.size());
  EXPECT_EQ(one.points, two.points);
  EXPECT_EQ(one.size(), static_cast<size_t>(cam.width * cam.height - 100));
  double worst = 0;
  for (size_t i = 0; i < one.size(); ++i) {
    const float z = one.pixels[i].x() >= 320 ? 1.1f : 1.0f;
    worst = std::max(worst, static_cast<double>(std::abs(one.points[i].z() - z)));
  }
  EXPECT_LT(worst, 1e-4);
  const std::vector<Eigen::Vector3f> raw = BackProjectFrame(frame, cam, BackProjectOptions{}).points;
  EXPECT_NE(one.points, raw);  // the filter ran: float sums, not the stored depths
  o.depth_filter_min_noise = 0.0005;  // the default: this depth is noise-free
  EXPECT_LT(DepthNoise(frame.depth), 1e-6);
  EXPECT_EQ(BackProjectFrame(frame, cam, o).points, raw);
  o.depth_filter_radius = 0;
  o.depth_filter_min_noise = 0;
  EXPECT_EQ(BackProjectFrame(frame, cam, o).points, raw);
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
  o = {};
  o.depth_filter_radius = 1.5;
  EXPECT_THROW(BackProjectFrame(f, cam, o), std::invalid_argument);
  o = {};
  o.depth_filter_sigma = 0;
  EXPECT_THROW(BackProjectFrame(f, cam, o), std::invalid_argument);
  f.color = ColorImage(10, 10);
  EXPECT_THROW(BackProjectFrame(f, cam), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
