// FrameStore: each frame read once while it fits the budget, the same bytes when read again,
// and the same answers from parallel callers.
#include <gtest/gtest.h>

#include <omp.h>

#include <fstream>
#include <vector>

#include "core/backproject.h"
#include "core/frame_store.h"
#include "core/sequence.h"
#include "support/small_camera.h"
#include "support/temp_dir.h"

namespace cmx {
namespace {

constexpr int kFrames = 4;
constexpr size_t kAll = size_t{1} << 30;  // a budget every test sequence fits

// A slanted, textured plane that moves 1 cm per frame, with a hole of missing depth.
std::string WritePlaneSequence(const testing::TempDir& dir) {
  const Camera c = testing::SmallCamera();
  const std::string seq = dir / "seq";
  RgbdSequenceWriter writer(seq, c);
  for (int i = 0; i < kFrames; ++i) {
    RgbdFrame f;
    f.index = i;
    f.timestamp = i / 30.0;
    f.depth = DepthImage(c.width, c.height);
    f.color = ColorImage(c.width, c.height);
    for (int v = 0; v < c.height; ++v)
      for (int u = 0; u < c.width; ++u) {
        *f.depth.at(u, v) = (u > 10 && u < 14 && v > 5 && v < 9) ? 0.f : (5000 + 10 * u + 4 * v + 50 * i) / 5000.f;
        uint8_t* rgb = f.color.at(u, v);
        rgb[0] = static_cast<uint8_t>(40 + 6 * u);
        rgb[1] = static_cast<uint8_t>(30 + 9 * v);
        rgb[2] = static_cast<uint8_t>(((u / 4 + v / 4) % 2) * 200);
      }
    writer.Write(f);
  }
  writer.Finish();
  return seq;
}

void ExpectSameCloud(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.colors, b.colors);
  EXPECT_EQ(a.pixels, b.pixels);
}

TEST(FrameStore, KeepsEachFrameItReadForTheLaterStages) {
  const testing::TempDir dir;
  const RgbdSequenceReader seq(WritePlaneSequence(dir));
  BackProjectOptions bp;
  bp.pixel_stride = 1;
  const FrameStore store(seq, bp, kAll);
  for (int i = 0; i < kFrames; ++i) store.Read(i);
  EXPECT_EQ(store.images_read(), 2 * kFrames);  // a depth and a colour image per frame
  for (int i = 0; i < kFrames; ++i) {
    const RgbdFrame direct = seq.ReadFrame(i);
    ExpectSameCloud(store.Cloud(i), BackProjectFrame(direct, seq.camera(), bp));
    EXPECT_EQ(store.Depth(i).data, direct.depth.data);
  }
  EXPECT_EQ(store.images_read(), 2 * kFrames) << "a kept frame was read again";
  EXPECT_GT(store.bytes_kept(), 0u);
}

// The object stage's clouds: without a depth filter the kept ones; with one, the raw depth's
// cloud (read again), while Cloud() is the filtered one the tracker gets.
TEST(FrameStore, UnfilteredCloudsAreTheRawDepths) {
  const testing::TempDir dir;
  const RgbdSequenceReader seq(WritePlaneSequence(dir));
  BackProjectOptions bp;
  bp.pixel_stride = 1;
  const FrameStore plain(seq, bp, kAll);
  ExpectSameCloud(plain.UnfilteredCloud(1), plain.Cloud(1));
  EXPECT_EQ(plain.images_read(), 2) << "the kept cloud is the unfiltered one";
  bp.depth_filter_radius = 2.0 / seq.camera().fx;
  // The plane is noise-free: by default the filter leaves it raw, and the kept cloud is the raw
  // one (kept first: the order of a call's arguments is the compiler's).
  const FrameStore gated(seq, bp, kAll);
  const PointCloud kept = gated.Cloud(1);
  ExpectSameCloud(gated.UnfilteredCloud(1), kept);
  EXPECT_EQ(gated.images_read(), 2) << "a frame the filter left raw is not read again";
  bp.depth_filter_min_noise = 0;  // filter it anyway
  const FrameStore filtered(seq, bp, kAll);
  BackProjectOptions raw = bp;
  raw.depth_filter_radius = 0;
  ExpectSameCloud(filtered.UnfilteredCloud(1), BackProjectFrame(seq.ReadFrame(1), seq.camera(), raw));
  EXPECT_NE(filtered.Cloud(1).points, filtered.UnfilteredCloud(1).points);
}

TEST(FrameStore, FramesBeyondTheBudgetAreReadAgainWithTheSameBytes) {
  const testing::TempDir dir;
  const RgbdSequenceReader seq(WritePlaneSequence(dir));
  const BackProjectOptions bp;
  const FrameStore all(seq, bp, kAll);
  const PointCloud first = all.Cloud(1);
  const size_t one_frame = all.bytes_kept();
  ASSERT_GT(one_frame, 0u);

  const FrameStore none(seq, bp, 0);
  ExpectSameCloud(none.Cloud(1), first);
  ExpectSameCloud(none.Cloud(1), first);
  EXPECT_EQ(none.images_read(), 4);
  EXPECT_EQ(none.bytes_kept(), 0u);

  // Room for one frame: the first frame read is kept, the next is not.
  const FrameStore one(seq, bp, one_frame);
  one.Cloud(1);
  one.Cloud(2);
  const long reads = one.images_read();
  one.Cloud(1);
  EXPECT_EQ(one.images_read(), reads);
  one.Cloud(2);
  EXPECT_EQ(one.images_read(), reads + 2);
  EXPECT_EQ(one.bytes_kept(), one_frame);
}

TEST(FrameStore, ParallelCallersGetTheSameClouds) {
  const testing::TempDir dir;
  const RgbdSequenceReader seq(WritePlaneSequence(dir));
  const BackProjectOptions bp;
  const FrameStore store(seq, bp, kAll);
  std::vector<PointCloud> got(4 * kFrames);
#pragma omp parallel for schedule(dynamic, 1) num_threads(4)
  for (int k = 0; k < 4 * kFrames; ++k) got[k] = store.Cloud(k % kFrames);
  for (int k = 0; k < 4 * kFrames; ++k)
    ExpectSameCloud(got[k], BackProjectFrame(seq.ReadFrame(k % kFrames), seq.camera(), bp));
  EXPECT_LE(store.images_read(), 2 * 4 * kFrames);
}

// The tracker and the object stage name the frame they will ask for next; its images are decoded
// on a second thread. The answers are the same bytes, a hint for another frame is dropped, and a
// bad image fails the call that asks for it, not the hint.
TEST(FrameStore, ReadAheadGivesTheSameFramesAndItsErrorsAtTheirCall) {
  const int threads = omp_get_max_threads();
  omp_set_num_threads(2);  // on one thread ReadAhead does nothing
  const testing::TempDir dir;
  const std::string folder = WritePlaneSequence(dir);
  const RgbdSequenceReader seq(folder);
  BackProjectOptions bp;
  bp.depth_filter_radius = 2.0 / seq.camera().fx;
  bp.depth_filter_min_noise = 0;  // filtered: the unfiltered clouds are decoded again
  const FrameStore ahead(seq, bp, kAll), plain(seq, bp, kAll);
  for (int i = 0; i < kFrames; ++i) {
    const FrameStore::Frame a = ahead.Read(i), p = plain.Read(i);
    ahead.ReadAhead(i + 1, FrameStore::Use::kRead);
    ExpectSameCloud(a.cloud, p.cloud);
    EXPECT_EQ(a.images.depth.data, p.images.depth.data);
    EXPECT_EQ(a.images.color.data, p.images.color.data);
  }
  ahead.ReadAhead(3, FrameStore::Use::kUnfilteredCloud);
  ExpectSameCloud(ahead.UnfilteredCloud(1), plain.UnfilteredCloud(1));  // the hint for 3 dropped
  ahead.ReadAhead(2, FrameStore::Use::kUnfilteredCloud);
  ExpectSameCloud(ahead.UnfilteredCloud(2), plain.UnfilteredCloud(2));
  EXPECT_EQ(ahead.images_read(), plain.images_read());
  ahead.ReadAhead(kFrames, FrameStore::Use::kRead);  // out of range: nothing

  std::ofstream(seq.depth_path(3), std::ios::binary | std::ios::trunc) << "not a png";
  const FrameStore broken(seq, BackProjectOptions{}, kAll);
  EXPECT_NO_THROW(broken.ReadAhead(3, FrameStore::Use::kRead));
  EXPECT_THROW(broken.Read(3), std::exception);
  omp_set_num_threads(threads);
}

TEST(FrameStore, AFrameOutsideTheSequenceIsRefused) {
  const testing::TempDir dir;
  const RgbdSequenceReader seq(WritePlaneSequence(dir));
  const FrameStore store(seq, BackProjectOptions{}, kAll);
  EXPECT_THROW(store.Cloud(kFrames), std::out_of_range);
  EXPECT_THROW(store.Depth(-1), std::out_of_range);
  BackProjectOptions bad;
  bad.pixel_stride = 0;
  EXPECT_THROW(FrameStore(seq, bad, kAll), std::invalid_argument);
}

}  // namespace
}  // namespace cmx
