#pragma once
// Image-space correspondences for the tracker (beyond the paper): dense optical flow between two
// consecutive colour frames (OpenCV's DIS seeded by ORB matches, both directions, kept where they
// agree) lifted to 3D through both depth images. They pair each model point with the frame point
// its pixel moved to, whatever the distance: a hand that moves farther in one frame than the
// ICP's gate (docs/tracker.md).
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/point_cloud.h"

namespace cmx {

class FrameGrid;

/// Dense flow from one colour image to another of the same size.
class ImageFlow {
 public:
  ImageFlow();
  ~ImageFlow();
  ImageFlow(const ImageFlow&) = delete;
  ImageFlow& operator=(const ImageFlow&) = delete;

  /// Forward (from -> to) and backward flow. Throws std::invalid_argument when the sizes differ
  /// or an image is empty.
  void Compute(const ColorImage& from, const ColorImage& to);
  /// Where pixel (u, v) of `from` (continuous, pixel centres at integers) lands in `to`: false
  /// outside either image or where the backward flow from there does not come back to within
  /// max_px of (u, v) (an occluded or ambiguous pixel).
  bool Map(const Eigen::Vector2f& uv, float max_px, Eigen::Vector2f* out) const;
  /// Texture of `from` at pixel (u, v): the square root of the smaller eigenvalue of the grey
  /// gradients' structure tensor over the 7x7 window about it [grey levels per pixel]. Low where
  /// there is no texture and along stripes: there, flow is interpolated, not measured.
  float Texture(const Eigen::Vector2f& uv) const;
  /// The grey-level noise of `from` (its standard deviation, robustly: Immerkaer's 3x3 noise
  /// operator, the median of its magnitude over every second pixel) [grey levels]; 0 before
  /// Compute.
  float Noise() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct FlowPairOptions {
  float max_px = 1.0f;            ///< forward-backward disagreement tolerated [px]
  float visibility_margin = 0.02f;  ///< a model point is seen in the earlier frame when its depth is within this [m]
  float max_motion = 0.15f;       ///< targets farther from their point are dropped [m]
  float max_normal_angle_deg = 60;        ///< between the state's and the frame point's normals
  float max_chromaticity_difference = 1;  ///< Euclidean, rgb / (r + g + b); >= 1.8 = off
  float min_texture = 1.0f;       ///< only pixels of at least this Texture() [grey levels / px]
  /// ... and of at least this times the image's Noise(): a sensor's noise gives weak texture a
  /// flow that passes the backward check yet follows the noise; 0 = min_texture alone.
  float texture_noise_ratio = 0.f;
  /// Pixels within edge_radius of a depth step larger than this (or of missing depth), in
  /// either frame, get no target: flow there smears the occluder's motion onto what it covers [m].
  float max_depth_step = 0.03f;
  int edge_radius = 4;  ///< [px]
};

/// Where a model point went by the flow: a point of the later frame.
struct FlowTarget {
  int frame_point = -1;       ///< the later frame's point at the target's pixel (-1 = no target)
  Eigen::Vector3f position;   ///< the target itself (sub-pixel, depth interpolated) [m]
};

/// Flow targets of the model in its state at the earlier frame: each state point that the
/// earlier depth image shows (within visibility_margin at its pixel), with enough texture there
/// and away from depth steps, goes to the point of the later frame at the sub-pixel position its
/// flow leads to (away from depth steps too; the later depth interpolated bilinearly), when the
/// frame's point at that pixel (by `grid`, built on `frame` with its pixels) has a compatible
/// normal and colour and the motion is at most max_motion. Returns the target count;
/// *consistent (if given): points whose flow passed the texture and forward-backward tests.
int FlowTargets(const ImageFlow& flow, const PointCloud& state, const Camera& camera, const DepthImage& earlier_depth,
                const DepthImage& later_depth, const FrameGrid& grid, const PointCloud& frame,
                const FlowPairOptions& options, std::vector<FlowTarget>* targets, int* consistent = nullptr);

/// The targets at least min_distance from their point's start (its position when the
/// registration starts) join *frame as points of their own (with their frame point's normal,
/// colour and pixel; in point order) and pair with it: pairs[i] = its index, else -1. Returns
/// the pair count.
int AppendFlowPairs(const std::vector<FlowTarget>& targets, const std::vector<Eigen::Vector3f>& start,
                    float min_distance, PointCloud* frame, std::vector<int>* pairs);

}  // namespace cmx
