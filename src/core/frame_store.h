#pragma once
// The frames of one run, one source for every stage: the first stage to ask for a frame reads
// and back-projects it, and its depth and cloud are kept (within a memory budget) for every later
// stage, so the tracker, the object stage and the frame evidence can share one read per frame.
// Frames beyond the budget are read again on demand; the results are the same bytes either way.
#include <cstddef>
#include <future>
#include <map>
#include <mutex>

#include "core/backproject.h"
#include "core/point_cloud.h"
#include "core/sequence.h"

namespace cmx {

class FrameStore {
 public:
  /// Frames of `sequence` (which must outlive the store), back-projected with `cloud_options`;
  /// at most `budget_bytes` of depth images and clouds are kept.
  FrameStore(const RgbdSequenceReader& sequence, const BackProjectOptions& cloud_options, size_t budget_bytes);

  const RgbdSequenceReader& sequence() const { return sequence_; }
  const Camera& camera() const { return sequence_.camera(); }
  const BackProjectOptions& cloud_options() const { return cloud_options_; }

  struct Frame {
    RgbdFrame images;  ///< depth and colour
    PointCloud cloud;  ///< back-projected with cloud_options()
  };
  /// Frame i's images (always read from disk: the colour is not kept) and its cloud (a copy of
  /// the kept one, or back-projected and kept when it fits).
  Frame Read(int i) const;
  /// Frame i's cloud: a copy of the kept one, or read and back-projected.
  PointCloud Cloud(int i) const;
  /// Frame i's cloud of the raw depth: Cloud(i) when cloud_options() filter no depth or the kept
  /// frame's depth was left raw (DepthFilterApplies), else read and back-projected again with
  /// the depth filter off (not kept). The object stage's rigid
  /// tracking fits the sensor's own surfaces: on smoothed depth its model drifts along the
  /// blended edges (docs/object.md).
  PointCloud UnfilteredCloud(int i) const;
  /// Frame i's depth [m]: a copy of the kept one, or read.
  DepthImage Depth(int i) const;

  /// What a caller will ask of a frame next (ReadAhead).
  enum class Use { kRead, kUnfilteredCloud };
  /// A hint: the caller will next ask for frame i (Read or UnfilteredCloud). Where that call
  /// would decode the frame's images, they are decoded now on a second thread, while the caller
  /// works on the current frame; the next call for frame i takes them (another frame's request
  /// discards them). Nothing on one OpenMP thread (--threads 1), nor for a frame out of range.
  /// The results are the same bytes either way; decoding errors surface at the call for frame i.
  void ReadAhead(int i, Use use) const;

  /// Image files decoded so far (a depth image or a colour image counts one each).
  long images_read() const;
  size_t bytes_kept() const;

 private:
  struct Kept {
    DepthImage depth;
    PointCloud cloud;
  };
  void Keep(int i, const DepthImage& depth, const PointCloud& cloud) const;
  const Kept* Find(int i) const;  // with mutex_ held
  RgbdFrame Images(int i) const;  // the read-ahead's images of frame i, else decoded here

  const RgbdSequenceReader& sequence_;
  BackProjectOptions cloud_options_;
  size_t budget_bytes_;
  mutable std::mutex mutex_;
  mutable std::map<int, Kept> kept_;
  mutable size_t bytes_kept_ = 0;
  mutable long images_read_ = 0;
  mutable std::mutex ahead_mutex_;
  mutable int ahead_frame_ = -1;
  mutable std::future<RgbdFrame> ahead_;  // frame ahead_frame_'s images, being decoded
};

}  // namespace cmx
