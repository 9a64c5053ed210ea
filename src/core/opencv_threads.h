#pragma once
// OpenCV's thread count for a scope (include only where OpenCV is used: it pulls in its core).
#include <opencv2/core/utility.hpp>

namespace cmx {

class OpenCvThreads {
 public:
  explicit OpenCvThreads(int threads) : saved_(cv::getNumThreads()) { cv::setNumThreads(threads); }
  ~OpenCvThreads() { cv::setNumThreads(saved_); }
  OpenCvThreads(const OpenCvThreads&) = delete;
  OpenCvThreads& operator=(const OpenCvThreads&) = delete;

 private:
  int saved_;
};

}  // namespace cmx
