#include "registration/scene_motion.h"

#include <algorithm>
#include <opencv2/video/tracking.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/opencv_threads.h"
#include "registration/cv_images.h"
#include "registration/orb_matches.h"
#include "registration/rigid_estimation.h"

namespace cmx {

struct SceneMotionEstimator::Impl {
  Camera camera;
  SceneMotionOptions options;
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_FAST);
};

SceneMotionEstimator::SceneMotionEstimator(const Camera& camera, const SceneMotionOptions& options)
    : impl_(std::make_unique<Impl>()) {
  if (options.downscale < 1 || options.sample_step < 1 || !(options.scene_fraction > 0 && options.scene_fraction <= 1))
    throw std::invalid_argument("scene motion: downscale and sample_step >= 1, scene_fraction in (0, 1]");
  impl_->camera = camera;
  impl_->options = options;
}

SceneMotionEstimator::~SceneMotionEstimator() = default;

namespace {

constexpr int kMinSamples = 30;  // fewer flow samples or matches: nothing is decided

// Depth at pixel (u, v); 0 = none, or a step or hole beside it (`steps`).
float DepthAt(const cv::Mat& depth, const cv::Mat& steps, float u, float v) {
  const int x = static_cast<int>(u + 0.5f), y = static_cast<int>(v + 0.5f);
  if (x < 0 || y < 0 || x >= depth.cols || y >= depth.rows || steps.at<uint8_t>(y, x)) return 0.f;
  return depth.at<float>(y, x);
}

}  // namespace

SceneMotion SceneMotionEstimator::Estimate(const ColorImage& earlier_color, const DepthImage& earlier_depth,
                                           const ColorImage& later_color, const DepthImage& later_depth) {
  const Camera& c = impl_->camera;
  const SceneMotionOptions& o = impl_->options;
  SceneMotion out;
  for (const auto* size : {&earlier_color.width, &later_color.width, &earlier_depth.width, &later_depth.width})
    if (*size != c.width) return out;
  for (const auto* size : {&earlier_color.height, &later_color.height, &earlier_depth.height, &later_depth.height})
    if (*size != c.height) return out;
  const int s = o.downscale;
  const cv::Size small(std::max(c.width / s, 2), std::max(c.height / s, 2));
  const OpenCvThreads serial(1);  // DIS's result depends on OpenCV's thread count
  auto reduced_grey = [&](const ColorImage& image) {
    const cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.data.data()));
    cv::Mat reduced, grey;
    cv::resize(rgb, reduced, small, 0, 0, cv::INTER_AREA);
    cv::cvtColor(reduced, grey, cv::COLOR_RGB2GRAY);
    return grey;
  };
  const cv::Mat a = reduced_grey(earlier_color), b = reduced_grey(later_color);
  cv::Mat forward, backward;
  impl_->dis->calc(a, b, forward);
  impl_->dis->calc(b, a, backward);
  // Still or not is told in the image, where depth noise does not blur it.
  const float still_sq = o.still_px * o.still_px;
  for (int v = 0; v < small.height; v += o.sample_step)
    for (int u = 0; u < small.width; u += o.sample_step) {
      const cv::Vec2f f = forward.at<cv::Vec2f>(v, u);
      const int bu = static_cast<int>(u + f[0] + 0.5f), bv = static_cast<int>(v + f[1] + 0.5f);
      if (!(bu >= 0 && bv >= 0 && bu < small.width && bv < small.height)) continue;
      const cv::Vec2f back = backward.at<cv::Vec2f>(bv, bu);
      const float du = f[0] + back[0], dv = f[1] + back[1];
      if (!(du * du + dv * dv <= o.max_px * o.max_px)) continue;
      ++out.samples;
      out.still += f[0] * f[0] + f[1] * f[1] < still_sq ? 1 : 0;
    }
  if (out.samples < kMinSamples) return out;
  // A static camera: whatever moves in the view, most of it stands still. Decided before the fit.
  if (out.still > o.max_still_fraction * out.samples) return out;
  // The motion itself from ORB matches at full resolution: a camera motion of tens of pixels is
  // beyond the small images' flow accuracy (its samples scatter by centimetres), not a match's.
  const cv::Mat grey_a = Grey(earlier_color), grey_b = Grey(later_color);
  std::vector<cv::Point2f> p, q;
  OrbMatches(grey_a, grey_b, o.features, o.match_radius_px, &p, &q);
  // Keypoints lie on corners, often beside a depth edge or a hole: only the 1-pixel ring about
  // each is checked.
  const cv::Mat za(c.height, c.width, CV_32F, const_cast<float*>(earlier_depth.data.data()));
  const cv::Mat zb(c.height, c.width, CV_32F, const_cast<float*>(later_depth.data.data()));
  const cv::Mat edges_a = DepthSteps(earlier_depth, o.max_depth_step, 1);
  const cv::Mat edges_b = DepthSteps(later_depth, o.max_depth_step, 1);
  std::vector<Eigen::Vector3f> from, to;
  for (size_t k = 0; k < p.size(); ++k) {
    const float z0 = DepthAt(za, edges_a, p[k].x, p[k].y), z1 = DepthAt(zb, edges_b, q[k].x, q[k].y);
    if (!(z0 > 0.f && z1 > 0.f)) continue;
    from.push_back(c.BackProject(p[k].x, p[k].y, z0));
    to.push_back(c.BackProject(q[k].x, q[k].y, z1));
  }
  out.matches = static_cast<int>(from.size());
  if (out.matches < kMinSamples) return out;
  RigidRansacOptions ransac;
  ransac.inlier_threshold = o.inlier_threshold;
  const RansacRigidResult fit = EstimateRigidRansac(from, to, ransac);
  if (!fit.success) return out;
  out.inliers = static_cast<int>(fit.inliers.size());
  // Refit on the matches within refit_threshold of that fit: the wide gate found the motion, the
  // narrow one places it.
  const float refit_sq = static_cast<float>(o.refit_threshold * o.refit_threshold);
  std::vector<int> close;
  for (size_t k = 0; k < from.size(); ++k)
    if (((fit.T_dst_src * from[k].cast<double>()).cast<float>() - to[k]).squaredNorm() < refit_sq)
      close.push_back(static_cast<int>(k));
  const Eigen::Isometry3d T =
      static_cast<int>(close.size()) >= kMinSamples ? EstimateRigidUmeyama(from, to, close) : fit.T_dst_src;
  if (out.inliers >= o.scene_fraction * out.matches && MedianDisplacement(T, from) >= o.min_motion) {
    out.moved = true;
    out.T_later_earlier = T;
  }
  return out;
}

}  // namespace cmx
