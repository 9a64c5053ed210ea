// TUM-layout sequences: round trip, captured recordings, and one test per kind of bad input.
#include <png.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/fs.h"
#include "core/image_io.h"
#include "core/sequence.h"
#include "support/real_data.h"
#include "support/small_camera.h"
#include "support/temp_dir.h"

namespace cmx {
namespace {

namespace fs = std::filesystem;

using testing::SmallCamera;

RgbdFrame MakeFrame(const Camera& c, int index) {
  RgbdFrame f;
  f.index = index;
  f.timestamp = 1.0 + index / 30.0;
  f.depth = DepthImage(c.width, c.height);
  f.color = ColorImage(c.width, c.height);
  for (int v = 0; v < c.height; ++v)
    for (int u = 0; u < c.width; ++u) {
      // Depth on the 1/5000 m grid so the round trip is exact; some pixels missing.
      *f.depth.at(u, v) = ((u + v + index) % 7 == 0) ? 0.f : (4000 + 37 * u + 11 * v + index) / 5000.f;
      uint8_t* rgb = f.color.at(u, v);
      rgb[0] = static_cast<uint8_t>(u * 7 + index);
      rgb[1] = static_cast<uint8_t>(v * 9);
      rgb[2] = static_cast<uint8_t>(u ^ v);
    }
  return f;
}

std::string WriteSequence(const testing::TempDir& dir, int frames = 3) {
  const std::string seq = dir / "seq";
  RgbdSequenceWriter writer(seq, SmallCamera());
  for (int i = 0; i < frames; ++i) writer.Write(MakeFrame(SmallCamera(), i));
  writer.Finish();
  return seq;
}

// Expects a runtime_error whose message names `file` and contains `problem`.
template <class F>
void ExpectError(F&& f, const std::string& file, const std::string& problem) {
  try {
    f();
    ADD_FAILURE() << "no error for " << file;
  } catch (const std::exception& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(file), std::string::npos) << m;
    EXPECT_NE(m.find(problem), std::string::npos) << m;
  }
}

std::string FirstFile(const std::string& folder) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(folder)) names.push_back(e.path().string());
  std::sort(names.begin(), names.end());
  return names.front();
}

TEST(Sequence, RoundTripKeepsDepthInMetresAndColors) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  RgbdSequenceReader reader(seq);
  ASSERT_EQ(reader.size(), 3);
  EXPECT_TRUE(reader.has_camera_json());
  EXPECT_EQ(reader.camera().width, 32);
  for (int i = 0; i < 3; ++i) {
    const RgbdFrame expected = MakeFrame(SmallCamera(), i);
    const RgbdFrame got = reader.ReadFrame(i);
    EXPECT_NEAR(got.timestamp, expected.timestamp, 1e-6);
    ASSERT_EQ(got.depth.data.size(), expected.depth.data.size());
    for (size_t p = 0; p < got.depth.data.size(); ++p) ASSERT_NEAR(got.depth.data[p], expected.depth.data[p], 1e-7);
    EXPECT_EQ(got.color.data, expected.color.data);
  }
}

TEST(Sequence, WriterLeavesNothingWhenNotFinished) {
  testing::TempDir dir;
  {
    RgbdSequenceWriter writer(dir / "seq", SmallCamera());
    writer.Write(MakeFrame(SmallCamera(), 0));
  }
  EXPECT_FALSE(fs::exists(dir / "seq"));
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(Sequence, WithoutAssociationsPairsRgbAndDepthByTimestamp) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  fs::remove(seq + "/associations.txt");
  RgbdSequenceReader reader(seq);
  EXPECT_EQ(reader.size(), 3);
  EXPECT_EQ(reader.ReadFrame(2).color.data, MakeFrame(SmallCamera(), 2).color.data);
}

TEST(Sequence, LoadsCapturedRecordings) {
  CMX_REQUIRE_REAL_DATA();
  const std::string root = std::string(CMX_SHARED_DATA) + "/real/";
  RgbdSequenceReader grabber(root + "pcl_grabber_static");
  EXPECT_EQ(grabber.size(), 3);
  EXPECT_DOUBLE_EQ(grabber.camera().cx, 320);
  const RgbdFrame f = grabber.ReadFrame(1);
  EXPECT_EQ(f.depth.width, 640);
  float zmin = 1e9f, zmax = 0;
  for (float z : f.depth.data)
    if (z > 0) zmin = std::min(zmin, z), zmax = std::max(zmax, z);
  // The README gives 0.67 to 1.73 m.
  EXPECT_NEAR(zmin, 0.67, 0.05);
  EXPECT_NEAR(zmax, 1.73, 0.05);

  RgbdSequenceReader people(root + "pcl_five_people");
  EXPECT_EQ(people.size(), 1);
}

TEST(Sequence, CapturedSequenceWithoutCameraJsonUsesGivenOrTumIntrinsics) {
  CMX_REQUIRE_REAL_DATA();
  const std::string folder = std::string(CMX_SHARED_DATA) + "/real/tum_fr2_desk_pair";
  RgbdSequenceReader defaults(folder);
  EXPECT_FALSE(defaults.has_camera_json());
  EXPECT_DOUBLE_EQ(defaults.camera().fx, 525);
  EXPECT_DOUBLE_EQ(defaults.camera().cy, 239.5);
  SequenceInputOptions input;
  input.intrinsics = {520.9, 521.0, 325.1, 249.7};
  RgbdSequenceReader fr2(folder, input.ToOpenOptions());
  EXPECT_DOUBLE_EQ(fr2.camera().fx, 520.9);
  EXPECT_DOUBLE_EQ(fr2.camera().cy, 249.7);
  EXPECT_EQ(fr2.camera().width, 640);
  EXPECT_EQ(fr2.ReadFrame(0).depth.height, 480);
}

TEST(SequenceBadInput, MissingFolder) {
  testing::TempDir dir;
  ExpectError([&] { RgbdSequenceReader r(dir / "nope"); }, dir / "nope", "missing");
}

TEST(SequenceBadInput, MissingListFiles) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  fs::remove(seq + "/associations.txt");
  fs::remove(seq + "/depth.txt");
  ExpectError([&] { RgbdSequenceReader r(seq); }, "depth.txt", "missing list file");
}

TEST(SequenceBadInput, ListNamesMissingImage) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  const std::string victim = FirstFile(seq + "/depth");
  fs::remove(victim);
  ExpectError([&] { RgbdSequenceReader r(seq); }, "associations.txt",
              "missing image depth/" + fs::path(victim).filename().string());
}

TEST(SequenceBadInput, CorruptPng) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  const std::string victim = FirstFile(seq + "/rgb");
  WriteTextFile(victim, "this is not a png at all");
  RgbdSequenceReader r(seq);
  ExpectError([&] { r.ReadFrame(0); }, victim, "corrupt");
}

TEST(SequenceBadInput, TruncatedPng) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  const std::string victim = FirstFile(seq + "/depth");
  const std::string bytes = ReadTextFile(victim);
  WriteTextFile(victim, bytes.substr(0, bytes.size() / 2));
  RgbdSequenceReader r(seq);
  ExpectError([&] { r.ReadFrame(0); }, victim, "corrupt");
}

TEST(SequenceBadInput, EightBitDepth) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  const std::string victim = FirstFile(seq + "/depth");
  std::vector<uint8_t> gray(32 * 24, 100);
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = 32;
  image.height = 24;
  image.format = PNG_FORMAT_GRAY;
  ASSERT_TRUE(png_image_write_to_file(&image, victim.c_str(), 0, gray.data(), 0, nullptr)) << image.message;
  RgbdSequenceReader r(seq);
  ExpectError([&] { r.ReadFrame(0); }, victim, "must be 16-bit");
}

TEST(SequenceBadInput, ThreeChannelDepth) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  const std::string victim = FirstFile(seq + "/depth");
  WriteColorPng(victim, ColorImage(32, 24, 7));
  RgbdSequenceReader r(seq);
  ExpectError([&] { r.ReadFrame(0); }, victim, "must have 1 channel");
}

TEST(SequenceBadInput, RgbDepthSizeMismatch) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  const std::string victim = FirstFile(seq + "/rgb");
  WriteColorPng(victim, ColorImage(16, 12, 7));
  RgbdSequenceReader r(seq);
  ExpectError([&] { r.ReadFrame(0); }, victim, "16x12");
}

TEST(SequenceBadInput, DepthCameraSizeMismatch) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  Camera wrong = SmallCamera();
  wrong.width = 64;
  wrong.height = 48;
  wrong.cx = 31.5;
  wrong.cy = 23.5;
  WriteCameraJson(seq + "/camera.json", wrong);
  RgbdSequenceReader r(seq);
  ExpectError([&] { r.ReadFrame(0); }, "depth", "but the camera is 64x48");
}

TEST(SequenceBadInput, NonMonotonicTimestamps) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  std::string text = ReadTextFile(seq + "/associations.txt");
  // Swap the first two lines.
  const auto a = text.find('\n'), b = text.find('\n', a + 1);
  text = text.substr(a + 1, b - a) + text.substr(0, a + 1) + text.substr(b + 1);
  WriteTextFile(seq + "/associations.txt", text);
  ExpectError([&] { RgbdSequenceReader r(seq); }, "associations.txt", "not increasing");
}

TEST(SequenceBadInput, MalformedCameraJson) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  WriteTextFile(seq + "/camera.json", "{\"width\": 32, \"height\": ");
  ExpectError([&] { RgbdSequenceReader r(seq); }, "camera.json", "malformed");
}

TEST(SequenceBadInput, MalformedAssociationLine) {
  testing::TempDir dir;
  const std::string seq = WriteSequence(dir);
  WriteTextFile(seq + "/associations.txt", "1.0 rgb/only-two-fields.png\n");
  ExpectError([&] { RgbdSequenceReader r(seq); }, "associations.txt", "line 1");
}

}  // namespace
}  // namespace cmx
