// The off-screen renderer: points land on the pixels the pinhole model projects them to, depth
// testing keeps the nearest, and the same input gives identical pixels.
#include <gtest/gtest.h>

#include "render/renderer.h"

namespace cmx {
namespace {

bool Is(const ColorImage& img, int u, int v, Rgb8 c) {
  const uint8_t* p = img.at(u, v);
  return p[0] == c[0] && p[1] == c[1] && p[2] == c[2];
}

int Count(const ColorImage& img, Rgb8 c) {
  int n = 0;
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u) n += Is(img, u, v, c);
  return n;
}

ViewCamera TestView() {
  ViewCamera v;
  v.width = 64;
  v.height = 48;
  v.fx = v.fy = 50;
  v.cx = 31.5;
  v.cy = 23.5;
  return v;
}

TEST(RenderRenderer, PointLandsOnItsProjectedPixel) {
  OffscreenRenderer r;
  const ViewCamera view = TestView();
  const Rgb8 red{255, 0, 0};
  // Off-centre on purpose, so a flipped axis or a half-pixel shift shows up.
  for (const Eigen::Vector3f& p : {Eigen::Vector3f(0.3f, -0.2f, 1.0f), Eigen::Vector3f(-0.5f, 0.25f, 2.0f), Eigen::Vector3f(0.01f, 0.02f, 1.5f)}) {
    RenderScene s;
    s.layers.push_back(DrawLayer::Points({p}, {red}, 1.0f));
    const RenderedImage img = r.Render(s, view);
    ASSERT_EQ(img.color.width, 64);
    ASSERT_EQ(img.color.height, 48);
    const Eigen::Vector2d uv = view.Project(p.cast<double>());
    const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
    EXPECT_TRUE(Is(img.color, u, v, red)) << "expected at " << u << "," << v;
    EXPECT_EQ(Count(img.color, red), 1);
    EXPECT_EQ(*img.coverage.at(u, v), 255);
    EXPECT_EQ(*img.coverage.at((u + 10) % 64, v), 0);
  }
}

TEST(RenderRenderer, LookAtViewProjectsTheTargetToTheCentre) {
  const Eigen::Vector3d eye(1, -1, -2), target(0.2, 0.1, 1.5);
  const ViewCamera view = ViewCamera::LookAt(eye, target, Eigen::Vector3d(0, -1, 0), 81, 61, 60);
  const Eigen::Vector2d c = view.Project(target);
  EXPECT_NEAR(c.x(), 40, 1e-9);
  EXPECT_NEAR(c.y(), 30, 1e-9);
  // "Up" (-y) appears higher in the image (smaller v).
  EXPECT_LT(view.Project(target + Eigen::Vector3d(0, -0.1, 0)).y(), 30);
  OffscreenRenderer r;
  RenderScene s;
  s.layers.push_back(DrawLayer::Points({target.cast<float>()}, {{0, 255, 0}}, 3.0f));
  const RenderedImage img = r.Render(s, view);
  EXPECT_TRUE(Is(img.color, 40, 30, {0, 255, 0}));
  EXPECT_EQ(Count(img.color, {0, 255, 0}), 9);
}

TEST(RenderRenderer, DepthTestKeepsTheNearestPointAndOverlaysDrawOnTop) {
  OffscreenRenderer r;
  const ViewCamera view = TestView();
  const Rgb8 near{0, 0, 255}, far{255, 0, 0}, top{255, 255, 0};
  RenderScene s;
  s.background = {10, 20, 30};
  // The far point is drawn last but lies behind: it must lose.
  s.layers.push_back(DrawLayer::Points({Eigen::Vector3f(0, 0, 1)}, {near}, 5.0f));
  s.layers.push_back(DrawLayer::Points({Eigen::Vector3f(0, 0, 3)}, {far}, 5.0f));
  RenderedImage img = r.Render(s, view);
  EXPECT_EQ(Count(img.color, near), 25);
  EXPECT_EQ(Count(img.color, far), 0);
  EXPECT_TRUE(Is(img.color, 0, 0, {10, 20, 30}));
  s.layers.push_back(DrawLayer::Points({Eigen::Vector3f(0, 0, 5)}, {top}, 1.0f, /*depth_test=*/false));
  img = r.Render(s, view);
  EXPECT_EQ(Count(img.color, top), 1);
  // Points behind the camera are clipped.
  RenderScene behind;
  behind.layers.push_back(DrawLayer::Points({Eigen::Vector3f(0, 0, -1)}, {far}, 5.0f));
  EXPECT_EQ(Count(r.Render(behind, view).color, far), 0);
}

TEST(RenderRenderer, LinesJoinTheirEndpoints) {
  OffscreenRenderer r;
  const ViewCamera view = TestView();
  RenderScene s;
  // A horizontal line at v = 23.5 + 50 * 0.1 / 1 = 28.5 -> rows 28 or 29, from u ~ 11.5 to 51.5.
  s.layers.push_back(DrawLayer::Lines({Eigen::Vector3f(-0.4f, 0.1f, 1), Eigen::Vector3f(0.4f, 0.1f, 1)}, {{255, 255, 255}}, 1.0f));
  const ColorImage img = r.Render(s, view).color;
  int on_row = 0;
  for (int u = 15; u < 48; ++u) on_row += Is(img, u, 28, {255, 255, 255}) || Is(img, u, 29, {255, 255, 255});
  EXPECT_EQ(on_row, 33);
  EXPECT_LE(Count(img, {255, 255, 255}), 42);
  EXPECT_GE(Count(img, {255, 255, 255}), 38);
}

TEST(RenderRenderer, SameInputGivesIdenticalPixels) {
  RenderScene s;
  std::vector<Eigen::Vector3f> pts;
  std::vector<Rgb8> col;
  for (int i = 0; i < 5000; ++i) {
    pts.emplace_back(std::sin(i * 0.37f) * 0.5f, std::cos(i * 0.11f) * 0.4f, 1.0f + 0.5f * std::sin(i * 0.05f));
    col.push_back({static_cast<uint8_t>(i % 256), static_cast<uint8_t>((i * 7) % 256), static_cast<uint8_t>((i * 13) % 256)});
  }
  s.layers.push_back(DrawLayer::Points(pts, col, 3.0f));
  s.layers.push_back(DrawLayer::Lines({pts[0], pts[1], pts[2], pts[3]}, {{255, 255, 255}}, 2.0f, false));
  OffscreenRenderer a, b;
  const ViewCamera view = ViewCamera::LookAt({0.3, -0.2, -0.5}, {0, 0, 1.2}, {0, -1, 0}, 200, 150, 55);
  const RenderedImage x = a.Render(s, view), y = b.Render(s, view), z = a.Render(s, view);
  EXPECT_EQ(x.color.data, y.color.data);
  EXPECT_EQ(x.color.data, z.color.data);
  EXPECT_EQ(x.coverage.data, y.coverage.data);
}

TEST(RenderRenderer, BadInputIsRejected) {
  OffscreenRenderer r;
  RenderScene s;
  s.layers.push_back(DrawLayer::Points({Eigen::Vector3f(0, 0, 1), Eigen::Vector3f(0, 0, 2)}, {{1, 2, 3}, {1, 2, 3}, {1, 2, 3}}, 2.0f));
  EXPECT_THROW(r.Render(s, TestView()), std::invalid_argument);
  ViewCamera bad = TestView();
  bad.width = 0;
  EXPECT_THROW(r.Render(RenderScene{}, bad), std::invalid_argument);
  EXPECT_THROW(ViewCamera::LookAt({0, 0, 0}, {0, -1, 0}, {0, -1, 0}, 10, 10, 60), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
