// PixelGridNearest: the kd-tree's nearest point (and k nearest) within a radius, found on the
// frame's pixel grid.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/backproject.h"
#include "core/camera.h"
#include "core/point_kdtree.h"
#include "registration/pixel_grid_nearest.h"

namespace cmx {
namespace {

// A 640x480 frame of a wall 2.5 m away, a slanted panel and a box edge close to the camera,
// with sensor-like depth noise, back-projected at `stride`.
PointCloud NoisyFrame(const Camera& c, int stride) {
  RgbdFrame f;
  f.depth = DepthImage(c.width, c.height);
  f.color = ColorImage(c.width, c.height);
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.f, 0.004f);
  for (int v = 0; v < c.height; ++v)
    for (int u = 0; u < c.width; ++u) {
      float z = 2.5f;
      if (u > 100 && u < 400) z = 0.9f + 0.002f * (u - 100);   // a panel turned away from the camera
      if (u > 450 && v > 300) z = 0.35f;                         // a box near the camera
      if ((u * 7 + v * 3) % 97 == 0) z = 0;                      // missing depth
      *f.depth.at(u, v) = z > 0 ? z + noise(rng) * z * z : 0.f;
    }
  BackProjectOptions bp;
  bp.pixel_stride = stride;
  bp.depth_filter_radius = 0;
  return BackProjectFrame(f, c, bp);
}

void ExpectKdTreeAnswers(const PointCloud& frame, const Camera& c, bool on_grid) {
  const PixelGridNearest grid(frame, c);
  EXPECT_EQ(grid.on_grid(), on_grid);
  const PointKdTree tree(frame.points);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> offset(-0.02f, 0.02f);
  std::uniform_int_distribution<size_t> pick(0, frame.size() - 1);
  int found = 0;
  for (int k = 0; k < 20000; ++k) {
    const Eigen::Vector3f q = frame.points[pick(rng)] + Eigen::Vector3f(offset(rng), offset(rng), offset(rng));
    const float r2 = k % 2 ? 1e-4f : 4e-4f;  // 1 cm and 2 cm
    const int expected = tree.Nearest(q, r2);
    ASSERT_EQ(grid.Nearest(q, r2), expected) << "query " << q.transpose() << " radius^2 " << r2;
    found += expected >= 0;
    // The 8 nearest within the radius: the kd-tree's Knn cut at the same bound.
    int gi[8], ti[8];
    float gd[8], td[8];
    const int got = grid.Knn(q, 8, r2, gi, gd), all = tree.Knn(q, 8, ti, td);
    int within = 0;
    while (within < all && td[within] < r2) ++within;
    ASSERT_EQ(got, within);
    for (int c = 0; c < got; ++c) {
      EXPECT_EQ(gd[c], td[c]);
      EXPECT_EQ(gi[c], ti[c]);
    }
  }
  EXPECT_GT(found, 10000);  // most queries have a point within reach
}

TEST(PixelGridNearest, AnswersAsTheKdTreeOnABackProjectedFrame) {
  const Camera c;
  for (int stride : {1, 2, 3}) ExpectKdTreeAnswers(NoisyFrame(c, stride), c, true);
}

TEST(PixelGridNearest, AFrameWithoutOnePointPerCellGoesToAKdTree) {
  const Camera c;
  PointCloud frame = NoisyFrame(c, 2);
  frame.push_back_from(frame, 0);  // two points in one cell
  ExpectKdTreeAnswers(frame, c, false);
  frame.pixels.clear();
  const PixelGridNearest none(frame, c);
  EXPECT_FALSE(none.on_grid());
}

TEST(PixelGridNearest, AQueryNearTheCameraSearchesTheWholeGrid) {
  const Camera c;
  const PointCloud frame = NoisyFrame(c, 2);
  const PixelGridNearest grid(frame, c);
  const PointKdTree tree(frame.points);
  for (const Eigen::Vector3f& q : {Eigen::Vector3f(0.1f, 0.1f, 0.2f), Eigen::Vector3f(0.3f, 0.2f, 0.34f),
                                  Eigen::Vector3f(0.f, 0.f, -0.1f)})
    EXPECT_EQ(grid.Nearest(q, 0.04f), tree.Nearest(q, 0.04f));
}

TEST(PixelGridNearest, ExactTiesDoNotAllGoToOneSide) {
  // A flat wall, noise-free: the points of columns 319 and 320 lie at x = -x' exactly, so a
  // query on the optical axis's column is exactly equidistant from both in every row. The lower
  // index would always take column 319 (on a rendered lattice, a flat face's pairs all lean one
  // way); the grid's rank mixes them.
  const Camera c;
  RgbdFrame f;
  f.depth = DepthImage(c.width, c.height);
  f.color = ColorImage(c.width, c.height);
  for (int v = 0; v < c.height; ++v)
    for (int u = 0; u < c.width; ++u) *f.depth.at(u, v) = 2.0f;
  BackProjectOptions bp;
  bp.pixel_stride = 1;
  bp.depth_filter_radius = 0;
  const PointCloud frame = BackProjectFrame(f, c, bp);
  const PixelGridNearest grid(frame, c);
  ASSERT_TRUE(grid.on_grid());
  int left = 0, right = 0;
  for (size_t i = 0; i < frame.size(); ++i) {
    if (frame.pixels[i].x() != 319) continue;
    const Eigen::Vector3f q(0.f, frame.points[i].y(), 2.0f);
    const int j = grid.Nearest(q, 1e-4f);
    ASSERT_GE(j, 0);
    EXPECT_EQ(frame.pixels[j].y(), frame.pixels[i].y());
    left += frame.pixels[j].x() == 319;
    right += frame.pixels[j].x() == 320;
    int idx[2];
    float d2[2];
    ASSERT_EQ(grid.Knn(q, 2, 1e-4f, idx, d2), 2);
    EXPECT_EQ(idx[0], j);  // Knn orders the tie as Nearest chooses
    EXPECT_EQ(d2[0], d2[1]);
  }
  EXPECT_EQ(left + right, c.height);
  EXPECT_GT(left, c.height / 4);
  EXPECT_GT(right, c.height / 4);
}

}  // namespace
}  // namespace cmx
