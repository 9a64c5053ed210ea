#include "core/backproject.h"

#include <omp.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <unordered_map>

#include "core/check.h"
#include "core/opencv_threads.h"
#include "core/point_kdtree.h"

namespace cmx {

void BackProjectOptions::Check() const {
  CheckRange("pixel_stride", pixel_stride, 1, 64);
  // The voxel keys hold 21 bits per axis: 0.1 mm voxels cover +-100 m.
  if (voxel_size != 0) CheckRange("voxel_size", voxel_size, 1e-4, 1.0);
  CheckNonNegative("min_depth", min_depth);
  if (!(max_depth > min_depth)) throw std::invalid_argument("max_depth must be > min_depth");
  CheckRange("max_depth", max_depth, 0.0, 100.0);
  CheckOneOf("normals", normals, {"image", "knn"});
  CheckRange("normal_radius_px", normal_radius_px, 1, 20);
  CheckPositiveUpTo("max_depth_jump", max_depth_jump, 10.0);
  CheckRange("knn", knn, 3, 200);
  CheckRange("depth_filter_radius", depth_filter_radius, 0.0, 1.0);
  CheckPositiveUpTo("depth_filter_sigma", depth_filter_sigma, 1.0);
  CheckRange("depth_filter_min_noise", depth_filter_min_noise, 0.0, 1.0);
}

int DepthFilterRadiusPx(const BackProjectOptions& options, const Camera& camera) {
  return static_cast<int>(std::min(10L, std::lround(camera.fx * options.depth_filter_radius)));
}

bool DepthFilterApplies(const DepthImage& depth, const BackProjectOptions& options, const Camera& camera) {
  return DepthFilterRadiusPx(options, camera) > 0 && !depth.empty() &&
         (options.depth_filter_min_noise == 0 || DepthNoise(depth) >= options.depth_filter_min_noise);
}

double DepthNoise(const DepthImage& depth) {
  const int W = depth.width, H = depth.height;
  std::vector<double> sum(static_cast<size_t>(std::max(H, 0)), 0.0);
  std::vector<long> count(sum.size(), 0);
#pragma omp parallel for schedule(static)
  for (int v = 0; v < H; ++v) {
    const float* row = depth.at(0, v);
    for (int u = 1; u + 1 < W; ++u) {
      const float a = row[u - 1], z = row[u], b = row[u + 1];
      if (!(a > 0 && z > 0 && b > 0)) continue;
      if (std::abs(a - z) > 0.02f * z || std::abs(b - z) > 0.02f * z) continue;
      sum[v] += std::abs(static_cast<double>(a) - 2.0 * z + b) / (static_cast<double>(z) * z);
      ++count[v];
    }
  }
  double total = 0;
  long n = 0;
  for (int v = 0; v < H; ++v) {  // row order: the same sum on any thread count
    total += sum[v];
    n += count[v];
  }
  return n > 0 ? total / static_cast<double>(n) : 0.0;
}

namespace {

// Normal from the depth neighbourhood: cross product of central differences along u and v,
// falling back to one-sided differences across depth discontinuities.
// Float back-projection with precomputed inverse focal lengths (the hot loop).
struct FastPinhole {
  float ifx, ify, cx, cy;
  explicit FastPinhole(const Camera& c)
      : ifx(static_cast<float>(1 / c.fx)), ify(static_cast<float>(1 / c.fy)), cx(static_cast<float>(c.cx)), cy(static_cast<float>(c.cy)) {}
  Eigen::Vector3f operator()(int u, int v, float z) const { return {(u - cx) * z * ifx, (v - cy) * z * ify, z}; }
};

bool ImageNormal(const DepthImage& depth, const FastPinhole& cam, int u, int v, int r, float max_jump, const Eigen::Vector3f& p,
                 Eigen::Vector3f* normal) {
  auto point_at = [&](int uu, int vv, Eigen::Vector3f* q) {
    if (uu < 0 || vv < 0 || uu >= depth.width || vv >= depth.height) return false;
    const float z = *depth.at(uu, vv);
    if (!(z > 0) || std::abs(z - p.z()) > max_jump) return false;
    *q = cam(uu, vv, z);
    return true;
  };
  auto tangent = [&](int du, int dv, Eigen::Vector3f* t) {
    Eigen::Vector3f a, b;
    const bool has_a = point_at(u + du, v + dv, &a), has_b = point_at(u - du, v - dv, &b);
    if (has_a && has_b) *t = a - b;
    else if (has_a) *t = a - p;
    else if (has_b) *t = p - b;
    else return false;
    return true;
  };
  Eigen::Vector3f tu, tv;
  if (!tangent(r, 0, &tu) || !tangent(0, r, &tv)) return false;
  Eigen::Vector3f n = tu.cross(tv);
  const float len = n.norm();
  if (!(len > 1e-12f)) return false;
  n /= len;
  if (n.dot(p) > 0) n = -n;
  *normal = n;
  return true;
}

void KnnNormals(PointCloud& cloud, int k) {
  const PointKdTree tree(cloud.points, 10);
  const int n = static_cast<int>(cloud.size());
  const int kk = std::min<int>(k, n);
  cloud.normals.assign(cloud.size(), Eigen::Vector3f::Zero());
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    std::vector<int> idx(kk);
    std::vector<float> d2(kk);
    const int found = tree.Knn(cloud.points[i], kk, idx.data(), d2.data());
    Eigen::Vector3f mean = Eigen::Vector3f::Zero();
    for (int j = 0; j < found; ++j) mean += cloud.points[idx[j]];
    mean /= static_cast<float>(found);
    Eigen::Matrix3f cov = Eigen::Matrix3f::Zero();
    for (int j = 0; j < found; ++j) {
      const Eigen::Vector3f d = cloud.points[idx[j]] - mean;
      cov += d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> eig(cov);
    Eigen::Vector3f nrm = eig.eigenvectors().col(0);
    if (nrm.dot(cloud.points[i]) > 0) nrm = -nrm;
    cloud.normals[i] = nrm;
  }
}

// Bilateral filter of a depth image (OpenCV's, circular window of `radius`, spatial sigma
// radius / 2). Missing pixels (0) differ from every depth by far more than sigma_z, so they
// neither contribute nor get a value. Per-pixel results do not depend on the thread count.
void BilateralFilter(const DepthImage& in, int radius, float sigma_z, DepthImage* out) {
  out->width = in.width;
  out->height = in.height;
  out->data.resize(in.data.size());
  const cv::Mat src(in.height, in.width, CV_32F, const_cast<float*>(in.data.data()));
  cv::Mat dst(in.height, in.width, CV_32F, out->data.data());
  const OpenCvThreads threads(omp_get_max_threads());
  cv::bilateralFilter(src, dst, 2 * radius + 1, sigma_z, 0.5 * radius);
  for (size_t k = 0; k < in.data.size(); ++k)
    if (!(in.data[k] > 0)) out->data[k] = 0.f;
}

// Keeps, per voxel, the point nearest to the voxel's centroid, so every kept point is still a
// real measurement with its own source pixel.
PointCloud VoxelDownsample(const PointCloud& cloud, double voxel) {
  struct Cell {
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    int count = 0;
    int best = -1;
    float best_d2 = 0;
  };
  std::unordered_map<uint64_t, int> cell_of_key;
  std::vector<Cell> cells;
  std::vector<int> cell_index(cloud.size());
  const float inv = static_cast<float>(1.0 / voxel);
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud.points[i];
    const auto key = [&](float x) { return static_cast<uint64_t>(static_cast<int64_t>(std::floor(x * inv)) + (1 << 20)) & 0x1FFFFF; };
    const uint64_t k = key(p.x()) | (key(p.y()) << 21) | (key(p.z()) << 42);
    auto [it, inserted] = cell_of_key.emplace(k, static_cast<int>(cells.size()));
    if (inserted) cells.emplace_back();
    Cell& c = cells[it->second];
    c.sum += p;
    ++c.count;
    cell_index[i] = it->second;
  }
  for (size_t i = 0; i < cloud.size(); ++i) {
    Cell& c = cells[cell_index[i]];
    const float d2 = (cloud.points[i] - c.sum / static_cast<float>(c.count)).squaredNorm();
    if (c.best < 0 || d2 < c.best_d2) {
      c.best = static_cast<int>(i);
      c.best_d2 = d2;
    }
  }
  std::vector<int> keep;
  keep.reserve(cells.size());
  for (const Cell& c : cells) keep.push_back(c.best);
  std::sort(keep.begin(), keep.end());  // scan order, independent of hashing
  return cloud.Select(keep);
}

}  // namespace

void BackProjectFrameInto(const RgbdFrame& frame, const Camera& camera, const BackProjectOptions& options, PointCloud* out) {
  options.Check();
  const DepthImage& raw = frame.depth;
  if (raw.width != camera.width || raw.height != camera.height)
    throw std::invalid_argument("back-projection: depth image " + std::to_string(raw.width) + "x" +
                                std::to_string(raw.height) + " does not match the camera");
  const bool has_color = !frame.color.empty();
  if (has_color && (frame.color.width != raw.width || frame.color.height != raw.height))
    throw std::invalid_argument("back-projection: color and depth images differ in size");
  thread_local DepthImage filtered;
  const bool filter = DepthFilterApplies(raw, options, camera);
  if (filter) BilateralFilter(raw, DepthFilterRadiusPx(options, camera), static_cast<float>(options.depth_filter_sigma), &filtered);
  const DepthImage& depth = filter ? filtered : raw;

  const int stride = options.pixel_stride;
  const int rows = (depth.height + stride - 1) / stride;
  const bool image_normals = options.normals == "image";
  const float max_jump = static_cast<float>(options.max_depth_jump);
  // Two passes (count per row, then write at the row's offset) keep the output in scan order
  // for any thread count and write straight into the output arrays: allocation, not arithmetic,
  // is what costs here.
  const FastPinhole pinhole(camera);
  const float min_depth = static_cast<float>(options.min_depth), max_depth = static_cast<float>(options.max_depth);
  auto valid_point = [&](int u, int v, Eigen::Vector3f* p, Eigen::Vector3f* n) {
    const float z = *depth.at(u, v);
    if (!(z >= min_depth && z <= max_depth)) return false;
    *p = pinhole(u, v, z);
    *n = Eigen::Vector3f::Zero();
    return !image_normals || ImageNormal(depth, pinhole, u, v, options.normal_radius_px, max_jump, *p, n);
  };
  // Pass 1 computes validity and normals per pixel into a reused scratch buffer; pass 2 writes
  // straight into the output at each row's offset.
  const int cols = (depth.width + stride - 1) / stride;
  thread_local std::vector<Eigen::Vector3f> scratch_normals;
  thread_local std::vector<uint8_t> scratch_valid;
  scratch_normals.resize(static_cast<size_t>(rows) * cols);
  scratch_valid.resize(static_cast<size_t>(rows) * cols);
  std::vector<size_t> row_start(rows + 1, 0);
  Eigen::Vector3f* normals = scratch_normals.data();
  uint8_t* valid = scratch_valid.data();
#pragma omp parallel for schedule(static)
  for (int r = 0; r < rows; ++r) {
    size_t count = 0;
    Eigen::Vector3f p;
    for (int c = 0; c < cols; ++c) {
      const size_t idx = static_cast<size_t>(r) * cols + c;
      valid[idx] = valid_point(c * stride, r * stride, &p, &normals[idx]);
      count += valid[idx];
    }
    row_start[r + 1] = count;
  }
  for (int r = 0; r < rows; ++r) row_start[r + 1] += row_start[r];
  const size_t total = row_start[rows];
  PointCloud& cloud = *out;
  cloud.points.resize(total);
  cloud.normals.resize(total);
  cloud.colors.resize(total);
  cloud.pixels.resize(total);
#pragma omp parallel for schedule(static)
  for (int r = 0; r < rows; ++r) {
    const int v = r * stride;
    size_t k = row_start[r];
    for (int c = 0; c < cols; ++c) {
      const size_t idx = static_cast<size_t>(r) * cols + c;
      if (!valid[idx]) continue;
      const int u = c * stride;
      cloud.points[k] = pinhole(u, v, *depth.at(u, v));
      cloud.normals[k] = normals[idx];
      if (has_color) {
        const uint8_t* rgb = frame.color.at(u, v);
        cloud.colors[k] = Eigen::Vector3f(rgb[0] / 255.f, rgb[1] / 255.f, rgb[2] / 255.f);
      } else {
        cloud.colors[k] = Eigen::Vector3f(0.5f, 0.5f, 0.5f);
      }
      cloud.pixels[k] = Eigen::Vector2i(u, v);
      ++k;
    }
  }
  if (!image_normals && cloud.size() >= 3) KnnNormals(cloud, options.knn);
  if (options.voxel_size > 0 && !cloud.empty()) cloud = VoxelDownsample(cloud, options.voxel_size);
}

PointCloud BackProjectFrame(const RgbdFrame& frame, const Camera& camera, const BackProjectOptions& options) {
  PointCloud cloud;
  BackProjectFrameInto(frame, camera, options, &cloud);
  return cloud;
}

}  // namespace cmx
