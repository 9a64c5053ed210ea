#include "registration/correspondence.h"

#include <omp.h>

#include <algorithm>
#include <cmath>

#include "core/point_kdtree.h"
#include "registration/pixel_grid_nearest.h"

namespace cmx {

int CountPairs(const std::vector<int>& pairs) {
  return static_cast<int>(std::count_if(pairs.begin(), pairs.end(), [](int j) { return j >= 0; }));
}

int OverlayPairs(const std::vector<int>& given, std::vector<int>* pairs) {
  for (size_t i = 0; i < given.size(); ++i)
    if (given[i] >= 0) (*pairs)[i] = given[i];
  return CountPairs(*pairs);
}
namespace {

bool HasColors(const PointCloud& c) { return !c.colors.empty() && c.colors.size() == c.points.size(); }

void ToChromaticity(const std::vector<Eigen::Vector3f>& rgb, std::vector<Eigen::Vector3f>* out) {
  out->resize(rgb.size());
  const long long count = static_cast<long long>(rgb.size());
#pragma omp parallel for schedule(static)
  for (long long k = 0; k < count; ++k) (*out)[k] = Chromaticity(rgb[k]);
}

}  // namespace

Eigen::Vector3f Chromaticity(const Eigen::Vector3f& rgb) {
  const float sum = rgb.sum();
  return sum > 0.05f ? Eigen::Vector3f(rgb / sum) : Eigen::Vector3f::Constant(1.f / 3.f);
}

void FrameGrid::SetCamera(const Camera& camera, int pixel_stride) {
  camera_ = camera;
  cell_ = pixel_stride;
}

// The nearest point per cell (the first of equals, where several share one). Each thread fills
// its own band of grid rows, in point order: the same cells as one pass, without atomics.
void FrameGrid::Build(const PointCloud& frame) {
  width_ = (camera_.width + cell_ - 1) / cell_;
  height_ = (camera_.height + cell_ - 1) / cell_;
  z_.assign(static_cast<size_t>(width_) * height_, 0.f);
  index_.assign(z_.size(), -1);
  if (frame.pixels.size() != frame.size()) return;  // no pixels: every point counts as visible
  const size_t count = frame.size();
#pragma omp parallel
  {
    const int t = omp_get_thread_num(), threads = omp_get_num_threads();
    const int v_begin = static_cast<int>(static_cast<long long>(height_) * t / threads);
    const int v_end = static_cast<int>(static_cast<long long>(height_) * (t + 1) / threads);
    for (size_t k = 0; k < count; ++k) {
      const int gv = frame.pixels[k].y() / cell_;
      if (gv < v_begin || gv >= v_end) continue;
      const int gu = frame.pixels[k].x() / cell_;
      if (gu < 0 || gu >= width_) continue;
      const size_t c = static_cast<size_t>(gv) * width_ + gu;
      if (z_[c] == 0.f || frame.points[k].z() < z_[c]) {
        z_[c] = frame.points[k].z();
        index_[c] = static_cast<int>(k);
      }
    }
  }
}

bool FrameGrid::CellOf(const Eigen::Vector3f& p, int* gu, int* gv) const {
  if (p.z() <= 0.f) return false;
  const Eigen::Vector2f uv = camera_.Project(p);
  if (!camera_.InImage(uv.x(), uv.y())) return false;
  *gu = static_cast<int>(uv.x() + 0.5f) / cell_;
  *gv = static_cast<int>(uv.y() + 0.5f) / cell_;
  return *gu < width_ && *gv < height_;
}

bool FrameGrid::Visible(const Eigen::Vector3f& p, float margin) const {
  int gu, gv;
  if (!CellOf(p, &gu, &gv)) return false;
  const float z = z_[static_cast<size_t>(gv) * width_ + gu];
  return z == 0.f || z >= p.z() - margin;  // no depth there: unknown, keep
}

CorrespondenceSearch::CorrespondenceSearch(const NonRigidIcpOptions& options) : opt_(options) {}
CorrespondenceSearch::~CorrespondenceSearch() = default;

void CorrespondenceSearch::SetCamera(const Camera& camera, int pixel_stride) {
  camera_ = camera;
  grid_.SetCamera(camera, pixel_stride);
  has_camera_ = true;
}

void CorrespondenceSearch::Prepare(const PointCloud& state, const PointCloud& frame) {
  // The pixel grid's search: the kd-tree's pairs (but for the order of exactly equidistant
  // points) without building a tree of the frame every frame.
  if (has_camera_)
    grid_search_ = std::make_unique<PixelGridNearest>(frame, camera_);
  else
    tree_ = std::make_unique<PointKdTree>(frame.points);
  if (has_camera_ && opt_.occlusion_margin > 0) grid_.Build(frame);
  if (opt_.color_space == "chromaticity" && HasColors(state) && HasColors(frame)) {
    ToChromaticity(frame.colors, &frame_chroma_);
    ToChromaticity(state.colors, &state_chroma_);
  }
}

void CorrespondenceSearch::Release() {
  tree_.reset();
  grid_search_.reset();
}

int CorrespondenceSearch::Update(const std::vector<Eigen::Vector3f>& warped,
                                 const std::vector<Eigen::Vector3f>& warped_n, const PointCloud& state,
                                 const PointCloud& frame, std::vector<int>* corr_out) const {
  std::vector<int>& corr = *corr_out;
  const int n = static_cast<int>(warped.size());
  const PointKdTree* tree = tree_.get();
  const PixelGridNearest* search = grid_search_.get();
  const bool visibility = has_camera_ && opt_.occlusion_margin > 0;
  const float margin = static_cast<float>(opt_.occlusion_margin);
  const float max_d2 = static_cast<float>(opt_.max_distance * opt_.max_distance);
  const float min_cos = static_cast<float>(std::cos(opt_.max_normal_angle_deg * M_PI / 180.0));
  const bool use_color = opt_.max_color_difference < 1.8 && HasColors(state) && HasColors(frame);
  const bool chroma = opt_.color_space == "chromaticity";  // then Prepare() filled the *_chroma_ arrays
  const std::vector<Eigen::Vector3f>& ca = chroma ? state_chroma_ : state.colors;
  const std::vector<Eigen::Vector3f>& cb = chroma ? frame_chroma_ : frame.colors;
  const float max_c2 = static_cast<float>(opt_.max_color_difference * opt_.max_color_difference);
  const int k_max = opt_.correspondence_candidates;
#pragma omp parallel for schedule(dynamic, 64)
  for (int i = 0; i < n; ++i) {
    if (visibility && !grid_.Visible(warped[i], margin)) {
      corr[i] = -1;
      continue;
    }
    auto compatible = [&](int j) {
      return warped_n[i].dot(frame.normals[j]) >= min_cos &&
             (!use_color || (ca[i] - cb[j]).squaredNorm() <= max_c2);
    };
    // The nearest first: it is compatible for most points, and then it is the answer. The
    // previous pair bounds its distance (points move little between ICP iterations), which
    // prunes the search; the bound is an upper one, so the answer is the same.
    float bound = max_d2;
    if (corr[i] >= 0) bound = std::min(bound, (warped[i] - frame.points[corr[i]]).squaredNorm() * 1.0001f + 1e-12f);
    int j = search ? search->Nearest(warped[i], bound) : tree->Nearest(warped[i], bound);
    const bool look_further = j >= 0 && !compatible(j) && k_max > 1;  // none within reach: none further
    if (j >= 0 && !compatible(j)) j = -1;
    if (look_further) {
      int idx[kMaxCorrespondenceCandidates];
      float d2[kMaxCorrespondenceCandidates];
      const int found = search ? search->Knn(warped[i], k_max, max_d2, idx, d2) : tree->Knn(warped[i], k_max, idx, d2);
      for (int c = 0; c < found && d2[c] < max_d2; ++c) {
        if (compatible(idx[c])) {
          j = idx[c];
          break;
        }
      }
    }
    corr[i] = j;
  }
  return static_cast<int>(std::count_if(corr.begin(), corr.end(), [](int j) { return j >= 0; }));
}

}  // namespace cmx
