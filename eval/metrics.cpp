#include "eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <tuple>

#include "core/point_kdtree.h"

namespace cmx {
namespace {

std::vector<double> FiniteSorted(std::vector<double> values) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }), values.end());
  std::sort(values.begin(), values.end());
  return values;
}

double SortedQuantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return 0;
  q = std::clamp(q, 0.0, 1.0);
  const double r = q * static_cast<double>(sorted.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(r));
  const double f = r - static_cast<double>(i);
  if (i + 1 >= sorted.size()) return sorted.back();
  return sorted[i] + f * (sorted[i + 1] - sorted[i]);
}

}  // namespace

SummaryStats Summarize(std::vector<double> values) {
  const std::vector<double> s = FiniteSorted(std::move(values));
  SummaryStats out;
  out.count = static_cast<int>(s.size());
  if (s.empty()) return out;
  // Sum in sorted order: deterministic whatever order the caller collected the values in.
  out.mean = std::accumulate(s.begin(), s.end(), 0.0) / static_cast<double>(s.size());
  out.median = SortedQuantile(s, 0.5);
  out.p90 = SortedQuantile(s, 0.9);
  out.max = s.back();
  return out;
}

double Quantile(std::vector<double> values, double q) { return SortedQuantile(FiniteSorted(std::move(values)), q); }

double RotationErrorDeg(const Eigen::Matrix3d& R_est, const Eigen::Matrix3d& R_true) {
  // Angle of R = R_est^T R_true from atan2(|sin|, cos): |sin| = |vee(R - R^T)| / 2,
  // cos = (trace R - 1) / 2. Unlike acos(cos) this stays accurate near 0 and 180 degrees.
  const Eigen::Matrix3d R = R_est.transpose() * R_true;
  const Eigen::Vector3d w(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  const double s = 0.5 * w.norm();
  const double c = 0.5 * (R.trace() - 1.0);
  return std::atan2(s, c) * 180.0 / M_PI;
}

double TranslationErrorMm(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_true) {
  return 1000.0 * (T_est.translation() - T_true.translation()).norm();
}

double AddMm(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_true, const std::vector<Eigen::Vector3d>& points) {
  if (points.empty()) return 0;
  double sum = 0;
  for (const Eigen::Vector3d& p : points) sum += (T_est * p - T_true * p).norm();
  return 1000.0 * sum / static_cast<double>(points.size());
}

double DiameterMm(const std::vector<Eigen::Vector3d>& points, int max_points) {
  const size_t n = points.size();
  if (n < 2) return 0;
  const size_t m = max_points > 1 ? std::min(n, static_cast<size_t>(max_points)) : n;
  std::vector<size_t> idx(m);
  for (size_t i = 0; i < m; ++i) idx[i] = (m == n) ? i : (i * (n - 1)) / (m - 1);
  double best = 0;
  for (size_t a = 0; a < m; ++a)
    for (size_t b = a + 1; b < m; ++b) best = std::max(best, (points[idx[a]] - points[idx[b]]).squaredNorm());
  return 1000.0 * std::sqrt(best);
}

double AddSMm(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_true, const std::vector<Eigen::Vector3d>& points) {
  if (points.empty()) return 0;
  // The nearest posed point by the kd-tree (in float: 1e-4 mm at these ranges), its distance in double.
  std::vector<Eigen::Vector3f> posed(points.size());
  for (size_t i = 0; i < points.size(); ++i) posed[i] = (T_true * points[i]).cast<float>();
  const PointKdTree tree(posed);
  double sum = 0;
  for (const Eigen::Vector3d& p : points) {
    const Eigen::Vector3d q = T_est * p;
    const int j = tree.Nearest(q.cast<float>());
    sum += (q - T_true * points[static_cast<size_t>(j)]).norm();
  }
  return 1000.0 * sum / static_cast<double>(points.size());
}

double PointTranslationErrorMm(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_true, const Eigen::Vector3d& c) {
  return 1000.0 * (T_est * c - T_true * c).norm();
}

double AccuracyAuc(const std::vector<double>& errors_mm, double max_mm) {
  if (errors_mm.empty() || !(max_mm > 0)) return 0;
  double sum = 0;
  for (double e : errors_mm)
    if (std::isfinite(e)) sum += std::max(0.0, 1.0 - e / max_mm);
  return sum / static_cast<double>(errors_mm.size());
}

double AddRecall(const std::vector<double>& add_mm, double diameter_mm, double fraction) {
  if (add_mm.empty()) return 0;
  const double limit = fraction * diameter_mm;
  const auto good = std::count_if(add_mm.begin(), add_mm.end(), [&](double a) { return std::isfinite(a) && a < limit; });
  return static_cast<double>(good) / static_cast<double>(add_mm.size());
}

double IndexSetIoU(std::vector<int> a, std::vector<int> b) {
  std::sort(a.begin(), a.end());
  a.erase(std::unique(a.begin(), a.end()), a.end());
  std::sort(b.begin(), b.end());
  b.erase(std::unique(b.begin(), b.end()), b.end());
  if (a.empty() && b.empty()) return 1.0;
  std::vector<int> inter;
  std::set_intersection(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(inter));
  const double uni = static_cast<double>(a.size() + b.size() - inter.size());
  return static_cast<double>(inter.size()) / uni;
}

double MaskIoU(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  if (a.size() != b.size()) throw std::invalid_argument("MaskIoU: masks differ in length (" + std::to_string(a.size()) + " vs " + std::to_string(b.size()) + ")");
  size_t inter = 0, uni = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const bool x = a[i] != 0, y = b[i] != 0;
    inter += (x && y);
    uni += (x || y);
  }
  return uni == 0 ? 1.0 : static_cast<double>(inter) / static_cast<double>(uni);
}

int OverlapFrames(const FrameInterval& a, const FrameInterval& b) {
  const int lo = std::max(a.first, b.first), hi = std::min(a.last, b.last);
  return hi >= lo ? hi - lo + 1 : 0;
}

IntervalMatching MatchIntervals(const std::vector<FrameInterval>& truth, const std::vector<FrameInterval>& detected) {
  IntervalMatching m;
  m.detected_of_true.assign(truth.size(), -1);
  m.true_of_detected.assign(detected.size(), -1);
  std::vector<std::tuple<int, int, int>> pairs;  // (-overlap, true, detected): sorted = greedy order
  for (size_t t = 0; t < truth.size(); ++t)
    for (size_t d = 0; d < detected.size(); ++d) {
      const int o = OverlapFrames(truth[t], detected[d]);
      if (o > 0) pairs.emplace_back(-o, static_cast<int>(t), static_cast<int>(d));
    }
  std::sort(pairs.begin(), pairs.end());
  for (const auto& [neg, t, d] : pairs) {
    (void)neg;
    if (m.detected_of_true[t] >= 0 || m.true_of_detected[d] >= 0) continue;
    m.detected_of_true[t] = d;
    m.true_of_detected[d] = t;
  }
  m.false_interactions = static_cast<int>(std::count(m.true_of_detected.begin(), m.true_of_detected.end(), -1));
  return m;
}

OnsetOffsetError IntervalError(const FrameInterval& truth, const FrameInterval& detected) {
  return {detected.first - truth.first, detected.last - truth.last};
}

Eigen::Isometry3d RebaseMotion(const Eigen::Isometry3d& T_ref_t, const Eigen::Isometry3d& T_ref_first) {
  // p_t = T_ref_t p_ref and p_first = T_ref_first p_ref  =>  p_t = T_ref_t T_ref_first^-1 p_first.
  return T_ref_t * T_ref_first.inverse();
}

StreamingStats::StreamingStats(double bin_width, double range)
    : bin_width_(bin_width), range_(range), bins_(static_cast<size_t>(std::ceil(range / bin_width)), 0) {
  if (!(bin_width > 0) || !(range > bin_width)) throw std::invalid_argument("StreamingStats: need 0 < bin_width < range");
}

void StreamingStats::Add(double value) {
  if (!std::isfinite(value)) return;
  value = std::max(value, 0.0);  // distances: never negative
  ++count_;
  sum_ += value;
  max_ = std::max(max_, value);
  const size_t b = static_cast<size_t>(value / bin_width_);
  if (b < bins_.size())
    ++bins_[b];
  else
    overflow_.push_back(value);
}

void StreamingStats::Merge(const StreamingStats& other) {
  if (other.bins_.size() != bins_.size() || other.bin_width_ != bin_width_)
    throw std::invalid_argument("StreamingStats::Merge: different binning");
  for (size_t i = 0; i < bins_.size(); ++i) bins_[i] += other.bins_[i];
  overflow_.insert(overflow_.end(), other.overflow_.begin(), other.overflow_.end());
  count_ += other.count_;
  sum_ += other.sum_;
  max_ = std::max(max_, other.max_);
}

double StreamingStats::Quantile(double q) const {
  // Order statistic k (0-based) estimated by spreading a bin's values evenly over the bin;
  // then numpy-style interpolation between the order statistics around q (n - 1).
  std::vector<double> over = overflow_;
  std::sort(over.begin(), over.end());
  auto order_stat = [&](long k) {
    long before = 0;
    for (size_t b = 0; b < bins_.size(); ++b) {
      const long c = static_cast<long>(bins_[b]);
      if (k < before + c) return (static_cast<double>(b) + (static_cast<double>(k - before) + 0.5) / static_cast<double>(c)) * bin_width_;
      before += c;
    }
    return over.at(static_cast<size_t>(k - before));
  };
  const double r = std::clamp(q, 0.0, 1.0) * static_cast<double>(count_ - 1);
  const long i = static_cast<long>(std::floor(r));
  const double f = r - static_cast<double>(i);
  const double lo = order_stat(i);
  const double v = (i + 1 < count_) ? lo + f * (order_stat(i + 1) - lo) : lo;
  return std::min(v, max_);
}

SummaryStats StreamingStats::Summary() const {
  SummaryStats s;
  s.count = static_cast<int>(count_);
  if (count_ == 0) return s;
  s.mean = sum_ / static_cast<double>(count_);
  s.max = max_;
  s.median = Quantile(0.5);
  s.p90 = Quantile(0.9);
  return s;
}

}  // namespace cmx
