#include "synth/noise.h"

#include <algorithm>
#include <cmath>

#include "synth/random.h"

namespace cmx::synth {
namespace {
constexpr double kHalfPi = 1.5707963267948966;
enum Stream : uint64_t { kLateralU = 1, kAxial = 3, kGrazing, kEdge, kColor };
}  // namespace

double KinectAxialSigma(double z, double theta) {
  double s = 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4);
  const double th = std::min(theta, 1.55);
  if (th > 60.0 * kHalfPi / 90.0) s += 0.0001 / std::sqrt(z) * th * th / ((kHalfPi - th) * (kHalfPi - th));
  return s;
}

double KinectLateralSigma(double theta) {
  const double th = std::min(theta, 1.55);
  return 0.8 + 0.035 * th / (kHalfPi - th);
}

DepthImage ApplyKinectDepthNoise(const DepthImage& depth, const DepthImage& cos_incidence, const Camera& camera,
                                 uint64_t seed, int frame, int threads, const KinectNoiseModel& model) {
  const int W = depth.width, H = depth.height;
  DepthImage out(W, H, 0.f);
  const double fb = camera.fx * model.baseline;
  const double graz0 = model.grazing_start_deg * kHalfPi / 90, graz1 = model.grazing_end_deg * kHalfPi / 90;
#pragma omp parallel for schedule(static) num_threads(std::max(1, threads))
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const uint64_t pix = static_cast<uint64_t>(v) * W + u;
      auto key = [&](uint64_t stream) { return HashKey(seed, static_cast<uint64_t>(frame), pix, stream); };
      const float c0 = cos_incidence.at(u, v)[0];
      if (depth.at(u, v)[0] <= 0) continue;
      // Lateral noise: the return comes from a neighbouring point of the surface.
      const double sl = KinectLateralSigma(std::acos(std::clamp(static_cast<double>(c0), 0.0, 1.0)));
      // One Box-Muller pair gives both lateral offsets.
      const uint64_t kl = key(kLateralU);
      const double r = std::sqrt(-2.0 * std::log(1.0 - static_cast<double>(kl >> 40) * (1.0 / 16777216.0)));
      const double phi = 6.283185307179586 * static_cast<double>((kl >> 8) & 0xffffffull) * (1.0 / 16777216.0);
      const int su = std::clamp(static_cast<int>(std::lround(u + sl * r * std::cos(phi))), 0, W - 1);
      const int sv = std::clamp(static_cast<int>(std::lround(v + sl * r * std::sin(phi))), 0, H - 1);
      const double z = depth.at(su, sv)[0];
      if (z <= 0 || z < model.min_range || z > model.max_range) continue;
      const double theta = std::acos(std::clamp(static_cast<double>(cos_incidence.at(su, sv)[0]), 0.0, 1.0));
      if (theta >= graz1) continue;
      if (theta > graz0 && Uniform01(key(kGrazing)) < (theta - graz0) / (graz1 - graz0)) continue;
      // Depth edges (and the border of the hit region) lose returns.
      bool edge = false;
      const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
      for (int n = 0; n < 4 && !edge; ++n) {
        const int nu = su + du[n], nv = sv + dv[n];
        if (nu < 0 || nv < 0 || nu >= W || nv >= H) continue;
        const double zn = depth.at(nu, nv)[0];
        edge = zn <= 0 || std::abs(zn - z) > model.edge_jump;
      }
      if (edge && Uniform01(key(kEdge)) < model.edge_drop) continue;
      // Axial noise, then disparity quantization.
      const double sz = KinectAxialSigma(z, theta);
      const double q = z * z / fb * model.subpixel;  // depth step of one disparity step
      const double sg = std::sqrt(std::max(0.0, sz * sz - q * q / 12));
      const double zn = std::max(0.05, z + sg * Gaussian(key(kAxial)));
      const double disparity = std::round(fb / zn / model.subpixel) * model.subpixel;
      if (disparity <= 0) continue;
      const double zq = fb / disparity;
      if (zq < model.min_range || zq > model.max_range) continue;
      out.at(u, v)[0] = static_cast<float>(zq);
    }
  }
  return out;
}

void ApplyColorNoise(ColorImage& color, uint64_t seed, int frame, int threads, double sigma) {
  const int W = color.width, H = color.height;
  // Small colour noise needs no Gaussian tails: a triangular distribution (sum of two uniforms,
  // variance 1/6 on [-1, 1]) scaled to sigma, six 10-bit uniforms from one hash per pixel.
  const float scale = static_cast<float>(sigma * std::sqrt(6.0));
#pragma omp parallel for schedule(static) num_threads(std::max(1, threads))
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const uint64_t key = HashKey(seed, static_cast<uint64_t>(frame), static_cast<uint64_t>(v) * W + u, kColor);
      for (int c = 0; c < 3; ++c) {
        const float a = static_cast<float>((key >> (20 * c)) & 1023) * (1.f / 1024.f);
        const float b = static_cast<float>((key >> (20 * c + 10)) & 1023) * (1.f / 1024.f);
        const float x = color.at(u, v)[c] + scale * (a + b - 1.f + 1.f / 1024.f);
        color.at(u, v)[c] = static_cast<uint8_t>(std::clamp(std::lround(x), 0l, 255l));
      }
    }
}

}  // namespace cmx::synth
