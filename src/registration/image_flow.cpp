#include "registration/image_flow.h"

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <stdexcept>
#include <string>

#include "registration/correspondence.h"

namespace cmx {
namespace {

cv::Mat Grey(const ColorImage& image) {
  const cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.data.data()));
  cv::Mat grey;
  cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
  return grey;
}

// Bilinear sample of a 2-channel float image at (u, v) inside it.
Eigen::Vector2f Sample(const cv::Mat& flow, float u, float v) {
  const int u0 = std::min(static_cast<int>(u), flow.cols - 2), v0 = std::min(static_cast<int>(v), flow.rows - 2);
  const float a = u - u0, b = v - v0;
  const cv::Vec2f& f00 = flow.at<cv::Vec2f>(v0, u0);
  const cv::Vec2f& f10 = flow.at<cv::Vec2f>(v0, u0 + 1);
  const cv::Vec2f& f01 = flow.at<cv::Vec2f>(v0 + 1, u0);
  const cv::Vec2f& f11 = flow.at<cv::Vec2f>(v0 + 1, u0 + 1);
  const cv::Vec2f f = (1 - b) * ((1 - a) * f00 + a * f10) + b * ((1 - a) * f01 + a * f11);
  return {f[0], f[1]};
}

bool Inside(const cv::Mat& m, float u, float v) { return u >= 0 && v >= 0 && u <= m.cols - 1 && v <= m.rows - 1; }

// Nonzero where the depth within `radius` pixels spans more than `step` or is missing.
cv::Mat DepthSteps(const DepthImage& depth, float step, int radius) {
  const cv::Mat z(depth.height, depth.width, CV_32F, const_cast<float*>(depth.data.data()));
  const cv::Mat window = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * radius + 1, 2 * radius + 1));
  cv::Mat high, low;
  cv::dilate(z, high, window);
  cv::erode(z, low, window);
  return (high - low > step) | (low <= 0.f);
}

}  // namespace

struct ImageFlow::Impl {
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
  cv::Mat forward, backward;  // CV_32FC2
  cv::Mat texture;            // CV_32F, mean |grad| of the earlier image over 7x7
};

ImageFlow::ImageFlow() : impl_(std::make_unique<Impl>()) {}
ImageFlow::~ImageFlow() = default;

void ImageFlow::Compute(const ColorImage& from, const ColorImage& to) {
  if (from.empty() || to.empty() || from.width != to.width || from.height != to.height || from.width < 2 ||
      from.height < 2) {
    throw std::invalid_argument("optical flow: colour images of " + std::to_string(from.width) + "x" +
                                std::to_string(from.height) + " and " + std::to_string(to.width) + "x" +
                                std::to_string(to.height) + " (need one size, at least 2x2)");
  }
  const cv::Mat a = Grey(from), b = Grey(to);
  cv::Mat gx, gy, magnitude;
  cv::Sobel(a, gx, CV_32F, 1, 0, 3, 1.0 / 8.0);  // scaled to grey levels per pixel
  cv::Sobel(a, gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
  cv::magnitude(gx, gy, magnitude);
  cv::boxFilter(magnitude, impl_->texture, CV_32F, cv::Size(7, 7));
  impl_->dis->calc(a, b, impl_->forward);
  impl_->dis->calc(b, a, impl_->backward);
}

bool ImageFlow::Map(const Eigen::Vector2f& uv, float max_px, Eigen::Vector2f* out) const {
  const cv::Mat& fw = impl_->forward;
  if (fw.empty() || !Inside(fw, uv.x(), uv.y())) return false;
  const Eigen::Vector2f f = Sample(fw, uv.x(), uv.y());
  const Eigen::Vector2f to = uv + f;
  if (!f.allFinite() || !Inside(impl_->backward, to.x(), to.y())) return false;
  const Eigen::Vector2f back = Sample(impl_->backward, to.x(), to.y());
  if (!((f + back).squaredNorm() <= max_px * max_px)) return false;
  *out = to;
  return true;
}

float ImageFlow::Texture(const Eigen::Vector2f& uv) const {
  const cv::Mat& t = impl_->texture;
  if (t.empty() || !Inside(t, uv.x(), uv.y())) return 0.f;
  return t.at<float>(static_cast<int>(uv.y() + 0.5f), static_cast<int>(uv.x() + 0.5f));
}

double ImageFlow::ConsistentFraction(float max_px) const {
  const cv::Mat& fw = impl_->forward;
  if (fw.empty()) return 0;
  long long good = 0;
  Eigen::Vector2f to;
  for (int v = 0; v < fw.rows; ++v)
    for (int u = 0; u < fw.cols; ++u) good += Map({static_cast<float>(u), static_cast<float>(v)}, max_px, &to) ? 1 : 0;
  return static_cast<double>(good) / (static_cast<double>(fw.rows) * fw.cols);
}

int FlowPairs(const ImageFlow& flow, const PointCloud& state, const Camera& camera, const DepthImage& earlier_depth,
              const DepthImage& later_depth, const FrameGrid& grid, const PointCloud& frame, const FlowPairOptions& o,
              std::vector<int>* pairs) {
  const int n = static_cast<int>(state.size());
  pairs->assign(n, -1);
  for (const DepthImage* d : {&earlier_depth, &later_depth})
    if (d->width != camera.width || d->height != camera.height) return 0;
  const cv::Mat earlier_steps = DepthSteps(earlier_depth, o.max_depth_step, o.edge_radius);
  const cv::Mat later_steps = DepthSteps(later_depth, o.max_depth_step, o.edge_radius);
  const float max_motion_sq = o.max_motion * o.max_motion;
  int count = 0;
#pragma omp parallel for schedule(static) reduction(+ : count)
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f& p = state.points[i];
    if (!(p.z() > 0.f)) continue;
    const Eigen::Vector2f uv = camera.Project(p);
    if (!camera.InImage(uv.x(), uv.y())) continue;
    const int u0 = static_cast<int>(uv.x() + 0.5f), v0 = static_cast<int>(uv.y() + 0.5f);
    const float z = *earlier_depth.at(u0, v0);
    if (!(z > 0.f) || std::abs(z - p.z()) > o.visibility_margin) continue;  // hidden or off the surface
    if (earlier_steps.at<uint8_t>(v0, u0)) continue;
    if (flow.Texture(uv) < o.min_gradient) continue;
    Eigen::Vector2f to;
    if (!flow.Map(uv, o.max_px, &to) || !camera.InImage(to.x(), to.y())) continue;
    if (later_steps.at<uint8_t>(static_cast<int>(to.y() + 0.5f), static_cast<int>(to.x() + 0.5f))) continue;
    // The frame point at that pixel: its grid cell (CellOf takes a 3D point; any depth maps
    // to the same pixel along its ray).
    int gu, gv;
    if (!grid.CellOf(camera.BackProject(to.x(), to.y(), 1.f), &gu, &gv)) continue;
    const int j = grid.Index(gu, gv);
    if (j < 0 || (frame.points[j] - p).squaredNorm() > max_motion_sq) continue;
    (*pairs)[i] = j;
    ++count;
  }
  return count;
}

}  // namespace cmx
