#include "registration/orb_matches.h"

#include <algorithm>
#include <opencv2/core/hal/hal.hpp>
#include <opencv2/features2d.hpp>

namespace cmx {
namespace {

// Mutual nearest ORB descriptors among keypoints at most `radius` apart: a bounded search
// (a brute-force match of all against all costs more than the flow itself).
constexpr int kMaxMatchBits = 50;  // of 256

void MutualMatches(const std::vector<cv::KeyPoint>& ka, const cv::Mat& da, const std::vector<cv::KeyPoint>& kb,
                   const cv::Mat& db, float radius, std::vector<cv::Point2f>* p, std::vector<cv::Point2f>* q) {
  const int cell = std::max(1, static_cast<int>(radius));
  int cols = 1, rows = 1;
  for (const cv::KeyPoint& k : kb) {
    cols = std::max(cols, static_cast<int>(k.pt.x) / cell + 1);
    rows = std::max(rows, static_cast<int>(k.pt.y) / cell + 1);
  }
  std::vector<std::vector<int>> buckets(static_cast<size_t>(cols) * rows);
  for (int j = 0; j < static_cast<int>(kb.size()); ++j)
    buckets[static_cast<size_t>(kb[j].pt.y) / cell * cols + static_cast<size_t>(kb[j].pt.x) / cell].push_back(j);
  std::vector<int> best_a(ka.size(), -1), best_b(kb.size(), -1);
  std::vector<int> dist_a(ka.size(), 257), dist_b(kb.size(), 257);
  const float r_sq = radius * radius;
  for (int i = 0; i < static_cast<int>(ka.size()); ++i) {
    const int cu = static_cast<int>(ka[i].pt.x) / cell, cv_ = static_cast<int>(ka[i].pt.y) / cell;
    for (int y = std::max(0, cv_ - 1); y <= std::min(rows - 1, cv_ + 1); ++y)
      for (int x = std::max(0, cu - 1); x <= std::min(cols - 1, cu + 1); ++x)
        for (int j : buckets[static_cast<size_t>(y) * cols + x]) {
          const cv::Point2f d = kb[j].pt - ka[i].pt;
          if (d.dot(d) > r_sq) continue;
          const int h = cv::hal::normHamming(da.ptr<uchar>(i), db.ptr<uchar>(j), da.cols);
          if (h < dist_a[i]) dist_a[i] = h, best_a[i] = j;  // the first of equals, in index order
          if (h < dist_b[j]) dist_b[j] = h, best_b[j] = i;
        }
  }
  for (int i = 0; i < static_cast<int>(ka.size()); ++i) {
    const int j = best_a[i];
    if (j < 0 || best_b[j] != i || dist_a[i] > kMaxMatchBits) continue;
    p->push_back(ka[i].pt);
    q->push_back(kb[j].pt);
  }
}

}  // namespace

void OrbMatches(const cv::Mat& a, const cv::Mat& b, int features, float radius, std::vector<cv::Point2f>* p,
                std::vector<cv::Point2f>* q) {
  cv::Ptr<cv::ORB> orb = cv::ORB::create(features);
  std::vector<cv::KeyPoint> ka, kb;
  cv::Mat da, db;
  orb->detectAndCompute(a, cv::noArray(), ka, da);
  orb->detectAndCompute(b, cv::noArray(), kb, db);
  if (ka.empty() || kb.empty()) return;
  MutualMatches(ka, da, kb, db, radius, p, q);
}

}  // namespace cmx
