#include "robot/articulation.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace cmx {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

double RotationAngle(const Eigen::Matrix3d& R) {
  // acos of the trace is inaccurate near 0; the quaternion form is not.
  const Eigen::Quaterniond q(R);
  return 2.0 * std::atan2(q.vec().norm(), std::abs(q.w()));
}

// Twist of R about the unit axis w (swing-twist decomposition), in (-pi, pi].
double TwistAngle(const Eigen::Matrix3d& R, const Eigen::Vector3d& w) {
  const Eigen::Quaterniond q(R);
  double a = 2.0 * std::atan2(q.vec().dot(w), q.w());
  if (a > M_PI) a -= 2 * M_PI;
  if (a <= -M_PI) a += 2 * M_PI;
  return a;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  return v[m];
}

// One candidate joint evaluated on every frame.
struct Candidate {
  bool valid = false;
  Eigen::Vector3d axis = Eigen::Vector3d::Zero(), point = Eigen::Vector3d::Zero();
  std::vector<double> values, pos, rot;  // per frame; rot in degrees
};

Eigen::Vector3d TopEigenvector(const Eigen::Matrix3d& M, double* top_value) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
  *top_value = es.eigenvalues()(2);
  return es.eigenvectors().col(2);
}

Candidate FitRevolute(const std::vector<Eigen::Isometry3d>& T, const Eigen::Vector3d& ref, const std::vector<int>& use) {
  Candidate c;
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  int strongest = -1;
  double strongest_angle = 0;
  for (int t : use) {
    const Eigen::AngleAxisd aa(T[t].linear());
    const Eigen::Vector3d v = aa.angle() * aa.axis();
    M += v * v.transpose();
    if (aa.angle() > strongest_angle) strongest_angle = aa.angle(), strongest = t;
  }
  double top = 0;
  Eigen::Vector3d w = TopEigenvector(M, &top);
  if (strongest < 0 || top < 1e-10) return c;  // no rotation at all
  const Eigen::AngleAxisd aa(T[strongest].linear());
  if ((aa.angle() * aa.axis()).dot(w) < 0) w = -w;  // the strongest rotation is positive

  // Point: sum_t |A_t c - t_t|^2 with A_t = I - R(w, a_t); A_t w = 0, so w w^T fixes the free
  // coordinate along the axis (then moved to the foot of the reference point).
  Eigen::Matrix3d N = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (int t : use) {
    const double a = TwistAngle(T[t].linear(), w);
    const Eigen::Matrix3d A = Eigen::Matrix3d::Identity() - Eigen::AngleAxisd(a, w).toRotationMatrix();
    N += A.transpose() * A;
    b += A.transpose() * T[t].translation();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(N);
  // Two of N's eigenvalues are ~ sum (2 sin(a/2))^2; both must be clearly above zero.
  if (es.eigenvalues()(1) < 1e-8) return c;
  const double s = std::max(N.trace(), 1e-12);
  const Eigen::Matrix3d P = w * w.transpose();
  Eigen::Vector3d point = (N + s * P).ldlt().solve(b + s * P * ref);
  point += w * w.dot(ref - point);
  if (!point.allFinite()) return c;

  c.valid = true;
  c.axis = w;
  c.point = point;
  const size_t n = T.size();
  c.values.resize(n);
  c.pos.resize(n);
  c.rot.resize(n);
  for (size_t t = 0; t < n; ++t) {
    const double a = TwistAngle(T[t].linear(), w);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(a, w).toRotationMatrix();
    const Eigen::Vector3d predicted = R * (ref - point) + point;
    c.values[t] = a;
    c.pos[t] = (T[t] * ref - predicted).norm();
    c.rot[t] = RotationAngle(R.transpose() * T[t].linear()) * kRadToDeg;
  }
  return c;
}

Candidate FitPrismatic(const std::vector<Eigen::Isometry3d>& T, const Eigen::Vector3d& ref, const std::vector<int>& use) {
  Candidate c;
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  int strongest = -1;
  double strongest_norm = 0;
  for (int t : use) {
    const Eigen::Vector3d d = T[t] * ref - ref;
    M += d * d.transpose();
    if (d.norm() > strongest_norm) strongest_norm = d.norm(), strongest = t;
  }
  double top = 0;
  Eigen::Vector3d u = TopEigenvector(M, &top);
  if (strongest < 0 || top < 1e-14) return c;  // no displacement at all
  if ((T[strongest] * ref - ref).dot(u) < 0) u = -u;
  c.valid = true;
  c.axis = u;
  c.point = ref;
  const size_t n = T.size();
  c.values.resize(n);
  c.pos.resize(n);
  c.rot.resize(n);
  for (size_t t = 0; t < n; ++t) {
    const Eigen::Vector3d d = T[t] * ref - ref;
    c.values[t] = d.dot(u);
    c.pos[t] = (d - c.values[t] * u).norm();
    c.rot[t] = RotationAngle(T[t].linear()) * kRadToDeg;
  }
  return c;
}

// Frame-to-frame jitter of the pose series: second differences of the reference point's
// positions and of the rotation increments. For white noise of sigma per axis a second
// difference has variance 6 sigma^2 per axis, and the median of a chi(3) variable is 1.538, so
// sigma = median |second difference| / (sqrt(6) 1.538). A smooth motion adds only its
// acceleration * dt^2 (about a millimetre for a door opened in 2 s at 30 fps).
void EstimateJitter(const std::vector<Eigen::Isometry3d>& T, const Eigen::Vector3d& ref, double* sigma_pos, double* sigma_rot) {
  std::vector<double> ep, er;
  for (size_t t = 1; t + 1 < T.size(); ++t) {
    ep.push_back((T[t + 1] * ref - 2.0 * (T[t] * ref) + T[t - 1] * ref).norm());
    const Eigen::AngleAxisd a(T[t + 1].linear() * T[t].linear().transpose());
    const Eigen::AngleAxisd b(T[t].linear() * T[t - 1].linear().transpose());
    er.push_back((a.angle() * a.axis() - b.angle() * b.axis()).norm());
  }
  const double k = 1.0 / (std::sqrt(6.0) * 1.538);
  *sigma_pos = k * Median(ep);
  *sigma_rot = k * Median(er);
}

struct RobustFit {
  Candidate cand;
  std::vector<int> inlier;  // per frame
  JointFitSummary summary;
};

// Fit on the trimmed window, flag frames (all of them) by a robust residual threshold, refit
// on the window's inliers; twice.
template <class FitFn>
RobustFit FitRobust(FitFn fit, const std::vector<Eigen::Isometry3d>& T, const Eigen::Vector3d& ref, int trim,
                    const RobotOptions& o) {
  const int n = static_cast<int>(T.size());
  std::vector<int> use;
  for (int t = trim; t < n - trim; ++t) use.push_back(t);
  RobustFit r;
  r.cand = fit(T, ref, use);
  if (!r.cand.valid) return r;
  r.inlier.assign(n, 1);
  for (int iteration = 0; iteration < 2; ++iteration) {
    std::vector<double> pos, rot;
    for (int t : use) pos.push_back(r.cand.pos[t]), rot.push_back(r.cand.rot[t]);
    // Residuals are >= 0: 1.4826 * median is a robust sigma; the floors keep noise-free fits
    // from flagging round-off.
    const double pos_thr = std::max(o.outlier_sigma * 1.4826 * Median(pos), 0.25 * o.position_tolerance);
    const double rot_thr = std::max(o.outlier_sigma * 1.4826 * Median(rot), 0.25 * o.rotation_tolerance_deg);
    std::vector<int> inlier(n, 0), next;
    for (int t = 0; t < n; ++t) {
      inlier[t] = r.cand.pos[t] <= pos_thr && r.cand.rot[t] <= rot_thr;
      if (inlier[t] && t >= trim && t < n - trim) next.push_back(t);
    }
    if (static_cast<int>(next.size()) < o.min_frames) break;
    r.inlier = inlier;
    if (next == use) break;
    Candidate refit = fit(T, ref, next);
    if (!refit.valid) break;
    r.cand = refit;
    use = next;
  }
  // Summary over the frames used by the fit.
  double sp = 0, sr = 0;
  int m = 0;
  for (int t = 0; t < n; ++t) {
    if (!r.inlier[t] || t < trim || t >= n - trim) continue;
    sp += r.cand.pos[t] * r.cand.pos[t];
    sr += r.cand.rot[t] * r.cand.rot[t];
    ++m;
  }
  if (m == 0) {  // the inlier flags came from an earlier fit; fall back to the used frames
    for (int t : use) sp += r.cand.pos[t] * r.cand.pos[t], sr += r.cand.rot[t] * r.cand.rot[t], ++m;
  }
  r.summary.valid = true;
  r.summary.rms_position = std::sqrt(sp / m);
  r.summary.rms_rotation_deg = std::sqrt(sr / m);
  r.summary.score = std::max(r.summary.rms_position / o.position_tolerance, r.summary.rms_rotation_deg / o.rotation_tolerance_deg);
  r.summary.inlier_frames = 0;
  for (int v : r.inlier) r.summary.inlier_frames += v;
  return r;
}

}  // namespace

ArticulationModel FitArticulation(const std::vector<Eigen::Isometry3d>& motions, const Eigen::Vector3d& reference_point,
                                  const RobotOptions& options) {
  options.Check();
  const int n = static_cast<int>(motions.size());
  if (n < options.min_frames) {
    std::ostringstream s;
    s << "robot: articulation needs at least robot.min_frames = " << options.min_frames << " poses (got " << n << ")";
    throw std::invalid_argument(s.str());
  }
  if (!reference_point.allFinite()) throw std::invalid_argument("robot: articulation reference (contact) point is not finite");
  for (int t = 0; t < n; ++t) {
    if (!motions[t].matrix().allFinite()) {
      throw std::invalid_argument("robot: articulation pose " + std::to_string(t) + " is not finite");
    }
  }
  // Trimming never leaves fewer than min_frames frames.
  const int trim = std::max(0, std::min(options.trim_frames, (n - options.min_frames) / 2));

  ArticulationModel m;
  // Tolerances widen with the pose noise: a joint fit to poses with per-axis noise sigma has an
  // rms residual of about sqrt(3) sigma.
  double sigma_pos = 0, sigma_rot = 0;
  EstimateJitter(motions, reference_point, &sigma_pos, &sigma_rot);
  m.noise_position = std::sqrt(3.0) * sigma_pos;
  m.noise_rotation_deg = std::sqrt(3.0) * sigma_rot * kRadToDeg;
  RobotOptions o = options;
  o.position_tolerance = std::max(options.position_tolerance, options.noise_factor * m.noise_position);
  o.rotation_tolerance_deg = std::max(options.rotation_tolerance_deg, options.noise_factor * m.noise_rotation_deg);
  m.position_tolerance = o.position_tolerance;
  m.rotation_tolerance_deg = o.rotation_tolerance_deg;
  for (int t = 0; t < n; ++t) {
    m.max_rotation_deg = std::max(m.max_rotation_deg, RotationAngle(motions[t].linear()) * kRadToDeg);
    m.max_displacement = std::max(m.max_displacement, (motions[t] * reference_point - reference_point).norm());
  }
  const RobustFit rev = FitRobust(FitRevolute, motions, reference_point, trim, o);
  const RobustFit pri = FitRobust(FitPrismatic, motions, reference_point, trim, o);
  m.revolute = rev.summary;
  m.prismatic = pri.summary;

  // Robust largest rotation over all frames but the trimmed ends: its 80th percentile, so one
  // noisy end frame cannot turn a slide into a hinge, while a hinge whose early frames happen to
  // fit a line (a door's first 12 of 40 frames) is not called a slide.
  double inlier_rotation = 0;
  {
    std::vector<double> angles;
    for (int t = trim; t < n - trim; ++t) angles.push_back(RotationAngle(motions[t].linear()) * kRadToDeg);
    if (!angles.empty()) {
      const size_t k = std::min(angles.size() - 1, static_cast<size_t>(0.8 * static_cast<double>(angles.size())));
      std::nth_element(angles.begin(), angles.begin() + static_cast<std::ptrdiff_t>(k), angles.end());
      inlier_rotation = angles[k];
    }
  }
  // A slide must also explain most frames, not a short stretch of a larger motion.
  const bool prismatic_covers = pri.summary.valid && pri.summary.inlier_frames >= 0.7 * n;
  const auto conf = [&](const RobustFit& f) {
    return f.summary.valid ? std::exp(-0.5 * f.summary.score * f.summary.score) * f.summary.inlier_frames / n : 0.0;
  };
  const RobustFit* chosen = nullptr;
  std::ostringstream why;
  why.precision(3);
  if (m.max_displacement < options.min_motion && m.max_rotation_deg < options.prismatic_max_rotation_deg) {
    why << "no significant motion (contact point moves " << m.max_displacement * 1000 << " mm, rotation "
        << m.max_rotation_deg << " deg)";
  } else if (prismatic_covers && pri.summary.rms_position <= o.position_tolerance &&
             inlier_rotation < options.prismatic_max_rotation_deg) {
    chosen = &pri;
    m.type = "prismatic";
    why << "rotation below " << options.prismatic_max_rotation_deg << " deg, straight-line residual "
        << pri.summary.rms_position * 1000 << " mm";
  } else if (rev.summary.valid && rev.summary.score <= 1.0) {
    chosen = &rev;
    m.type = "revolute";
    why << "fixed-axis rotation fits: residual " << rev.summary.rms_position * 1000 << " mm, "
        << rev.summary.rms_rotation_deg << " deg";
  } else if (pri.summary.valid && pri.summary.score <= 1.0) {
    chosen = &pri;
    m.type = "prismatic";
    why << "straight-line fit: residual " << pri.summary.rms_position * 1000 << " mm, " << pri.summary.rms_rotation_deg
        << " deg";
  } else {
    why << "neither joint fits: revolute " << rev.summary.rms_position * 1000 << " mm / " << rev.summary.rms_rotation_deg
        << " deg, prismatic " << pri.summary.rms_position * 1000 << " mm / " << pri.summary.rms_rotation_deg << " deg";
  }
  m.reason = why.str();

  if (chosen) {
    m.axis = chosen->cand.axis;
    m.point = chosen->cand.point;
    m.values = chosen->cand.values;
    m.inlier = chosen->inlier;
    m.position_residual = chosen->cand.pos;
    m.rotation_residual_deg = chosen->cand.rot;
    m.rms_position = chosen->summary.rms_position;
    m.rms_rotation_deg = chosen->summary.rms_rotation_deg;
    m.confidence = conf(*chosen);
    // Range: min / max of a moving median over the inlier frames (symmetric windows shrinking
    // at the ends, so a monotonic noise-free series keeps its values exactly).
    std::vector<int> frames;
    for (int t = 0; t < n; ++t) {
      if (m.inlier[t]) frames.push_back(t);
    }
    m.values_smoothed = m.values;
    const int f = static_cast<int>(frames.size()), h = options.range_smoothing / 2;
    for (int i = 0; i < f; ++i) {
      const int w = std::min({h, i, f - 1 - i});
      std::vector<double> window;
      for (int j = i - w; j <= i + w; ++j) window.push_back(m.values[frames[j]]);
      m.values_smoothed[frames[i]] = Median(window);
    }
    for (int i = 0; i < f; ++i) {
      const double v = m.values_smoothed[frames[i]];
      m.range_lo = i == 0 ? v : std::min(m.range_lo, v);
      m.range_hi = i == 0 ? v : std::max(m.range_hi, v);
    }
  } else {
    m.type = "free";
    m.values.assign(n, 0.0);
    m.values_smoothed.assign(n, 0.0);
    m.inlier.assign(n, 1);
    m.position_residual.assign(n, 0.0);
    m.rotation_residual_deg.assign(n, 0.0);
    m.confidence = m.max_displacement < options.min_motion && m.max_rotation_deg < options.prismatic_max_rotation_deg
                       ? 0.0
                       : 1.0 - std::max(conf(rev), conf(pri));
  }
  return m;
}

Eigen::Isometry3d JointMotion(const ArticulationModel& model, double value) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (model.type == "revolute") {
    T.linear() = Eigen::AngleAxisd(value, model.axis).toRotationMatrix();
    T.translation() = model.point - T.linear() * model.point;
  } else if (model.type == "prismatic") {
    T.translation() = value * model.axis;
  }
  return T;
}

}  // namespace cmx
