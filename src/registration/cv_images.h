#pragma once
// OpenCV views of cmx's images for the flow code (include only in .cpp files: it pulls in
// OpenCV's imgproc).
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/image.h"

namespace cmx {

inline cv::Mat Grey(const ColorImage& image) {
  const cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.data.data()));
  cv::Mat grey;
  cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
  return grey;
}

// Nonzero where the depth within `radius` pixels spans more than `step` or is missing.
inline cv::Mat DepthSteps(const DepthImage& depth, float step, int radius) {
  const cv::Mat z(depth.height, depth.width, CV_32F, const_cast<float*>(depth.data.data()));
  const cv::Mat window = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * radius + 1, 2 * radius + 1));
  cv::Mat high, low;
  cv::dilate(z, high, window);
  cv::erode(z, low, window);
  return (high - low > step) | (low <= 0.f);
}

}  // namespace cmx
