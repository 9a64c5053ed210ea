#pragma once
// The rigid motion of the whole view between two consecutive RGB-D frames (a moving camera),
// beyond the paper. A coarse optical flow of the whole image (OpenCV's DIS on downscaled grey
// images, both directions, kept where they agree) tells a static camera cheaply: most of the
// view stands still. Otherwise ORB matches lifted through both depth images and a RANSAC rigid
// fit give the motion. The tracker starts every point from it (docs/tracker.md, "Camera motion").
#include <Eigen/Geometry>
#include <memory>

#include "core/camera.h"
#include "core/image.h"

namespace cmx {

struct SceneMotionOptions {
  int downscale = 4;                ///< the still test's flow runs on images this many times smaller (>= 1)
  int sample_step = 2;              ///< every n-th pixel of the small images is a flow sample (>= 1)
  int features = 1000;              ///< ORB keypoints per image for the fit
  float match_radius_px = 160;      ///< ORB matches at most this far apart in the image [px]
  double scene_fraction = 0.5;      ///< the fit carries at least this fraction of the matches (0, 1]
  double min_motion = 0.005;        ///< ... and moves their median by at least this [m]
  double max_still_fraction = 0.1;  ///< more flow samples than this fraction standing still: no camera motion
  float still_px = 0.5f;            ///< a flow sample that moved less stands still [px of the small image]
  float max_px = 1.0f;              ///< forward-backward disagreement tolerated [px of the small image]
  double inlier_threshold = 0.02;   ///< RANSAC's on the matches (depth noise and keypoint position at 1-3 m) [m]
  double refit_threshold = 0.005;   ///< the final least-squares fit takes the matches within this [m]
  float max_depth_step = 0.03f;     ///< matches with a larger step (or a hole) in their 3x3 pixels are dropped [m]
};

struct SceneMotion {
  bool moved = false;  ///< the whole view moved rigidly (the camera, or all of the scene)
  Eigen::Isometry3d T_later_earlier = Eigen::Isometry3d::Identity();  ///< earlier's camera frame -> later's
  int samples = 0;  ///< flow samples (forward and backward agree)
  int still = 0;    ///< of them moved less than still_px
  int matches = 0;  ///< ORB matches lifted to 3D (0 when the view stood still)
  int inliers = 0;  ///< of them, the rigid fit's (0 when none was fitted)
};

/// Keeps its flow solvers between frames. Deterministic: OpenCV runs on one thread here and
/// RANSAC has a fixed seed.
class SceneMotionEstimator {
 public:
  SceneMotionEstimator(const Camera& camera, const SceneMotionOptions& options = {});
  ~SceneMotionEstimator();
  SceneMotionEstimator(const SceneMotionEstimator&) = delete;
  SceneMotionEstimator& operator=(const SceneMotionEstimator&) = delete;

  /// The motion from `earlier` to `later` (colour and depth of the camera's size; otherwise, or
  /// with too few samples, nothing moved). A static camera is decided before any fit: most of a
  /// scene in which something moves stands still.
  SceneMotion Estimate(const ColorImage& earlier_color, const DepthImage& earlier_depth, const ColorImage& later_color,
                       const DepthImage& later_depth);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cmx
