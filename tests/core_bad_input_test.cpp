// Bounded inputs (issue 32): every reader refuses a hostile or broken input promptly, with a
// message naming the file and the problem, and before any large allocation: image headers that
// claim huge sizes, FIFOs in place of input files, malformed PLY and npy headers, JSON integers
// out of range (no silent truncation) or of the wrong type (no bare nlohmann error).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <future>
#include <new>

#include "core/camera.h"
#include "core/fs.h"
#include "core/image_io.h"
#include "core/npy.h"
#include "core/ply.h"
#include "core/run_folder.h"
#include "core/sequence.h"
#include "core/trajectory_io.h"
#include "eval/evaluate.h"
#include "eval/ground_truth.h"
#include "robot/robot.h"
#include "support/small_camera.h"
#include "support/temp_dir.h"
#ifdef CMX_TEST_RENDER
#include "render/figures.h"
#include "support/synthetic_run.h"
#endif

// The largest single allocation while a guard is active, to assert that a refused input was
// refused before its buffers were allocated. Above 1 GiB the allocation fails outright, so a
// regression fails the test instead of exhausting the machine's memory.
namespace {
std::atomic<bool> g_track{false};
std::atomic<size_t> g_largest{0};
void* Allocate(size_t n) {
  if (g_track.load(std::memory_order_relaxed)) {
    size_t seen = g_largest.load(std::memory_order_relaxed);
    while (n > seen && !g_largest.compare_exchange_weak(seen, n)) {
    }
    if (n > (size_t{1} << 30)) throw std::bad_alloc();
  }
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
}  // namespace
void* operator new(size_t n) { return Allocate(n); }
void* operator new[](size_t n) { return Allocate(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }

namespace cmx {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

// Far below the pixel buffers of the crafted headers (10000x10000 x 16 bit is 200 MB).
constexpr size_t kSmallAllocation = size_t{128} << 20;

// Tracks the largest allocation during its lifetime.
struct AllocationWatch {
  AllocationWatch() {
    g_largest = 0;
    g_track = true;
  }
  ~AllocationWatch() { g_track = false; }
  size_t largest() const { return g_largest.load(); }
};

// The message of what f() throws ("" and a test failure when it throws nothing).
std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  ADD_FAILURE() << "no error";
  return "";
}

// The message must name the file and the problem, and be cmx's own (no raw nlohmann text).
void ExpectMessage(const std::string& m, const std::string& file, const std::string& problem) {
  EXPECT_NE(m.find(file), std::string::npos) << m;
  EXPECT_NE(m.find(problem), std::string::npos) << m;
  EXPECT_EQ(m.find("json.exception"), std::string::npos) << m;
}

// ---------------------------------------------------------------------------------------------
// Hand-made files

uint32_t Crc32(const std::string& bytes) {
  uint32_t c = 0xffffffffu;
  for (unsigned char b : bytes) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return c ^ 0xffffffffu;
}
std::string Be32(uint32_t v) {
  return {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8), static_cast<char>(v)};
}
std::string Chunk(const std::string& type, const std::string& data) {
  return Be32(static_cast<uint32_t>(data.size())) + type + data + Be32(Crc32(type + data));
}
// A structurally valid PNG whose header claims width x height (bit depth, color type 0 = gray,
// 2 = RGB) and whose IDAT holds 11 bytes of nothing: 68 bytes in all.
std::string PngHeader(uint32_t width, uint32_t height, int bit_depth, int color_type) {
  const std::string ihdr = Be32(width) + Be32(height) + static_cast<char>(bit_depth) + static_cast<char>(color_type) +
                           std::string(3, '\0');
  return std::string("\x89PNG\r\n\x1a\n", 8) + Chunk("IHDR", ihdr) + Chunk("IDAT", std::string(11, '\0')) + Chunk("IEND", "");
}

using testing::SmallCamera;

// A two-frame 32x24 TUM sequence written file by file (rgb/, depth/, the lists, camera.json).
std::string WriteSequence(const TempDir& dir, bool associations = true) {
  const std::string seq = dir / "seq";
  fs::create_directories(seq + "/rgb");
  fs::create_directories(seq + "/depth");
  WriteCameraJson(seq + "/camera.json", SmallCamera());
  std::string rgb, depth, assoc;
  for (int i = 0; i < 2; ++i) {
    const std::string stem = TumStamp(1.0 + 0.1 * i);
    WriteColorPng(seq + "/rgb/" + stem + ".png", ColorImage(32, 24, static_cast<uint8_t>(40 * i)));
    WriteUint16Png(seq + "/depth/" + stem + ".png", Depth16Image(32, 24, 5000));
    rgb += stem + " rgb/" + stem + ".png\n";
    depth += stem + " depth/" + stem + ".png\n";
    assoc += stem + " rgb/" + stem + ".png " + stem + " depth/" + stem + ".png\n";
  }
  WriteTextFile(seq + "/rgb.txt", rgb);
  WriteTextFile(seq + "/depth.txt", depth);
  if (associations) WriteTextFile(seq + "/associations.txt", assoc);
  return seq;
}
std::string FirstFrameFile(const std::string& seq, const std::string& kind) { return seq + "/" + kind + "/" + TumStamp(1.0) + ".png"; }

// A minimal SEQ/groundtruth (no parts, no interactions) for the two frames above; `parts` and
// `camera` replace the files' text when given.
void WriteGroundTruth(const std::string& seq, const std::string& parts = "", const std::string& camera = "") {
  const std::string gt = seq + "/groundtruth";
  fs::create_directories(gt + "/labels");
  fs::create_directories(gt + "/depth");
  WriteTextFile(gt + "/parts.json", parts.empty() ? R"({"frames": 2, "timestamps": [1.0, 1.1], "parts": []})" : parts);
  WriteTextFile(gt + "/camera.json",
                camera.empty() ? R"({"width": 32, "height": 24, "fx": 30, "fy": 30, "cx": 15.5, "cy": 11.5,
                                     "T_world_cam": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]})"
                               : camera);
  WriteTextFile(gt + "/interactions.json", R"({"interactions": []})");
}

// A RUN/ whose result.json holds `sequence` as its "sequence" object; the other files only exist
// (eval checks result.json's frames before it reads them).
std::string WriteRun(const TempDir& dir, const std::string& sequence) {
  const std::string run = dir / "run";
  fs::create_directories(run);
  WriteTextFile(run + "/result.json", "{\"sequence\": " + sequence + ", \"interactions\": []}");
  for (const char* f : {"model.ply", "trajectories.npy", "labels.npy"}) WriteTextFile(run + "/" + f, "x");
  return run;
}

// ---------------------------------------------------------------------------------------------
// Defect 3 / 12: image headers that claim a huge size are refused from the header.

TEST(BadImage, HugeHeaderIsRefusedBeforeAnyPixelBuffer) {
  TempDir dir;
  const std::string gray = dir / "bomb16.png", rgb = dir / "bomb8.png";
  WriteTextFile(gray, PngHeader(100000, 100000, 16, 0));
  WriteTextFile(rgb, PngHeader(100000, 100000, 8, 2));
  EXPECT_EQ(ReadTextFile(gray).size(), 68u);
  AllocationWatch watch;
  ExpectMessage(ErrorOf([&] { ReadUint16Png(gray); }), gray, "100000x100000 pixels, more than cmx reads");
  ExpectMessage(ErrorOf([&] { ReadColorPng(rgb); }), rgb, "100000x100000 pixels, more than cmx reads");
  // One side over the cap, few pixels: still refused.
  WriteTextFile(gray, PngHeader(kMaxImageSide + 1, 1, 16, 0));
  ExpectMessage(ErrorOf([&] { ReadUint16Png(gray); }), gray, "more than cmx reads");
  EXPECT_LT(watch.largest(), kSmallAllocation);
}

TEST(BadImage, SizeOtherThanTheCameraIsRefusedBeforeDecoding) {
  TempDir dir;
  const std::string seq = WriteSequence(dir);
  const RgbdSequenceReader reader(seq);
  // 10000x10000 is within the absolute cap (the old reader allocated 574 MB for it): the
  // camera's 32x24 refuses it from the header.
  const std::string depth = FirstFrameFile(seq, "depth"), rgb = FirstFrameFile(seq, "rgb");
  const std::string depth_bytes = ReadTextFile(depth);
  WriteTextFile(depth, PngHeader(10000, 10000, 16, 0));
  {
    AllocationWatch watch;
    ExpectMessage(ErrorOf([&] { reader.ReadFrame(0); }), depth, "depth image is 10000x10000 but the camera is 32x24");
    EXPECT_LT(watch.largest(), kSmallAllocation);
  }
  WriteTextFile(depth, depth_bytes);
  WriteTextFile(rgb, PngHeader(10000, 10000, 8, 2));
  AllocationWatch watch;
  ExpectMessage(ErrorOf([&] { reader.ReadFrame(0); }), rgb, "color image is 10000x10000 but its depth image is 32x24");
  EXPECT_LT(watch.largest(), kSmallAllocation);
}

TEST(BadImage, GroundTruthImageOfAnotherSizeIsRefusedFromTheHeader) {
  TempDir dir;
  const std::string seq = WriteSequence(dir);
  WriteGroundTruth(seq);
  const GroundTruth gt = LoadGroundTruth(seq);
  const std::string labels = GtLabelPath(seq, 0);
  WriteTextFile(labels, PngHeader(10000, 10000, 16, 0));
  WriteTextFile(GtDepthPath(seq, 0), "unused");
  AllocationWatch watch;
  ExpectMessage(ErrorOf([&] { ComputeModelPointTruth(gt, {}, seq, 0); }), labels,
                "ground-truth label image is 10000x10000 but " + seq + "/groundtruth/camera.json is 32x24");
  EXPECT_LT(watch.largest(), kSmallAllocation);
}

TEST(BadImage, TruncatedPngIsReportedByCmxAloneNotByLibpng) {
  TempDir dir;
  const std::string path = dir / "d.png";
  WriteUint16Png(path, Depth16Image(32, 24, 1234));
  const std::string bytes = ReadTextFile(path);
  WriteTextFile(path, bytes.substr(0, bytes.size() / 2));
  ::testing::internal::CaptureStderr();
  const std::string m = ErrorOf([&] { ReadUint16Png(path); });
  const std::string stderr_text = ::testing::internal::GetCapturedStderr();
  ExpectMessage(m, path, "corrupt or truncated PNG");
  EXPECT_EQ(stderr_text.find("libpng error"), std::string::npos) << stderr_text;
  // An intact file still reads (the chunk walk stops at IEND).
  WriteTextFile(path, bytes);
  EXPECT_EQ(ReadUint16Png(path).data, Depth16Image(32, 24, 1234).data);
}

// ---------------------------------------------------------------------------------------------
// Defect 7: a FIFO in place of an input file is refused at once instead of blocking forever.

// Runs f() with a time limit; if it blocks, the FIFO is opened for writing and closed again so
// the blocked reader sees end-of-file and the test fails instead of hanging.
std::string PromptErrorOf(const std::function<void()>& f, const std::string& fifo) {
  auto result = std::async(std::launch::async, [f] {
    try {
      f();
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  });
  if (result.wait_for(std::chrono::seconds(10)) != std::future_status::ready) {
    ADD_FAILURE() << "blocked reading the FIFO " << fifo;
    while (result.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
      const int fd = ::open(fifo.c_str(), O_WRONLY | O_NONBLOCK);
      if (fd >= 0) ::close(fd);
    }
  }
  return result.get();
}

void MakeFifo(const std::string& path) {
  std::error_code ec;
  fs::remove(path, ec);
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0) << path;
}

void ExpectFifoRefused(const std::string& fifo, const std::function<void()>& f) {
  ExpectMessage(PromptErrorOf(f, fifo), fifo, "not a regular file (a FIFO)");
}

TEST(FifoInput, SequenceFilesAreRefused) {
  for (const char* name : {"camera.json", "associations.txt"}) {
    TempDir dir;
    const std::string seq = WriteSequence(dir);
    MakeFifo(seq + "/" + name);
    ExpectFifoRefused(seq + "/" + name, [&] { RgbdSequenceReader r(seq); });
  }
  for (const char* name : {"rgb.txt", "depth.txt"}) {
    TempDir dir;
    const std::string seq = WriteSequence(dir, /*associations=*/false);
    MakeFifo(seq + "/" + name);
    ExpectFifoRefused(seq + "/" + name, [&] { RgbdSequenceReader r(seq); });
  }
  for (const char* kind : {"depth", "rgb"}) {
    TempDir dir;
    const std::string seq = WriteSequence(dir);
    const RgbdSequenceReader reader(seq);
    MakeFifo(FirstFrameFile(seq, kind));
    ExpectFifoRefused(FirstFrameFile(seq, kind), [&] { reader.ReadFrame(0); });
  }
}

TEST(FifoInput, RunAndGroundTruthFilesAreRefused) {
  TempDir dir;
  for (const auto& [name, read] : std::vector<std::pair<std::string, std::function<void(const std::string&)>>>{
           {"poses.txt", [](const std::string& p) { ReadTumTrajectory(p); }},
           {"model.ply", [](const std::string& p) { ReadPly(p); }},
           {"labels.npy", [](const std::string& p) { ReadNpy(p); }},
           {"camera.json", [](const std::string& p) { ReadCameraJson(p); }},
           {"frame.exr", [](const std::string& p) { ReadFloatExr(p); }}}) {
    MakeFifo(dir / name);
    ExpectFifoRefused(dir / name, [&] { read(dir / name); });
  }
  const std::string seq = WriteSequence(dir);
  WriteGroundTruth(seq);
  const GroundTruth gt = LoadGroundTruth(seq);
  MakeFifo(GtLabelPath(seq, 0));
  WriteTextFile(GtDepthPath(seq, 0), "unused");
  ExpectFifoRefused(GtLabelPath(seq, 0), [&] { ComputeModelPointTruth(gt, {}, seq, 0); });
  MakeFifo(seq + "/groundtruth/parts.json");
  ExpectFifoRefused(seq + "/groundtruth/parts.json", [&] { LoadGroundTruth(seq); });
}

// ---------------------------------------------------------------------------------------------
// Defect 5 / 12: PLY headers are validated before any copy or reservation.

std::string Ply(const std::string& body) { return "ply\nformat binary_little_endian 1.0\n" + body + "end_header\n"; }

TEST(BadPly, PropertiesThatDoNotMatchTheCopiesAreRefused) {
  TempDir dir;
  const std::string path = dir / "model.ply";
  auto error = [&](const std::string& text) {
    WriteTextFile(path, text);
    return ErrorOf([&] { ReadPly(path); });
  };
  // x only: the old reader copied 12 bytes out of a 4-byte vertex (heap over-read).
  ExpectMessage(error(Ply("element vertex 1\nproperty float x\n") + std::string(4, '\0')), path,
                "x y z must be consecutive float properties");
  ExpectMessage(error(Ply("element vertex 1\nproperty uchar x\nproperty float y\nproperty float z\n") + std::string(9, '\0')),
                path, "x y z must be consecutive float properties");
  const std::string xyz = "element vertex 1\nproperty float x\nproperty float y\nproperty float z\n";
  ExpectMessage(error(Ply(xyz + "property int u\n") + std::string(16, '\0')), path, "u v must be consecutive int properties");
  ExpectMessage(error(Ply(xyz + "property int v\n") + std::string(16, '\0')), path, "u v must be consecutive int properties");
  ExpectMessage(error(Ply(xyz + "property float nx\n") + std::string(16, '\0')), path, "nx ny nz must be consecutive float");
  ExpectMessage(error(Ply(xyz + "property float red\nproperty uchar green\nproperty uchar blue\n") + std::string(18, '\0')),
                path, "red green blue must be consecutive uchar");
  ExpectMessage(error(Ply(xyz + "property float label\n") + std::string(16, '\0')), path, "property label must be uchar");
  ExpectMessage(error(Ply(xyz + "property float128 w\n") + std::string(16, '\0')), path, "unknown property type \"float128\"");
  ExpectMessage(error(Ply(xyz + "property list uchar int vertex_indices\n") + std::string(13, '\0')), path,
                "list properties are not supported");
  ExpectMessage(error(Ply(xyz + "property float x\n") + std::string(16, '\0')), path, "property x appears twice");
  ExpectMessage(error(Ply("element vertex 0\n")), path, "PLY vertex has no x y z");
  ExpectMessage(error("ply\nformat ascii 1.0\n" + xyz + "end_header\n0 0 0\n"), path, "only binary little-endian");
  ExpectMessage(error(Ply("element face 1\nproperty list uchar int vertex_indices\n" + xyz) + std::string(40, '\0')), path,
                "element face has a list property");
}

TEST(BadPly, CountsAreParsedStrictlyAndCheckedAgainstTheFileSize) {
  TempDir dir;
  const std::string path = dir / "model.ply";
  const std::string props = "property float x\nproperty float y\nproperty float z\n"
                            "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar label\n";
  auto error = [&](const std::string& count, size_t data_bytes) {
    WriteTextFile(path, Ply("element vertex " + count + "\n" + props) + std::string(data_bytes, '\0'));
    return ErrorOf([&] { ReadPly(path); });
  };
  AllocationWatch watch;
  // 2^60 vertices of 16 bytes: n * stride wraps to 0, and the old reader reserved 2^60 points.
  ExpectMessage(error("1152921504606846976", 32), path, "truncated PLY data: element vertex claims 1152921504606846976");
  ExpectMessage(error("3", 32), path, "truncated PLY data");
  for (const char* bad : {"-1", "abc", "12abc", "1e3", "99999999999999999999999"})
    ExpectMessage(error(bad, 32), path, std::string("count \"") + bad + "\" is not a non-negative integer");
  EXPECT_LT(watch.largest(), kSmallAllocation);
}

TEST(BadPly, OtherElementsAreSkippedOrIgnoredCorrectly) {
  TempDir dir;
  const std::string path = dir / "model.ply";
  // A fixed-size element before the vertices is skipped; a face list after them is not read.
  std::string data = std::string(2 * 3, '\x7f');  // element camera: 2 entries of 3 uchar
  const float xyz[3] = {0.5f, -1.f, 2.f};
  data.append(reinterpret_cast<const char*>(xyz), 12);
  data += std::string("\x03\x00\x00\x00\x00", 5);  // a face: count 3, then (truncated) indices
  WriteTextFile(path, Ply("comment made by hand\nelement camera 2\nproperty uchar a\nproperty uint8 b\nproperty int8 c\n"
                          "element vertex 1\nproperty float32 x\nproperty float y\nproperty float z\n"
                          "element face 1\nproperty list uchar int vertex_indices\n") +
                          data);
  const PointCloud c = ReadPly(path);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c.points[0], Eigen::Vector3f(0.5f, -1.f, 2.f));
  EXPECT_TRUE(c.colors.empty());
}

TEST(BadPly, WriterOutputStillReadsBackByteIdentically) {
  TempDir dir;
  PointCloud c;
  for (int i = 0; i < 5; ++i) {
    c.points.emplace_back(0.1f * i, -0.2f * i, 1.f + i);
    c.normals.emplace_back(0, 0, -1);
    c.colors.emplace_back(i / 4.f, 1 - i / 4.f, 0.5f);
    c.pixels.emplace_back(3 * i, 2 * i);
  }
  const std::vector<uint8_t> labels = {0, 1, 2, 3, 255};
  WritePly(dir / "a.ply", c, &labels);
  std::vector<uint8_t> got;
  const PointCloud r = ReadPly(dir / "a.ply", &got);
  WritePly(dir / "b.ply", r, &got);
  EXPECT_EQ(ReadTextFile(dir / "a.ply"), ReadTextFile(dir / "b.ply"));
  PointCloud bare;  // no normals, labels or pixels
  bare.points.emplace_back(1, 2, 3);
  bare.colors.emplace_back(0, 1, 0);
  WritePly(dir / "c.ply", bare);
  WritePly(dir / "d.ply", ReadPly(dir / "c.ply"));
  EXPECT_EQ(ReadTextFile(dir / "c.ply"), ReadTextFile(dir / "d.ply"));
}

// ---------------------------------------------------------------------------------------------
// Defect 12: npy shapes are parsed strictly (no bare "stoul", no wrapped products).

std::string Npy(const std::string& dtype, const std::string& shape, const std::string& data) {
  std::string header = "{'descr': '" + dtype + "', 'fortran_order': False, 'shape': " + shape + ", }";
  header += std::string((64 - (10 + header.size() + 1) % 64) % 64, ' ') + "\n";
  std::string out = "\x93NUMPY";
  out += '\x01';
  out += '\x00';
  out += static_cast<char>(header.size() & 0xff);
  out += static_cast<char>(header.size() >> 8);
  return out + header + data;
}

TEST(BadNpy, ShapesAreParsedStrictly) {
  TempDir dir;
  const std::string path = dir / "labels.npy";
  auto error = [&](const std::string& shape, const std::string& data = "") {
    WriteTextFile(path, Npy("|u1", shape, data));
    return ErrorOf([&] { ReadNpy(path); });
  };
  for (const char* bad : {"(99999999999999999999999,)", "(-1,)", "(3,abc)", "(2,,3)", "(,)", "(1.5,)"})
    ExpectMessage(error(bad), path, std::string("malformed .npy shape ") + bad);
  // The product wraps to 0 in 64 bits: the old reader accepted it with no data at all.
  ExpectMessage(error("(4294967296, 4294967296, 16)"), path, "shape (4294967296, 4294967296, 16) is impossibly large");
  ExpectMessage(error("(3,)", "ab"), path, "data size does not match the shape (3,)");
  WriteTextFile(path, Npy("<f4", "(2, 1)", std::string(8, '\0')));
  EXPECT_EQ(ReadNpy(path).shape, (std::vector<size_t>{2, 1}));
  WriteTextFile(path, Npy("|u1", "()", "x"));
  EXPECT_TRUE(ReadNpy(path).shape.empty());
}

// ---------------------------------------------------------------------------------------------
// Defect 8 / 12: JSON integers are range-checked, mistyped values named.

TEST(BadJsonInteger, CameraWidthIsNotTruncated) {
  TempDir dir;
  const std::string path = dir / "camera.json";
  // 4294967456 = 2^32 + 160: get<int>() read it as 160, which fits cx = 79.5.
  WriteTextFile(path, R"({"width": 4294967456, "height": 120, "fx": 100, "fy": 100, "cx": 79.5, "cy": 59.5})");
  ExpectMessage(ErrorOf([&] { ReadCameraJson(path); }), path, "field 'width' must be an integer in [1, 16384] (got 4294967456)");
  WriteTextFile(path, R"({"width": 160, "height": -120, "fx": 100, "fy": 100, "cx": 79.5, "cy": 59.5})");
  ExpectMessage(ErrorOf([&] { ReadCameraJson(path); }), path, "field 'height' must be an integer in [1, 16384] (got -120)");
  WriteTextFile(path, R"({"width": "160", "height": 120, "fx": 100, "fy": 100, "cx": 79.5, "cy": 59.5})");
  ExpectMessage(ErrorOf([&] { ReadCameraJson(path); }), path, "field 'width' must be an integer in [1, 16384] (got \"160\")");
  WriteTextFile(path, R"({"width": 18446744073709551615, "height": 120, "fx": 100, "fy": 100, "cx": 79.5, "cy": 59.5})");
  ExpectMessage(ErrorOf([&] { ReadCameraJson(path); }), path, "field 'width' must be an integer");
  // Valid files read as before.
  WriteTextFile(path, R"({"width": 160, "height": 120, "fx": 100, "fy": 100, "cx": 79.5, "cy": 59.5})");
  EXPECT_EQ(ReadCameraJson(path).width, 160);
}

TEST(BadJsonInteger, EvalResultFramesAreRangeCheckedAndTyped) {
  TempDir dir;
  const std::string seq = WriteSequence(dir);
  WriteGroundTruth(seq);
  const std::string result = dir / "run/result.json";
  auto error = [&](const std::string& sequence) {
    const std::string run = WriteRun(dir, sequence);
    return ErrorOf([&] { EvaluateRun(seq, run); });
  };
  // 4294967308 = 2^32 + 12, read as 12 before.
  ExpectMessage(error(R"({"frames": 4294967308})"), result,
                "field 'sequence.frames' must be an integer in [1, 10000000] (got 4294967308)");
  // first_frame + frames overflowed int (undefined behaviour) before.
  ExpectMessage(error(R"({"frames": 2, "first_frame": 2147483647})"), result,
                "field 'sequence.first_frame' must be an integer in [0, 10000000] (got 2147483647)");
  // A string where a number belongs: a bare "[json.exception.type_error.302]" before.
  ExpectMessage(error(R"({"frames": 2, "first_frame": "0"})"), result,
                "field 'sequence.first_frame' must be an integer in [0, 10000000] (got \"0\")");
  ExpectMessage(error(R"({"frames": "2"})"), result, "field 'sequence.frames' must be an integer in [1, 10000000] (got \"2\")");
  ExpectMessage(error(R"({"frames": 2, "timestamps": ["a", 1.1]})"), result,
                "field 'sequence.timestamps[0]' must be a number (got \"a\")");
  // A consistent run whose frames pass the sequence's end (checked once the folder is read).
  RunFolder past_end;
  past_end.model.points = {Eigen::Vector3f(0, 0, 1)};
  past_end.model.normals = {Eigen::Vector3f(0, 0, -1)};
  past_end.model.pixels = {Eigen::Vector2i(0, 0)};
  past_end.labels = {0};
  past_end.trajectories = PointTrajectories(2, 1);
  past_end.first_frame = 1;
  past_end.result = {{"sequence", {{"frames", 2}, {"first_frame", 1}}}};
  fs::remove_all(dir / "run");
  fs::create_directories(dir / "run");
  WriteRunFolderFiles(dir / "run", past_end);
  ExpectMessage(ErrorOf([&] { EvaluateRun(seq, dir / "run"); }), result, "the run covers frames 1..2 but");
}

TEST(BadJsonInteger, GroundTruthIntegersAreRangeChecked) {
  TempDir dir;
  const std::string seq = WriteSequence(dir);
  const std::string parts = seq + "/groundtruth/parts.json", camera = seq + "/groundtruth/camera.json";
  // 4294967298 = 2^32 + 2: read as 2 frames before, matching the two timestamps.
  WriteGroundTruth(seq, R"({"frames": 4294967298, "timestamps": [1.0, 1.1], "parts": []})");
  ExpectMessage(ErrorOf([&] { LoadGroundTruth(seq); }), parts, "field 'frames' must be an integer in [1, 10000000] (got 4294967298)");
  WriteGroundTruth(seq, R"({"frames": 2, "timestamps": [1.0, 1.1], "parts": [{"id": 1, "role": 5}]})");
  ExpectMessage(ErrorOf([&] { LoadGroundTruth(seq); }), parts, "field 'parts[0].role' must be a string (got 5)");
  WriteGroundTruth(seq, R"({"frames": 2, "timestamps": [1.0, 1.1], "parts": [{"id": 4294967297, "role": "static"}]})");
  ExpectMessage(ErrorOf([&] { LoadGroundTruth(seq); }), parts, "field 'parts[0].id' must be an integer");
  WriteGroundTruth(seq, "", R"({"width": 4294967328, "height": 24, "fx": 30, "fy": 30, "cx": 15.5, "cy": 11.5,
                                "T_world_cam": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]})");
  ExpectMessage(ErrorOf([&] { LoadGroundTruth(seq); }), camera, "field 'width' must be an integer in [1, 16384] (got 4294967328)");
}

TEST(BadJsonInteger, RobotJsonFramesAreNotTruncated) {
  TempDir dir;
  const std::string path = dir / "robot.json";
  // 4294967299 = 2^32 + 3, read as frame 3 before.
  WriteTextFile(path, R"({"interactions": [{"onset_frame": 4294967299, "offset_frame": 5, "grasp": null,
                                            "articulation": {"type": "free", "confidence": 0.5}}]})");
  ExpectMessage(ErrorOf([&] { ReadRobotJson(path); }), path,
                "field 'interactions[0].onset_frame' must be an integer in [0, 10000000] (got 4294967299)");
}

#ifdef CMX_TEST_RENDER
TEST(BadJsonInteger, RenderRunFieldsAreRangeCheckedAndTyped) {
  TempDir dir;
  SyntheticRunSpec spec;
  spec.width = 64;
  spec.height = 48;
  spec.frames = 12;
  spec.onset = 3;
  spec.offset = 6;
  spec.pixel_stride = 4;
  const std::string run = dir / "run", seq = dir / "seq", result = run + "/result.json";
  WriteSyntheticRun(run, seq, spec);
  const Json good = ReadJsonFile(result);
  auto error = [&](const std::function<void(Json&)>& edit) {
    Json j = good;
    edit(j);
    WriteJsonFile(result, j);
    return ErrorOf([&] { RenderRun(run, seq, dir / "fig"); });
  };
  // 2^32 + 12 was read as 12, the sequence's length: accepted silently.
  ExpectMessage(error([](Json& j) { j["sequence"]["frames"] = 4294967308LL; }), result,
                "field 'sequence.frames' must be an integer in [1, 10000000] (got 4294967308)");
  ExpectMessage(error([](Json& j) { j["sequence"]["first_frame"] = 2147483647; }), result,
                "field 'sequence.first_frame' must be an integer in [0, 10000000] (got 2147483647)");
  ExpectMessage(error([](Json& j) { j["sequence"]["timestamps"][0] = "a"; }), result,
                "field 'sequence.timestamps[0]' must be a number (got \"a\")");
  ExpectMessage(error([](Json& j) { j["interactions"][0]["onset_frame"] = "3"; }), result,
                "field 'interactions[0].onset_frame' must be an integer in [0, 10000000] (got \"3\")");
  ExpectMessage(error([](Json& j) { j["sequence"]["sequence_frames"] = 4294967308LL; }), result,
                "field 'sequence.sequence_frames' must be an integer in [1, 10000000] (got 4294967308)");
}
#endif

}  // namespace
}  // namespace cmx
