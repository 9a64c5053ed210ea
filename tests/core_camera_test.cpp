#include <gtest/gtest.h>

#include "core/camera.h"
#include "core/fs.h"
#include "support/temp_dir.h"

namespace cmx {
namespace {

TEST(Camera, BackProjectThenProjectIsIdentity) {
  const Camera cam;
  for (float u : {0.f, 100.5f, 639.f})
    for (float v : {0.f, 239.5f, 479.f})
      for (float z : {0.5f, 2.f, 7.f}) {
        const Eigen::Vector3f p = cam.BackProject(u, v, z);
        EXPECT_FLOAT_EQ(p.z(), z);
        const Eigen::Vector2f uv = cam.Project(p);
        EXPECT_NEAR(uv.x(), u, 1e-3);
        EXPECT_NEAR(uv.y(), v, 1e-3);
      }
}

TEST(Camera, PrincipalPointMapsToOpticalAxis) {
  const Camera cam;
  const Eigen::Vector3f p = cam.BackProject(319.5f, 239.5f, 1.f);
  EXPECT_NEAR(p.x(), 0, 1e-7);
  EXPECT_NEAR(p.y(), 0, 1e-7);
}

TEST(Camera, CheckRejectsImpossibleValues) {
  Camera c;
  c.fx = 0;
  EXPECT_THROW(c.Check(), std::invalid_argument);
  c = Camera{};
  c.fy = -3;
  EXPECT_THROW(c.Check(), std::invalid_argument);
  c = Camera{};
  c.cx = 700;
  EXPECT_THROW(c.Check(), std::invalid_argument);
  c = Camera{};
  c.width = 0;
  EXPECT_THROW(c.Check(), std::invalid_argument);
  c = Camera{};
  c.depth_scale = 0;
  EXPECT_THROW(c.Check(), std::invalid_argument);
  EXPECT_NO_THROW(Camera{}.Check());
}

TEST(Camera, JsonRoundTrip) {
  testing::TempDir dir;
  Camera c;
  c.width = 320;
  c.height = 240;
  c.fx = 262.5;
  c.fy = 263;
  c.cx = 159.5;
  c.cy = 119.25;
  c.depth_scale = 1000;
  WriteCameraJson(dir / "camera.json", c);
  const Camera r = ReadCameraJson(dir / "camera.json");
  EXPECT_EQ(r.width, 320);
  EXPECT_EQ(r.height, 240);
  EXPECT_DOUBLE_EQ(r.fx, 262.5);
  EXPECT_DOUBLE_EQ(r.fy, 263);
  EXPECT_DOUBLE_EQ(r.cx, 159.5);
  EXPECT_DOUBLE_EQ(r.cy, 119.25);
  EXPECT_DOUBLE_EQ(r.depth_scale, 1000);
}

TEST(Camera, MalformedJsonNamesFileAndProblem) {
  testing::TempDir dir;
  const std::string path = dir / "camera.json";
  auto expect_error = [&](const std::string& text, const std::string& needle) {
    WriteTextFile(path, text);
    try {
      ReadCameraJson(path);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error("{\"width\": 640", "malformed JSON");
  expect_error("{\"width\": 640, \"height\": 480, \"fx\": 525, \"fy\": 525, \"cx\": 319.5}", "cy");
  expect_error("{\"width\": 640, \"height\": 480, \"fx\": \"a\", \"fy\": 525, \"cx\": 319.5, \"cy\": 239.5}", "fx");
  expect_error("{\"width\": 640, \"height\": 480, \"fx\": -525, \"fy\": 525, \"cx\": 319.5, \"cy\": 239.5}", "focal");
  expect_error("{\"width\": 640, \"height\": 480, \"fx\": 525, \"fy\": 525, \"cx\": 900, \"cy\": 239.5}", "principal point");
}

}  // namespace
}  // namespace cmx
