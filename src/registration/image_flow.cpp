#include "registration/image_flow.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/opencv_threads.h"
#include "registration/correspondence.h"
#include "registration/cv_images.h"
#include "registration/orb_matches.h"

namespace cmx {
namespace {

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

// A starting flow for DIS from ORB matches between the two images: each match that a second one
// within 2 kSeedRadius agrees with (a lone match may be wrong) sets the mean flow of the matches
// covering a pixel within kSeedRadius of its keypoint; elsewhere zero. DIS refines coarse to fine
// from its coarsest level, which holds a small object that moved far in a handful of pixels
// mixed with what surrounds it: without a seed it keeps its surroundings' motion.
constexpr int kSeedRadius = 12;  // [px]
constexpr float kSeedMinFlow = 4.f;  // matches that moved less leave the start at zero [px]

struct Seeds {
  std::vector<cv::Point2f> from, to;
};

Seeds OrbSeeds(const cv::Mat& a, const cv::Mat& b) {
  Seeds seeds;
  std::vector<cv::Point2f> p, q;
  OrbMatches(a, b, 1500, 100.f, &p, &q);
  const float r_sq = kSeedRadius * kSeedRadius * 4.f;
  for (size_t i = 0; i < p.size(); ++i) {
    const cv::Point2f f = q[i] - p[i];
    if (f.dot(f) < kSeedMinFlow * kSeedMinFlow) continue;
    bool supported = false;
    for (size_t k = 0; k < p.size() && !supported; ++k) {
      if (k == i) continue;
      const cv::Point2f d = p[k] - p[i], g = q[k] - p[k] - f;
      supported = d.dot(d) < r_sq && g.dot(g) < 9.f;
    }
    if (!supported) continue;
    seeds.from.push_back(p[i]);
    seeds.to.push_back(q[i]);
  }
  return seeds;
}

// The starting flow of the images `from` -> `to`; empty without seeds.
cv::Mat SeedFlow(const std::vector<cv::Point2f>& from, const std::vector<cv::Point2f>& to, cv::Size size) {
  if (from.empty()) return {};
  cv::Mat sum(size, CV_32FC2, cv::Scalar(0, 0)), count(size, CV_32F, cv::Scalar(0));
  for (size_t i = 0; i < from.size(); ++i) {
    const cv::Vec2f f(to[i].x - from[i].x, to[i].y - from[i].y);
    const int u = static_cast<int>(from[i].x + 0.5f), v = static_cast<int>(from[i].y + 0.5f);
    for (int y = std::max(0, v - kSeedRadius); y <= std::min(size.height - 1, v + kSeedRadius); ++y)
      for (int x = std::max(0, u - kSeedRadius); x <= std::min(size.width - 1, u + kSeedRadius); ++x) {
        sum.at<cv::Vec2f>(y, x) += f;
        count.at<float>(y, x) += 1.f;
      }
  }
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x)
      if (count.at<float>(y, x) > 0) sum.at<cv::Vec2f>(y, x) /= count.at<float>(y, x);
  return sum;
}

}  // namespace

// DIS's medium preset with patches 4 px apart instead of 3: much faster, as accurate here.
cv::Ptr<cv::DISOpticalFlow> CreateDis() {
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
  dis->setPatchStride(4);
  return dis;
}

struct ImageFlow::Impl {
  // One per direction, so that both can run at once.
  cv::Ptr<cv::DISOpticalFlow> dis_forward = CreateDis();
  cv::Ptr<cv::DISOpticalFlow> dis_backward = CreateDis();
  cv::Mat forward, backward;  // CV_32FC2
  cv::Mat texture;            // CV_32F, Texture() of the earlier image per pixel
  float noise = 0;            // Noise() of the earlier image
};

namespace {

// Immerkaer (1996): the 3x3 mask [1 -2 1; -2 4 -2; 1 -2 1] cancels smooth image content and
// maps white noise of deviation s to deviation 6 s; the median of its magnitude (0.6745 of the
// deviation for Gaussian noise) is robust to the edges and texture it does not cancel.
float GreyNoise(const cv::Mat& grey) {
  std::vector<float> response;
  response.reserve(static_cast<size_t>(grey.rows / 2) * (grey.cols / 2));
  for (int v = 1; v + 1 < grey.rows; v += 2) {
    const uint8_t* a = grey.ptr<uint8_t>(v - 1);
    const uint8_t* b = grey.ptr<uint8_t>(v);
    const uint8_t* c = grey.ptr<uint8_t>(v + 1);
    for (int u = 1; u + 1 < grey.cols; u += 2) {
      const int r = a[u - 1] - 2 * a[u] + a[u + 1] - 2 * (b[u - 1] - 2 * b[u] + b[u + 1]) + c[u - 1] - 2 * c[u] + c[u + 1];
      response.push_back(static_cast<float>(std::abs(r)));
    }
  }
  if (response.empty()) return 0.f;
  const auto mid = response.begin() + static_cast<std::ptrdiff_t>(response.size() / 2);
  std::nth_element(response.begin(), mid, response.end());
  return *mid / (6.f * 0.6745f);
}

}  // namespace

ImageFlow::ImageFlow() : impl_(std::make_unique<Impl>()) {}
ImageFlow::~ImageFlow() = default;

void ImageFlow::Compute(const ColorImage& from, const ColorImage& to) {
  if (from.empty() || to.empty() || from.width != to.width || from.height != to.height || from.width < 2 ||
      from.height < 2) {
    throw std::invalid_argument("optical flow: colour images of " + std::to_string(from.width) + "x" +
                                std::to_string(from.height) + " and " + std::to_string(to.width) + "x" +
                                std::to_string(to.height) + " (need one size, at least 2x2)");
  }
  // Each OpenCV call on one thread (the same bytes on any machine and --threads); the two
  // directions in parallel when OpenMP has two threads.
  // DIS splits its images into as many stripes as OpenCV has threads and propagates flow within
  // each: its result depends on that count.
  const OpenCvThreads serial(1);
  const cv::Mat a = Grey(from), b = Grey(to);
  const Seeds seeds = OrbSeeds(a, b);
  Impl& m = *impl_;
#pragma omp parallel sections
  {
#pragma omp section
    {
      // DIS starts from the given flow when it has the images' size and type (else from zero).
      m.forward = SeedFlow(seeds.from, seeds.to, a.size());
      m.dis_forward->calc(a, b, m.forward);
      // The smaller eigenvalue of the 7x7 structure tensor, as a gradient: low where there is
      // no texture and along 1D texture (stripes), where flow is ambiguous along the stripes.
      cv::Mat gx, gy, xx, xy, yy;
      cv::Sobel(a, gx, CV_32F, 1, 0, 3, 1.0 / 8.0);  // scaled to grey levels per pixel
      cv::Sobel(a, gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
      cv::boxFilter(gx.mul(gx), xx, CV_32F, cv::Size(7, 7));
      cv::boxFilter(gx.mul(gy), xy, CV_32F, cv::Size(7, 7));
      cv::boxFilter(gy.mul(gy), yy, CV_32F, cv::Size(7, 7));
      m.noise = GreyNoise(a);
      m.texture.create(a.size(), CV_32F);
      for (int v = 0; v < a.rows; ++v)
        for (int u = 0; u < a.cols; ++u) {
          const float p = xx.at<float>(v, u), q = yy.at<float>(v, u), r = xy.at<float>(v, u);
          const float half_diff = 0.5f * (p - q);
          const float lambda_min = 0.5f * (p + q) - std::sqrt(half_diff * half_diff + r * r);
          m.texture.at<float>(v, u) = std::sqrt(std::max(lambda_min, 0.f));
        }
    }
#pragma omp section
    {
      m.backward = SeedFlow(seeds.to, seeds.from, a.size());
      m.dis_backward->calc(b, a, m.backward);
    }
  }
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

float ImageFlow::Noise() const { return impl_->noise; }

float ImageFlow::Texture(const Eigen::Vector2f& uv) const {
  const cv::Mat& t = impl_->texture;
  if (t.empty() || !Inside(t, uv.x(), uv.y())) return 0.f;
  return t.at<float>(static_cast<int>(uv.y() + 0.5f), static_cast<int>(uv.x() + 0.5f));
}

int FlowTargets(const ImageFlow& flow, const PointCloud& state, const Camera& camera, const DepthImage& earlier_depth,
                const DepthImage& later_depth, const FrameGrid& grid, const PointCloud& frame, const FlowPairOptions& o,
                std::vector<FlowTarget>* targets, int* consistent) {
  const int n = static_cast<int>(state.size());
  targets->assign(n, FlowTarget{});
  if (consistent) *consistent = 0;
  for (const DepthImage* d : {&earlier_depth, &later_depth})
    if (d->width != camera.width || d->height != camera.height) return 0;
  const float min_texture = std::max(o.min_texture, o.texture_noise_ratio * flow.Noise());
  const cv::Mat earlier_steps = DepthSteps(earlier_depth, o.max_depth_step, o.edge_radius);
  const cv::Mat later_steps = DepthSteps(later_depth, o.max_depth_step, o.edge_radius);
  const float max_motion_sq = o.max_motion * o.max_motion;
  const float min_cos = std::cos(o.max_normal_angle_deg * static_cast<float>(M_PI) / 180.f);
  const bool colours = o.max_chromaticity_difference < 1.8f && state.colors.size() == state.size() &&
                       frame.colors.size() == frame.size();
  const bool normals = state.normals.size() == state.size() && frame.normals.size() == frame.size();
  const float max_chroma_sq = o.max_chromaticity_difference * o.max_chromaticity_difference;
  int passed = 0, count = 0;
#pragma omp parallel for schedule(static) reduction(+ : passed, count)
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f& p = state.points[i];
    if (!(p.z() > 0.f)) continue;
    const Eigen::Vector2f uv = camera.Project(p);
    if (!camera.InImage(uv.x(), uv.y())) continue;
    const int u0 = static_cast<int>(uv.x() + 0.5f), v0 = static_cast<int>(uv.y() + 0.5f);
    const float z = *earlier_depth.at(u0, v0);
    if (!(z > 0.f) || std::abs(z - p.z()) > o.visibility_margin) continue;  // hidden or off the surface
    if (earlier_steps.at<uint8_t>(v0, u0)) continue;
    if (flow.Texture(uv) < min_texture) continue;
    Eigen::Vector2f to;
    if (!flow.Map(uv, o.max_px, &to) || !camera.InImage(to.x(), to.y())) continue;
    ++passed;
    if (later_steps.at<uint8_t>(static_cast<int>(to.y() + 0.5f), static_cast<int>(to.x() + 0.5f))) continue;
    // The frame point at that pixel (CellOf takes a 3D point; any depth along the ray will do)
    // for the normal and colour tests; the target itself is exact: the later depth, bilinear
    // (no depth step within edge_radius), back-projected at the sub-pixel position.
    int gu, gv;
    if (!grid.CellOf(camera.BackProject(to.x(), to.y(), 1.f), &gu, &gv)) continue;
    const int j = grid.Index(gu, gv);
    if (j < 0) continue;
    const int tu = std::min(static_cast<int>(to.x()), camera.width - 2), tv = std::min(static_cast<int>(to.y()), camera.height - 2);
    const float a = to.x() - tu, b = to.y() - tv;
    const float zt = (1 - b) * ((1 - a) * *later_depth.at(tu, tv) + a * *later_depth.at(tu + 1, tv)) +
                     b * ((1 - a) * *later_depth.at(tu, tv + 1) + a * *later_depth.at(tu + 1, tv + 1));
    const Eigen::Vector3f q = camera.BackProject(to.x(), to.y(), zt);
    if ((q - p).squaredNorm() > max_motion_sq) continue;
    if (normals && state.normals[i].dot(frame.normals[j]) < min_cos) continue;
    if (colours && (Chromaticity(state.colors[i]) - Chromaticity(frame.colors[j])).squaredNorm() > max_chroma_sq) continue;
    (*targets)[i] = FlowTarget{j, q};
    ++count;
  }
  if (consistent) *consistent = passed;
  return count;
}

int AppendFlowPairs(const std::vector<FlowTarget>& targets, const std::vector<Eigen::Vector3f>& start,
                    float min_distance, PointCloud* frame_cloud, std::vector<int>* pairs) {
  PointCloud& frame = *frame_cloud;
  const int n = static_cast<int>(targets.size());
  pairs->assign(n, -1);
  const bool normals = frame.normals.size() == frame.size(), colors = frame.colors.size() == frame.size(),
             pixels = frame.pixels.size() == frame.size();
  const float min_sq = min_distance * min_distance;
  int count = 0;
  for (int i = 0; i < n; ++i) {
    const int j = targets[i].frame_point;
    if (j < 0 || (targets[i].position - start[i]).squaredNorm() < min_sq) continue;
    frame.points.push_back(targets[i].position);
    if (normals) frame.normals.push_back(frame.normals[j]);
    if (colors) frame.colors.push_back(frame.colors[j]);
    if (pixels) frame.pixels.push_back(frame.pixels[j]);
    (*pairs)[i] = static_cast<int>(frame.points.size()) - 1;
    ++count;
  }
  return count;
}

}  // namespace cmx
