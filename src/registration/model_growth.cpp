#include "registration/model_growth.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cstdlib>
#include <numeric>

#include "core/point_kdtree.h"
#include "registration/correspondence.h"
#include "registration/rigid_estimation.h"
#include "registration/voxel_subset.h"

namespace cmx {

namespace {

int Find(std::vector<int>& parent, int i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

// The rigid motion that carries src onto dst in the least-squares sense; with the points
// (nearly) collinear, the rotation about their line is not observed: their mean translation.
Eigen::Isometry3f FitMotion(const std::vector<Eigen::Vector3f>& src, const std::vector<Eigen::Vector3f>& dst,
                            bool collinear) {
  if (!collinear) return EstimateRigidUmeyama(src, dst).cast<float>();
  Eigen::Vector3f shift = Eigen::Vector3f::Zero();
  for (size_t k = 0; k < src.size(); ++k) shift += dst[k] - src[k];
  Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
  T.translation() = shift / static_cast<float>(src.size());
  return T;
}

}  // namespace

UnexplainedPoints FindUnexplainedPoints(const PointCloud& state, const PointCloud& frame, int frame_points,
                                        const GrowthOptions& options, int max_points) {
  UnexplainedPoints out;
  const int m = std::min(frame_points, static_cast<int>(frame.size()));
  if (state.size() < static_cast<size_t>(kGrowthAnchors) || m <= 0 || max_points <= 0) return out;
  const PointKdTree tree(state.points);
  const float d2_max = static_cast<float>(options.distance * options.distance);
  std::vector<char> lacking(m, 0);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < m; ++i) {
    float d2 = 0;
    lacking[i] = tree.Nearest(frame.points[i], d2_max, &d2) < 0 ? 1 : 0;
  }

  // Pixel-connected sets of lacking points (4-neighbours on the frame's pixel grid).
  // The frame's pixel step: the greatest common divisor of its pixels' offsets.
  int s = 0;
  for (int i = 1; i < m; ++i)
    s = std::gcd(s, std::gcd(std::abs(frame.pixels[i].x() - frame.pixels[0].x()), std::abs(frame.pixels[i].y() - frame.pixels[0].y())));
  s = std::max(s, 1);
  int gw = 0, gh = 0;
  for (int i = 0; i < m; ++i) {
    gw = std::max(gw, frame.pixels[i].x() / s + 1);
    gh = std::max(gh, frame.pixels[i].y() / s + 1);
  }
  std::vector<int> cell(static_cast<size_t>(gw) * gh, -1), cell_all(static_cast<size_t>(gw) * gh, -1);
  for (int i = 0; i < m; ++i) {
    const size_t c = static_cast<size_t>(frame.pixels[i].y() / s) * gw + frame.pixels[i].x() / s;
    cell_all[c] = i;
    if (lacking[i]) cell[c] = i;
  }
  // Whether neighbours i and j continue one surface: close in 3D and alike in colour.
  std::vector<Eigen::Vector3f> chroma;
  const bool by_color = options.max_color_difference > 0 && frame.colors.size() == frame.size();
  if (by_color) {
    chroma.resize(m);
    for (int i = 0; i < m; ++i) chroma[i] = Chromaticity(frame.colors[i]);
  }
  const float max_dc = static_cast<float>(options.max_color_difference);
  auto continues = [&](int i, int j) {
    return (frame.points[i] - frame.points[j]).squaredNorm() <= d2_max &&
           (!by_color || (chroma[i] - chroma[j]).cwiseAbs().maxCoeff() <= max_dc);
  };
  std::vector<int> parent(m);
  std::iota(parent.begin(), parent.end(), 0);
  for (int i = 0; i < m; ++i) {
    if (!lacking[i]) continue;
    const int gx = frame.pixels[i].x() / s, gy = frame.pixels[i].y() / s;
    for (const auto& [dx, dy] : {std::pair<int, int>{1, 0}, {0, 1}}) {
      if (gx + dx >= gw || gy + dy >= gh) continue;
      const int j = cell[static_cast<size_t>(gy + dy) * gw + gx + dx];
      if (j < 0 || !continues(i, j)) continue;
      const int a = Find(parent, i), b = Find(parent, j);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  }
  std::vector<int> size(m, 0);
  for (int i = 0; i < m; ++i)
    if (lacking[i]) ++size[Find(parent, i)];
  // Each lacking point's anchors lie on the surface it continues: the nearest explained frame
  // point reached through depth-continuous neighbours (a breadth-first search from the lacking
  // sets' borders), and the state points nearest that one. A disoccluded patch of table takes
  // the table's points, not those of the arm that hid it; a set with no continuous border (a
  // surface on its own) takes the state points nearest it.
  std::vector<int> source(m, -1), queue;
  auto neighbours = [&](int i, auto&& visit) {
    const int gx = frame.pixels[i].x() / s, gy = frame.pixels[i].y() / s;
    for (const auto& [dx, dy] : {std::pair<int, int>{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
      const int x = gx + dx, y = gy + dy;
      if (x < 0 || y < 0 || x >= gw || y >= gh) continue;
      const int j = cell_all[static_cast<size_t>(y) * gw + x];
      if (j >= 0 && continues(i, j)) visit(j);
    }
  };
  for (int i = 0; i < m; ++i)
    if (lacking[i] && size[Find(parent, i)] >= options.min_points)
      neighbours(i, [&](int j) {
        if (!lacking[j] && source[i] < 0) {
          source[i] = j;
          queue.push_back(i);
        }
      });
  for (size_t q = 0; q < queue.size(); ++q) {
    const int i = queue[q];
    neighbours(i, [&](int j) {
      if (lacking[j] && source[j] < 0) {
        source[j] = source[i];
        queue.push_back(j);
      }
    });
  }
  std::vector<int> kept;
  std::vector<Eigen::Vector3f> kept_points;
  for (int i = 0; i < m; ++i)
    if (lacking[i] && size[Find(parent, i)] >= options.min_points) {
      kept.push_back(i);
      kept_points.push_back(frame.points[i]);
    }
  for (int k : VoxelSubset(kept_points, options.spacing)) {
    if (static_cast<int>(out.frame_points.size()) >= max_points) break;
    out.frame_points.push_back(kept[k]);
  }
  out.anchors.resize(out.frame_points.size());
#pragma omp parallel for schedule(static)
  for (int k = 0; k < static_cast<int>(out.frame_points.size()); ++k) {
    const int i = out.frame_points[k];
    int idx[kGrowthAnchors];
    float d2[kGrowthAnchors];
    const int found = tree.Knn(frame.points[source[i] >= 0 ? source[i] : i], kGrowthAnchors, idx, d2);
    for (int a = 0; a < kGrowthAnchors; ++a) out.anchors[k][a] = idx[a < found ? a : 0];
  }
  return out;
}

void CarryBackGrownPoints(const std::vector<int>& first_rows, int first_grown, const std::vector<GrowthAnchors>& anchors,
                          PointTrajectories* trajectories, std::vector<Eigen::Vector3f>* row0_normals) {
  PointTrajectories& tr = *trajectories;
  const int n = tr.points;
  // Points that appear in the same row carry back together (their anchors appeared before).
  for (int begin = first_grown; begin < n;) {
    int end = begin;
    while (end < n && first_rows[end] == first_rows[begin]) ++end;
    const int b = first_rows[begin];
#pragma omp parallel for schedule(static)
    for (int i = begin; i < end; ++i) {
      const GrowthAnchors& a = anchors[static_cast<size_t>(i - first_grown)];
      std::vector<Eigen::Vector3f> src(kGrowthAnchors), dst(kGrowthAnchors);
      Eigen::Matrix<float, 3, kGrowthAnchors> m;
      for (int k = 0; k < kGrowthAnchors; ++k) m.col(k) = src[k] = tr.at(b, a[k]);
      const Eigen::Matrix3f cov = (m.colwise() - m.rowwise().mean()) * (m.colwise() - m.rowwise().mean()).transpose();
      // Spread across the line of the anchors below 1 mm: collinear.
      const bool collinear = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f>(cov, Eigen::EigenvaluesOnly).eigenvalues()(1) <
                             kGrowthAnchors * 1e-6f;
      const Eigen::Vector3f p = tr.at(b, i);
      for (int r = 0; r < b; ++r) {
        for (int k = 0; k < kGrowthAnchors; ++k) dst[k] = tr.at(r, a[k]);
        const Eigen::Isometry3f T = FitMotion(src, dst, collinear);
        tr.at(r, i) = T * p;
        if (r == 0 && row0_normals) (*row0_normals)[i] = (T.linear() * (*row0_normals)[i]).normalized();
      }
    }
    begin = end;
  }
}

}  // namespace cmx
