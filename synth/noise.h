#pragma once
// Sensor model "kinect" (Nguyen, Izadi, Lovell 2012, "Modeling Kinect sensor noise for improved
// 3D reconstruction and tracking"), applied to a noise-free render:
//   axial   sigma_z(z, theta) = 0.0012 + 0.0019 (z - 0.4)^2                          [m]
//           (+ 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2 beyond 60 degrees incidence)
//   lateral sigma_L(theta)    = 0.8 + 0.035 theta / (pi/2 - theta)                    [px]
//   disparity d = fx b / z quantized to 1/8 px (b = 0.075 m); range 0.4 .. 4 m;
//   missing returns at grazing incidence and next to depth edges.
// sigma_z is what Nguyen et al. measured on quantized data, so the Gaussian drawn before the
// disparity quantization has sigma_g^2 = sigma_z^2 - q^2 / 12 (q: the depth step of 1/8 px),
// which makes the output's spread match sigma_z. Every draw is a hash of (seed, frame, pixel),
// so the result is independent of the thread count.
#include <cstdint>

#include "core/camera.h"
#include "core/image.h"

namespace cmx::synth {

struct KinectNoiseModel {
  double baseline = 0.075;        ///< projector-camera baseline [m]
  double subpixel = 0.125;        ///< disparity quantization step [px]
  double min_range = 0.4;         ///< closer returns are missing [m]
  double max_range = 4.0;         ///< farther returns are missing [m]
  double grazing_start_deg = 72;  ///< from here on returns go missing with rising probability
  double grazing_end_deg = 82;    ///< beyond this no return
  double edge_jump = 0.04;        ///< depth jump to a 4-neighbour that makes an edge pixel [m]
  double edge_drop = 0.5;         ///< probability that an edge pixel has no return
  double color_sigma = 2.0;       ///< colour noise [8-bit levels]
};

/// Axial standard deviation [m] at depth z [m] and incidence angle theta [rad].
double KinectAxialSigma(double z, double theta);
/// Lateral standard deviation [px] at incidence angle theta [rad].
double KinectLateralSigma(double theta);

/// Noisy depth from the exact depth and the per-pixel |cos incidence|.
DepthImage ApplyKinectDepthNoise(const DepthImage& depth, const DepthImage& cos_incidence, const Camera& camera,
                                 uint64_t seed, int frame, int threads, const KinectNoiseModel& model = {});
/// Adds Gaussian colour noise (in place).
void ApplyColorNoise(ColorImage& color, uint64_t seed, int frame, int threads, double sigma);

}  // namespace cmx::synth
