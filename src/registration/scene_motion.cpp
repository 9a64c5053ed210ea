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

// Depth of the full image at a continuous pixel of the small one; 0 = none or near a step.
float DepthAt(const cv::Mat& depth, const cv::Mat& steps, float u_small, float v_small, int scale) {
  const int us = static_cast<int>(u_small + 0.5f), vs = static_cast<int>(v_small + 0.5f);
  if (us < 0 || vs < 0 || us >= steps.cols || vs >= steps.rows || steps.at<uint8_t>(vs, us)) return 0.f;
  const int u = std::min(static_cast<int>((u_small + 0.5f) * scale), depth.cols - 1);
  const int v = std::min(static_cast<int>((v_small + 0.5f) * scale), depth.rows - 1);
  return depth.at<float>(v, u);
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
  cv::Mat a, b;
  cv::resize(Grey(earlier_color), a, small, 0, 0, cv::INTER_AREA);
  cv::resize(Grey(later_color), b, small, 0, 0, cv::INTER_AREA);
  cv::Mat forward, backward;
  impl_->dis->calc(a, b, forward);
  impl_->dis->calc(b, a, backward);
  // Depth steps at the small images' pixels: a sample must not straddle an occluding edge.
  auto steps = [&](const DepthImage& d) {
    cv::Mat full = DepthSteps(d, o.max_depth_step, s), reduced;
    cv::resize(full, reduced, small, 0, 0, cv::INTER_NEAREST);
    return reduced;
  };
  const cv::Mat steps_a = steps(earlier_depth), steps_b = steps(later_depth);
  const cv::Mat za(c.height, c.width, CV_32F, const_cast<float*>(earlier_depth.data.data()));
  const cv::Mat zb(c.height, c.width, CV_32F, const_cast<float*>(later_depth.data.data()));
  std::vector<Eigen::Vector3f> src, dst;
  for (int v = 0; v < small.height; v += o.sample_step)
    for (int u = 0; u < small.width; u += o.sample_step) {
      const cv::Vec2f f = forward.at<cv::Vec2f>(v, u);
      const float tu = u + f[0], tv = v + f[1];
      const int bu = static_cast<int>(tu + 0.5f), bv = static_cast<int>(tv + 0.5f);
      if (!(tu >= 0 && tv >= 0 && bu < small.width && bv < small.height)) continue;
      const cv::Vec2f back = backward.at<cv::Vec2f>(bv, bu);
      const float du = f[0] + back[0], dv = f[1] + back[1];
      if (!(du * du + dv * dv <= o.max_px * o.max_px)) continue;
      const float z0 = DepthAt(za, steps_a, static_cast<float>(u), static_cast<float>(v), s);
      const float z1 = DepthAt(zb, steps_b, tu, tv, s);
      if (!(z0 > 0.f && z1 > 0.f)) continue;
      src.push_back(c.BackProject((u + 0.5f) * s - 0.5f, (v + 0.5f) * s - 0.5f, z0));
      dst.push_back(c.BackProject((tu + 0.5f) * s - 0.5f, (tv + 0.5f) * s - 0.5f, z1));
    }
  out.samples = static_cast<int>(src.size());
  if (out.samples < kMinSamples) return out;
  const float still_sq = static_cast<float>(o.still_threshold * o.still_threshold);
  for (size_t k = 0; k < src.size(); ++k) out.still += (dst[k] - src[k]).squaredNorm() < still_sq ? 1 : 0;
  // A static camera: whatever moves in the view, most of it stands still. Decided before the fit.
  if (out.still > o.max_still_fraction * out.samples) return out;
  // The motion itself from ORB matches at full resolution: a camera motion of tens of pixels is
  // beyond the small images' flow accuracy (its samples scatter by centimetres), not a match's.
  const cv::Mat grey_a = Grey(earlier_color), grey_b = Grey(later_color);
  std::vector<cv::Point2f> p, q;
  OrbMatches(grey_a, grey_b, o.features, o.match_radius_px, &p, &q);
  // Keypoints lie on corners, often beside a depth edge or a hole: only the 1-pixel ring about
  // each is checked here.
  const cv::Mat edges_a = DepthSteps(earlier_depth, o.max_depth_step, 1), edges_b = DepthSteps(later_depth, o.max_depth_step, 1);
  std::vector<Eigen::Vector3f> from, to;
  for (size_t k = 0; k < p.size(); ++k) {
    const float z0 = DepthAt(za, edges_a, p[k].x, p[k].y, 1), z1 = DepthAt(zb, edges_b, q[k].x, q[k].y, 1);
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
  // Refit on the matches within the still threshold of that fit: the wide gate found the motion,
  // the narrow one places it.
  std::vector<int> close;
  for (size_t k = 0; k < from.size(); ++k)
    if (((fit.T_dst_src * from[k].cast<double>()).cast<float>() - to[k]).squaredNorm() < still_sq)
      close.push_back(static_cast<int>(k));
  const Eigen::Isometry3d T = close.size() >= kMinSamples ? EstimateRigidUmeyama(from, to, close) : fit.T_dst_src;
  std::vector<float> moved(from.size());
  for (size_t k = 0; k < from.size(); ++k)
    moved[k] = ((T * from[k].cast<double>()).cast<float>() - from[k]).norm();
  std::nth_element(moved.begin(), moved.begin() + moved.size() / 2, moved.end());
  if (out.inliers >= o.scene_fraction * out.matches && moved[moved.size() / 2] >= o.min_motion) {
    out.moved = true;
    out.T_later_earlier = T;
  }
  return out;
}

}  // namespace cmx
