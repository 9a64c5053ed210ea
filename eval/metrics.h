#pragma once
// Metrics of docs/eval.md as pure functions on plain values (no file I/O), so each one can be
// tested on hand-made cases with known answers.
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <vector>

namespace cmx {

/// Mean, median, max and 90th percentile of a series. `count` = 0 means "no values" (the other
/// fields are then 0 and must be reported as null, never as numbers).
struct SummaryStats {
  int count = 0;
  double mean = 0;
  double median = 0;
  double max = 0;
  double p90 = 0;
};

/// Percentiles interpolate linearly between order statistics (numpy's default): the q-quantile
/// of sorted x[0..n-1] is x[i] + f (x[i+1] - x[i]) with q (n-1) = i + f. Non-finite values are
/// ignored.
SummaryStats Summarize(std::vector<double> values);
/// The q-quantile (q in [0, 1]) as above; 0 for an empty series.
double Quantile(std::vector<double> values, double q);

/// Geodesic distance between two rotations: the angle of R_est^T R_true [deg], in [0, 180].
double RotationErrorDeg(const Eigen::Matrix3d& R_est, const Eigen::Matrix3d& R_true);
/// |t_est - t_true| [mm] for translations given in metres.
double TranslationErrorMm(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_true);
/// ADD: mean over points of |T_est p - T_true p| [mm] (points in metres). 0 for no points.
double AddMm(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_true, const std::vector<Eigen::Vector3d>& points);
/// ADD-S, the symmetric ADD (Hinterstoisser et al. 2012): mean over points of the distance from
/// T_est p to the nearest of the points posed by T_true [mm]. A turn about an axis the object is
/// symmetric about (a pitcher's body) costs nothing. 0 for no points.
double AddSMm(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_true, const std::vector<Eigen::Vector3d>& points);
/// Translation error of the object's own frame: |T_est c - T_true c| [mm] for its point c
/// (e.g. its centroid at the reference frame), not the lever arm about the camera origin.
double PointTranslationErrorMm(const Eigen::Isometry3d& T_est, const Eigen::Isometry3d& T_true, const Eigen::Vector3d& c);
/// Area under the accuracy curve of ADD(-S) errors (PoseCNN, YCB-Video): the fraction of frames
/// with an error below t, averaged over t in [0, max_mm]; = mean of max(0, 1 - e / max_mm), a
/// non-finite error counting 0. In [0, 1]; 0 for no frames.
double AccuracyAuc(const std::vector<double>& errors_mm, double max_mm = 100.0);
/// Largest distance between two of the points [mm] (exact, O(n^2); above `max_points` points a
/// deterministic evenly strided subset of that many is used).
double DiameterMm(const std::vector<Eigen::Vector3d>& points, int max_points = 3000);
/// Recall at a fraction of the diameter: the fraction of frames whose ADD (or ADD-S) is below
/// `fraction` x diameter (ADD-0.1d; not BOP's recall, which averages several error functions).
/// 0 for no frames.
double AddRecall(const std::vector<double>& add_mm, double diameter_mm, double fraction = 0.1);

/// Intersection over union of two index sets (duplicates ignored). Both empty: 1 (they agree).
double IndexSetIoU(std::vector<int> a, std::vector<int> b);
/// IoU of two boolean masks of equal length (throws std::invalid_argument otherwise).
double MaskIoU(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b);

/// A closed frame interval [first, last] (both inclusive, like onset/offset frames).
struct FrameInterval {
  int first = 0;
  int last = -1;
  int length() const { return last >= first ? last - first + 1 : 0; }
};
/// Number of frames two intervals share (0 when disjoint).
int OverlapFrames(const FrameInterval& a, const FrameInterval& b);

/// One-to-one matching of true and detected interaction intervals: a true interval is detected
/// when a detected interval overlaps it. Pairs are taken greedily by decreasing overlap (ties:
/// lower true index, then lower detected index), so the result does not depend on list order
/// beyond those ties. Detected intervals left unmatched are false interactions.
struct IntervalMatching {
  std::vector<int> detected_of_true;  ///< per true interval: index of its detected interval, -1 = missed
  std::vector<int> true_of_detected;  ///< per detected interval: index of its true interval, -1 = false
  int false_interactions = 0;
};
IntervalMatching MatchIntervals(const std::vector<FrameInterval>& truth, const std::vector<FrameInterval>& detected);

/// Onset/offset error: detected minus true first/last contact frame [frames] (positive = late).
struct OnsetOffsetError {
  int onset_frames = 0;
  int offset_frames = 0;
};
OnsetOffsetError IntervalError(const FrameInterval& truth, const FrameInterval& detected);

/// Motion of frame t relative to frame `first`, from poses relative to another reference r:
/// given T_r_t (p_t = T_r_t p_r) for t and for `first`, returns T_first_t = T_r_t T_r_first^-1.
Eigen::Isometry3d RebaseMotion(const Eigen::Isometry3d& T_ref_t, const Eigen::Isometry3d& T_ref_first);

/// Quantiles of a very long series without storing it: a histogram of fixed
/// bins (values beyond the range kept exactly). Quantiles interpolate inside the bin, so they are
/// within one bin width of the exact value; mean and max are exact (sums in insertion order).
class StreamingStats {
 public:
  explicit StreamingStats(double bin_width = 0.01, double range = 1000.0);
  void Add(double value);  ///< non-finite values are ignored
  void Merge(const StreamingStats& other);
  SummaryStats Summary() const;
  long count() const { return count_; }

 private:
  double Quantile(double q) const;
  double bin_width_, range_;
  std::vector<uint64_t> bins_;
  std::vector<double> overflow_;
  long count_ = 0;
  double sum_ = 0, max_ = 0;
};

}  // namespace cmx
