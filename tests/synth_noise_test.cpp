// The kinect model's measured spread on a flat frontal wall matches Nguyen et al.'s sigma_z.
#include <gtest/gtest.h>

#include <cmath>

#include "synth/noise.h"

namespace cmx::synth {
namespace {

Camera Vga() { return Camera{}; }

struct Stats {
  double mean = 0, sigma = 0, valid_fraction = 0;
};

Stats Wall(double z, double cos_incidence, uint64_t seed = 5) {
  const Camera c = Vga();
  const DepthImage depth(c.width, c.height, static_cast<float>(z));
  const DepthImage cosi(c.width, c.height, static_cast<float>(cos_incidence));
  const DepthImage noisy = ApplyKinectDepthNoise(depth, cosi, c, seed, 0, 2);
  double s = 0, s2 = 0;
  long n = 0;
  for (float d : noisy.data)
    if (d > 0) {
      // As the PNG stores it (depth_scale 5000).
      const double q = std::round(d * c.depth_scale) / c.depth_scale - z;
      s += q;
      s2 += q * q;
      ++n;
    }
  Stats st;
  st.valid_fraction = static_cast<double>(n) / noisy.data.size();
  if (n > 1) {
    st.mean = s / n;
    st.sigma = std::sqrt(std::max(0.0, s2 / n - st.mean * st.mean));
  }
  return st;
}

TEST(KinectNoise, AxialSigmaOfAFlatWallMatchesTheModel) {
  for (double z : {1.0, 2.0}) {
    const Stats st = Wall(z, 1.0);
    const double model = KinectAxialSigma(z, 0.0);
    EXPECT_NEAR(st.sigma, model, 0.1 * model) << "z = " << z;
    EXPECT_LT(std::abs(st.mean), 0.5 * model) << "z = " << z;  // no bias beyond quantization
    EXPECT_GT(st.valid_fraction, 0.99) << "z = " << z;
  }
  EXPECT_NEAR(KinectAxialSigma(1.0, 0.0), 0.0012 + 0.0019 * 0.36, 1e-12);
  EXPECT_NEAR(KinectAxialSigma(2.0, 0.0), 0.0012 + 0.0019 * 2.56, 1e-12);
}

TEST(KinectNoise, DepthIsQuantizedInDisparity) {
  const Camera c = Vga();
  const DepthImage depth(64, 48, 2.0f), cosi(64, 48, 1.0f);
  const DepthImage noisy = ApplyKinectDepthNoise(depth, cosi, c, 1, 0, 1);
  const double fb = c.fx * 0.075;
  for (float d : noisy.data) {
    if (d <= 0) continue;
    const double steps = fb / d / 0.125;  // disparity in 1/8 px
    EXPECT_NEAR(steps, std::round(steps), 1e-3);
  }
}

TEST(KinectNoise, RangeLimitsAndGrazingAnglesLoseReturns) {
  EXPECT_EQ(Wall(0.3, 1.0).valid_fraction, 0.0);
  EXPECT_EQ(Wall(4.5, 1.0).valid_fraction, 0.0);
  EXPECT_EQ(Wall(1.5, std::cos(85.0 * M_PI / 180)).valid_fraction, 0.0);
  EXPECT_GT(Wall(1.5, std::cos(70.0 * M_PI / 180)).valid_fraction, 0.95);
  // Beyond 60 degrees the spread grows.
  EXPECT_GT(Wall(1.5, std::cos(75.0 * M_PI / 180)).sigma, 1.3 * Wall(1.5, 1.0).sigma);
}

TEST(KinectNoise, DepthEdgesLoseSomeReturns) {
  const Camera c = Vga();
  DepthImage depth(64, 48, 1.0f);
  const DepthImage cosi(64, 48, 1.0f);
  for (int v = 0; v < 48; ++v)
    for (int u = 32; u < 64; ++u) depth.at(u, v)[0] = 1.5f;
  const DepthImage noisy = ApplyKinectDepthNoise(depth, cosi, c, 3, 0, 2);
  int edge_missing = 0, far_missing = 0;
  for (int v = 0; v < 48; ++v) {
    edge_missing += noisy.at(31, v)[0] == 0;
    far_missing += noisy.at(10, v)[0] == 0;
  }
  EXPECT_GT(edge_missing, 8);
  EXPECT_EQ(far_missing, 0);
}

TEST(KinectNoise, SeededPerFrame) {
  const Camera c = Vga();
  const DepthImage depth(64, 48, 1.0f), cosi(64, 48, 1.0f);
  const DepthImage a = ApplyKinectDepthNoise(depth, cosi, c, 1, 0, 1);
  const DepthImage b = ApplyKinectDepthNoise(depth, cosi, c, 1, 0, 2);
  const DepthImage f1 = ApplyKinectDepthNoise(depth, cosi, c, 1, 1, 2);
  EXPECT_EQ(a.data, b.data);
  EXPECT_NE(a.data, f1.data);
}

}  // namespace
}  // namespace cmx::synth
