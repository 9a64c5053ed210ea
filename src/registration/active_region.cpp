#include "registration/active_region.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "registration/correspondence.h"

namespace cmx {

std::vector<int> SelectActivePoints(const PointCloud& state, const std::vector<Eigen::Vector3f>& previous,
                                    const std::vector<Vector6d>& initial, const PointCloud& frame,
                                    const FrameGrid& grid, const StiffnessGraph& graph,
                                    const ActiveRegionOptions& options) {
  const int n = static_cast<int>(state.size());
  auto every_point = [n] {
    std::vector<int> all(n);
    std::iota(all.begin(), all.end(), 0);
    return all;
  };
  if (options.hops <= 0 || graph.points != n) return every_point();
  const float motion2 = static_cast<float>(options.min_motion * options.min_motion);
  // The frame's depth at each point's pixel minus the point's (0 where the frame has none).
  std::vector<float> change(n, 0.f);
  std::vector<char> seen(n, 0);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    int gu, gv;
    if (!grid.CellOf(state.points[i], &gu, &gv)) continue;
    const int k = grid.Index(gu, gv);
    if (k < 0) continue;
    change[i] = frame.points[k].z() - state.points[i].z();
    seen[i] = 1;
  }
  // hop distance from the nearest seed; -1 = not reached
  std::vector<int> hop(n, -1);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f& p = state.points[i];
    bool seed = i < static_cast<int>(previous.size()) && (p - previous[i]).squaredNorm() > motion2;
    if (!seed && !initial.empty()) seed = initial[i].tail<3>().squaredNorm() > motion2;
    if (!seed && seen[i]) {
      // The mean change over the point and its graph neighbours: a surface that moved agrees,
      // the sensor's noise averages out.
      float sum = change[i];
      int count = 1;
      for (int a = graph.offsets[i]; a < graph.offsets[i + 1]; ++a)
        if (seen[graph.adjacent[a]]) {
          sum += change[graph.adjacent[a]];
          ++count;
        }
      seed = std::abs(sum / count) > static_cast<float>(options.depth_change) * p.z() * p.z();
    }
    if (seed) hop[i] = 0;
  }
  std::vector<int> front;
  for (int i = 0; i < n; ++i)
    if (hop[i] == 0) front.push_back(i);
  std::vector<int> next;
  for (int h = 1; h <= options.hops && !front.empty(); ++h) {
    next.clear();
    for (const int i : front)
      for (int a = graph.offsets[i]; a < graph.offsets[i + 1]; ++a) {
        const int j = graph.adjacent[a];
        if (hop[j] < 0) {
          hop[j] = h;
          next.push_back(j);
        }
      }
    front.swap(next);
  }
  std::vector<int> active;
  for (int i = 0; i < n; ++i)
    if (hop[i] >= 0) active.push_back(i);
  if (active.size() > options.max_fraction * n) return every_point();
  return active;
}

namespace {

constexpr int kMinActive = 16;  // fewer active points: nothing moves in this frame
constexpr double kTravel = 0.05;  // how far a point may move in a frame beyond the pair gate [m]

// Marks the cells within r of a marked cell (a box), rows then columns by running counts.
void DilateCells(int width, int height, int r, std::vector<char>* cells) {
  std::vector<char>& c = *cells;
  std::vector<char> row(c.size(), 0);
  for (int v = 0; v < height; ++v) {
    int count = 0;
    const char* in = &c[static_cast<size_t>(v) * width];
    for (int u = 0; u < std::min(r, width); ++u) count += in[u];
    for (int u = 0; u < width; ++u) {
      if (u + r < width) count += in[u + r];
      if (u - r - 1 >= 0) count -= in[u - r - 1];
      row[static_cast<size_t>(v) * width + u] = count > 0;
    }
  }
  for (int u = 0; u < width; ++u) {
    int count = 0;
    for (int v = 0; v < std::min(r, height); ++v) count += row[static_cast<size_t>(v) * width + u];
    for (int v = 0; v < height; ++v) {
      if (v + r < height) count += row[static_cast<size_t>(v + r) * width + u];
      if (v - r - 1 >= 0) count -= row[static_cast<size_t>(v - r - 1) * width + u];
      c[static_cast<size_t>(v) * width + u] = count > 0;
    }
  }
}

}  // namespace

std::vector<int> FramePointsNear(const PointCloud& points, const PointCloud& frame, const FrameGrid& grid,
                                 const Camera& camera, int pixel_stride, double reach) {
  const int w = grid.width(), h = grid.height();
  std::vector<char> cells(static_cast<size_t>(w) * h, 0);
  float z_min = 0;
  for (const Eigen::Vector3f& p : points.points) {
    int gu, gv;
    if (!grid.CellOf(p, &gu, &gv)) continue;
    cells[static_cast<size_t>(gv) * w + gu] = 1;
    z_min = z_min == 0 ? p.z() : std::min(z_min, p.z());
  }
  std::vector<int> near;
  if (z_min <= 0) return near;
  const double r = std::ceil(std::max(camera.fx, camera.fy) * reach / (z_min * pixel_stride));
  DilateCells(w, h, static_cast<int>(std::min<double>(r, std::max(w, h))), &cells);
  for (size_t k = 0; k < frame.size(); ++k) {
    const int gu = frame.pixels[k].x() / pixel_stride, gv = frame.pixels[k].y() / pixel_stride;
    if (gu >= 0 && gu < w && gv >= 0 && gv < h && cells[static_cast<size_t>(gv) * w + gu]) near.push_back(static_cast<int>(k));
  }
  return near;
}

ActiveRegion::ActiveRegion(const ActiveRegionOptions& options, const Camera* camera, int pixel_stride)
    : enabled_(options.hops > 0 && camera != nullptr),
      options_(options),
      camera_(camera ? *camera : Camera{}),
      pixel_stride_(pixel_stride),
      grid_(std::make_unique<FrameGrid>()) {
  grid_->SetCamera(camera_, pixel_stride_);
}
ActiveRegion::~ActiveRegion() = default;

bool ActiveRegion::Register(const NonRigidIcp& full, const std::vector<char>& torn, const PointCloud& state,
                            const PointCloud& frame, const std::vector<Vector6d>& initial,
                            const std::vector<int>* given_pairs, NonRigidIcpResult* result, int* active_count) {
  const int n = static_cast<int>(state.size());
  *active_count = n;
  if (!enabled_ || frame.pixels.size() != frame.size()) return false;
  grid_->Build(frame);
  const std::vector<int> active =
      SelectActivePoints(state, previous_, initial, frame, *grid_, full.graph(), options_);
  const int m = static_cast<int>(active.size());
  if (m == n) return false;
  NonRigidIcpResult& r = *result;
  r = NonRigidIcpResult{};
  r.parameters.assign(n, Vector6d::Zero());
  r.transforms.assign(n, Eigen::Isometry3f::Identity());
  r.warped_points = state.points;
  r.warped_normals = state.normals;
  r.correspondence.assign(n, -1);
  *active_count = 0;
  if (m < kMinActive) {
    r.converged = true;
    return true;
  }
  std::vector<int> edge_of;
  NonRigidIcp icp(SubGraph(full.graph(), active, &edge_of), full.options());
  icp.SetCamera(camera_, pixel_stride_);
  std::vector<char> sub_torn(edge_of.size(), 0);
  bool any_torn = false;
  for (size_t e = 0; e < edge_of.size(); ++e) {
    sub_torn[e] = torn.empty() ? 0 : torn[edge_of[e]];
    any_torn = any_torn || sub_torn[e];
  }
  if (any_torn) icp.TearEdges(sub_torn);
  const PointCloud sub_state = state.Select(active);
  std::vector<Vector6d> sub_initial;
  if (!initial.empty())
    for (const int i : active) sub_initial.push_back(initial[i]);
  NonRigidIcpResult s;
  // Without given pairs (which index the whole frame) the search sees only the frame's points
  // the active ones can reach.
  std::vector<int> near;
  if (!given_pairs)
    near = FramePointsNear(sub_state, frame, *grid_, camera_, pixel_stride_, full.options().max_distance + kTravel);
  try {
    if (given_pairs) {
      std::vector<int> sub_pairs(m);
      for (int k = 0; k < m; ++k) sub_pairs[k] = (*given_pairs)[active[k]];
      s = icp.RegisterWithPairs(sub_state, frame, sub_pairs, sub_initial);
    } else {
      s = icp.Register(sub_state, frame.Select(near), sub_initial);
      for (int& c : s.correspondence)
        if (c >= 0) c = near[c];
    }
  } catch (const std::invalid_argument&) {
    return false;  // a degenerate part (collinear, too few points): the whole model is solved
  }
  for (int k = 0; k < m; ++k) {
    const int i = active[k];
    r.parameters[i] = s.parameters[k];
    r.transforms[i] = s.transforms[k];
    r.warped_points[i] = s.warped_points[k];
    r.warped_normals[i] = s.warped_normals[k];
    r.correspondence[i] = s.correspondence[k];
  }
  // The part's counts, energies and times with the whole model's per-point results.
  s.parameters = std::move(r.parameters);
  s.transforms = std::move(r.transforms);
  s.warped_points = std::move(r.warped_points);
  s.warped_normals = std::move(r.warped_normals);
  s.correspondence = std::move(r.correspondence);
  r = std::move(s);
  *active_count = m;
  return true;
}

}  // namespace cmx
