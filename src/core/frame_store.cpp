#include "core/frame_store.h"

#include <omp.h>

namespace cmx {
namespace {

size_t BytesOf(const DepthImage& d) { return d.data.size() * sizeof(float); }
size_t BytesOf(const PointCloud& c) {
  return c.points.size() * sizeof(Eigen::Vector3f) + c.normals.size() * sizeof(Eigen::Vector3f) +
         c.colors.size() * sizeof(Eigen::Vector3f) + c.pixels.size() * sizeof(Eigen::Vector2i);
}

}  // namespace

FrameStore::FrameStore(const RgbdSequenceReader& sequence, const BackProjectOptions& cloud_options, size_t budget_bytes)
    : sequence_(sequence), cloud_options_(cloud_options), budget_bytes_(budget_bytes) {
  cloud_options_.Check();
}

const FrameStore::Kept* FrameStore::Find(int i) const {
  const auto it = kept_.find(i);
  return it == kept_.end() ? nullptr : &it->second;
}

void FrameStore::Keep(int i, const DepthImage& depth, const PointCloud& cloud) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  if (Find(i)) return;
  const size_t bytes = BytesOf(depth) + BytesOf(cloud);
  if (bytes_kept_ + bytes > budget_bytes_) return;  // checked before anything is copied
  kept_.emplace(i, Kept{depth, cloud});
  bytes_kept_ += bytes;
}

RgbdFrame FrameStore::Images(int i) const {
  std::future<RgbdFrame> ahead;
  {
    const std::lock_guard<std::mutex> lock(ahead_mutex_);
    if (ahead_frame_ == i) ahead = std::move(ahead_);
    ahead_frame_ = -1;
  }
  return ahead.valid() ? ahead.get() : sequence_.ReadFrame(i);
}

void FrameStore::ReadAhead(int i, Use use) const {
  if (i < 0 || i >= sequence_.size() || omp_get_max_threads() < 2) return;
  if (use == Use::kUnfilteredCloud) {  // the kept cloud, where it is the raw depth's
    const std::lock_guard<std::mutex> lock(mutex_);
    const Kept* kept = Find(i);
    if (kept && (DepthFilterRadiusPx(cloud_options_, camera()) == 0 || !DepthFilterApplies(kept->depth, cloud_options_, camera())))
      return;
  }
  const std::lock_guard<std::mutex> lock(ahead_mutex_);
  if (ahead_frame_ == i) return;
  if (ahead_.valid()) ahead_.wait();  // a discarded read-ahead finishes before the next starts
  ahead_frame_ = i;
  ahead_ = std::async(std::launch::async, [this, i] { return sequence_.ReadFrame(i); });
}

FrameStore::Frame FrameStore::Read(int i) const {
  Frame f;
  f.images = Images(i);
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    images_read_ += 2;
    if (const Kept* k = Find(i)) {
      f.cloud = k->cloud;
      return f;
    }
  }
  f.cloud = BackProjectFrame(f.images, camera(), cloud_options_);
  Keep(i, f.images.depth, f.cloud);
  return f;
}

PointCloud FrameStore::Cloud(int i) const {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (const Kept* k = Find(i)) return k->cloud;
  }
  return std::move(Read(i).cloud);
}

PointCloud FrameStore::UnfilteredCloud(int i) const {
  if (DepthFilterRadiusPx(cloud_options_, camera()) == 0) return Cloud(i);
  const Kept* kept = nullptr;
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    kept = Find(i);  // entries are never removed: the pointer stays valid
  }
  // A frame whose depth the filter left as it was (noise-free): its cloud is the raw one.
  if (kept && !DepthFilterApplies(kept->depth, cloud_options_, camera())) return kept->cloud;
  RgbdFrame images = Images(i);
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    images_read_ += 2;
  }
  BackProjectOptions raw = cloud_options_;
  raw.depth_filter_radius = 0;
  return BackProjectFrame(images, camera(), raw);
}

DepthImage FrameStore::Depth(int i) const {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (const Kept* k = Find(i)) return k->depth;
    ++images_read_;
  }
  return sequence_.ReadDepth(i);
}

long FrameStore::images_read() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return images_read_;
}

size_t FrameStore::bytes_kept() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return bytes_kept_;
}

}  // namespace cmx
