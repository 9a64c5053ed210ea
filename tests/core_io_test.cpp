// npy, ply and TUM trajectory files: what we write reads back identically.
#include <gtest/gtest.h>

#include "core/fs.h"
#include "core/image_io.h"
#include "core/npy.h"
#include "core/ply.h"
#include "core/trajectory_io.h"
#include "support/temp_dir.h"

namespace cmx {
namespace {

TEST(Npy, Float32RoundTripWithNumpyHeader) {
  testing::TempDir dir;
  std::vector<float> data(2 * 5 * 3);
  for (size_t i = 0; i < data.size(); ++i) data[i] = 0.25f * static_cast<float>(i) - 3;
  WriteNpyFloat32(dir / "t.npy", data, {2, 5, 3});
  const std::string bytes = ReadTextFile(dir / "t.npy");
  EXPECT_EQ(bytes.substr(0, 6), "\x93NUMPY");
  EXPECT_EQ((bytes.size() - data.size() * 4) % 64, 0u);  // header padded to 64 bytes
  EXPECT_NE(bytes.find("'shape': (2,5,3)"), std::string::npos);
  const NpyArray a = ReadNpy(dir / "t.npy");
  EXPECT_EQ(a.shape, (std::vector<size_t>{2, 5, 3}));
  EXPECT_EQ(a.f32, data);
}

TEST(Npy, Uint8OneDimensionalShapeHasTrailingComma) {
  testing::TempDir dir;
  WriteNpyUint8(dir / "l.npy", {0, 1, 2, 1}, {4});
  EXPECT_NE(ReadTextFile(dir / "l.npy").find("'shape': (4,)"), std::string::npos);
  EXPECT_EQ(ReadNpy(dir / "l.npy").u8, (std::vector<uint8_t>{0, 1, 2, 1}));
  EXPECT_THROW(WriteNpyUint8(dir / "bad.npy", {1, 2}, {3}), std::invalid_argument);
}

// Found by fuzz_npy: an empty float32 array was copied from a null pointer (UBSan).
TEST(Npy, EmptyArraysRoundTrip) {
  testing::TempDir dir;
  WriteNpyFloat32(dir / "a.npy", {}, {0, 3});
  const NpyArray f = ReadNpy(dir / "a.npy");
  EXPECT_EQ(f.shape, (std::vector<size_t>{0, 3}));
  EXPECT_TRUE(f.f32.empty());
  WriteNpyUint8(dir / "b.npy", {}, {0});
  EXPECT_TRUE(ReadNpy(dir / "b.npy").u8.empty());
}

// Found by fuzz_image: a 2 KB EXR whose attribute claims 1.6 GB made OpenEXR allocate it, and
// a 260-byte one whose data window is 16777216 pixels wide sized its line buffers.
TEST(Exr, AttributeSizesMustFitInTheFile) {
  testing::TempDir dir;
  DepthImage d(4, 3);
  for (size_t i = 0; i < d.data.size(); ++i) d.data[i] = 0.5f + static_cast<float>(i);
  WriteFloatExr(dir / "ok.exr", d);
  EXPECT_EQ(ReadFloatExr(dir / "ok.exr").data, d.data);
  std::string bomb("\x76\x2f\x31\x01\x02\x00\x00\x00", 8);
  bomb += std::string("capDate\0string\0", 15) + std::string("\xff\xff\xff\x7f", 4) + "2000" + std::string(1, '\0');
  WriteTextFile(dir / "bomb.exr", bomb);
  try {
    ReadFloatExr(dir / "bomb.exr");
    ADD_FAILURE() << "accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("attribute capDate claims 2147483647 bytes"), std::string::npos) << e.what();
  }
  // A data window of 16777216 x 1 pixels: OpenEXR would size its line buffers from it.
  std::string wide("\x76\x2f\x31\x01\x02\x00\x00\x00", 8);
  wide += std::string("dataWindow\0box2i\0", 17) + std::string("\x10\x00\x00\x00", 4) +
          std::string("\x00\x00\x00\xff\x00\x00\x00\x00\xff\xff\xff\xff\x00\x00\x00\x00", 16) + std::string(1, '\0');
  WriteTextFile(dir / "wide.exr", wide);
  try {
    ReadFloatExr(dir / "wide.exr");
    ADD_FAILURE() << "accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("EXR header claims 16777216x1 pixels"), std::string::npos) << e.what();
  }
}

TEST(Ply, RoundTripWithLabelsAndPixels) {
  testing::TempDir dir;
  PointCloud c;
  for (int i = 0; i < 10; ++i) {
    c.points.emplace_back(0.1f * i, -0.2f * i, 1.f + i);
    c.normals.emplace_back(0, 0, -1);
    c.colors.emplace_back(i / 9.f, 1 - i / 9.f, 0.5f);
    c.pixels.emplace_back(3 * i, 2 * i);
  }
  std::vector<uint8_t> labels = {0, 1, 2, 0, 1, 2, 0, 1, 2, 3};
  WritePly(dir / "m.ply", c, &labels);
  std::vector<uint8_t> got_labels;
  const PointCloud r = ReadPly(dir / "m.ply", &got_labels);
  ASSERT_EQ(r.size(), 10u);
  EXPECT_EQ(got_labels, labels);
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(r.points[i], c.points[i]);
    EXPECT_EQ(r.normals[i], c.normals[i]);
    EXPECT_EQ(r.pixels[i], c.pixels[i]);
    EXPECT_NEAR(r.colors[i].x(), c.colors[i].x(), 0.5 / 255);
  }
}

TEST(Ply, FirstRowsOfAGrownModelRoundTrip) {
  testing::TempDir dir;
  PointCloud c;
  for (int i = 0; i < 4; ++i) {
    c.points.emplace_back(0.1f * i, 0, 1);
    c.pixels.emplace_back(i, 0);
  }
  const std::vector<int> first_rows = {0, 0, 7, 12};
  WritePly(dir / "m.ply", c, nullptr, &first_rows);
  std::vector<int> got;
  ReadPly(dir / "m.ply", nullptr, &got);
  EXPECT_EQ(got, first_rows);
  WritePly(dir / "m.ply", c);  // a model that did not grow has no such property
  ReadPly(dir / "m.ply", nullptr, &got);
  EXPECT_TRUE(got.empty());
}

TEST(TumTrajectory, RoundTripAndFormat) {
  testing::TempDir dir;
  std::vector<StampedPose> poses(3);
  for (int i = 0; i < 3; ++i) {
    poses[i].timestamp = 1305031102.175304 + i / 30.0;
    poses[i].pose = Eigen::Translation3d(0.1 * i, 0.2, -0.3) * Eigen::AngleAxisd(0.3 * i, Eigen::Vector3d(1, 2, 3).normalized());
  }
  WriteTumTrajectory(dir / "t.txt", poses);
  const std::string text = ReadTextFile(dir / "t.txt");
  EXPECT_EQ(text.substr(0, 18), "1305031102.175304 ");
  EXPECT_EQ(text.find(" \n"), std::string::npos);  // no trailing delimiter
  const auto r = ReadTumTrajectory(dir / "t.txt");
  ASSERT_EQ(r.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r[i].timestamp, poses[i].timestamp, 1e-6);
    EXPECT_TRUE(r[i].pose.isApprox(poses[i].pose, 1e-8));
  }
}

TEST(TumTrajectory, MalformedLineIsAnErrorNamingTheLine) {
  testing::TempDir dir;
  WriteTextFile(dir / "t.txt", "1.0 0 0 0 0 0 0 1\n2.0 0 0 0\n");
  try {
    ReadTumTrajectory(dir / "t.txt");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos);
  }
}

}  // namespace
}  // namespace cmx
