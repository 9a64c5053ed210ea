// Tracking on captured recordings of a static scene seen by a moving camera: the tracked model
// must follow the camera's motion as an independent method estimates it (OpenCV's RGB-D
// odometry: photometric and point-to-plane ICP terms, coarse to fine) by default (the tracker's
// camera start: a coarse flow and RANSAC) and with the flow pairs; the paper's mode for scale.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/rgbd.hpp>

#include "core/sequence.h"
#include "pipeline.h"
#include "support/real_data.h"
#include "tests/registration_test_scene.h"

namespace cmx {
namespace {

// Camera motion from frame `a` to frame `b` (points of a's camera frame into b's) by OpenCV's
// RGB-D odometry.
Eigen::Isometry3d Odometry(const RgbdSequenceReader& seq, int a, int b) {
  auto grey = [](const RgbdFrame& f) {
    const cv::Mat rgb(f.color.height, f.color.width, CV_8UC3, const_cast<uint8_t*>(f.color.data.data()));
    cv::Mat g;
    cv::cvtColor(rgb, g, cv::COLOR_RGB2GRAY);
    return g;
  };
  auto depth = [](const RgbdFrame& f) {
    return cv::Mat(f.depth.height, f.depth.width, CV_32F, const_cast<float*>(f.depth.data.data())).clone();
  };
  const RgbdFrame fa = seq.ReadFrame(a), fb = seq.ReadFrame(b);
  const Camera& c = seq.camera();
  const cv::Mat K = (cv::Mat_<float>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  cv::Ptr<cv::rgbd::RgbdICPOdometry> odometry = cv::rgbd::RgbdICPOdometry::create(K);
  cv::Mat Rt;
  const cv::Mat da = depth(fa), db = depth(fb);
  const cv::Mat ma = da > 0.f, mb = db > 0.f;
  EXPECT_TRUE(odometry->compute(grey(fa), da, ma, grey(fb), db, mb, Rt));
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) T.linear()(r, k) = Rt.at<double>(r, k);
    T.translation()[r] = Rt.at<double>(r, 3);
  }
  return T;
}

struct Case {
  const char* folder;
  double max_median_mm;  // issue 28's target for the tracked static scene
};

class StaticSceneMovingCamera : public ::testing::TestWithParam<Case> {};

TEST_P(StaticSceneMovingCamera, TrackingFollowsTheCameraMotion) {
  CMX_REQUIRE_REAL_DATA();
  const Case c = GetParam();
  SequenceInputOptions input;
  if (std::string(c.folder) == "tum_fr2_desk_pair") input.intrinsics = {520.9, 521.0, 325.1, 249.7};
  const RgbdSequenceReader seq(std::string(CMX_SHARED_DATA) + "/real/" + c.folder, input.ToOpenOptions());
  const int last = seq.size() - 1;
  const Eigen::Isometry3d T = Odometry(seq, 0, last);
  const double angle = Eigen::AngleAxisd(T.linear()).angle() * 180 / M_PI;
  std::printf("%s: odometry 0 -> %d moves the camera %.1f mm, %.2f deg\n", c.folder, last,
              1e3 * T.inverse().translation().norm(), angle);
  // 0: the paper's search from the last state; 1: the default (the scene's rigid motion by a
  // coarse flow starts every point); 2: with the flow pairs.
  const char* mode[3] = {"paper's search", "camera start", "flow pairs"};
  double median[3];
  for (int m = 0; m < 3; ++m) {
    PipelineOptions options;
    if (m == 0) options.tracker.flow_scene_fraction = 0;
    options.tracker.flow_pairs = m == 2;
    const PipelineResult r = RunTracking(FrameStore(seq, options.frames, 0), options);
    std::vector<double> error, still;
    for (size_t i = 0; i < r.model.size(); ++i) {
      const Eigen::Vector3d p = r.model.points[i].cast<double>();
      const Eigen::Vector3d q = r.trajectories.at(r.trajectories.frames - 1, static_cast<int>(i)).cast<double>();
      error.push_back(1e3 * (q - T * p).norm());
      still.push_back(1e3 * (T * p - p).norm());
    }
    median[m] = testscene::Median(error);
    std::printf("  %s: tracked static scene %.1f mm (median) from the odometry's motion (not moving: %.1f mm)\n",
                mode[m], median[m], testscene::Median(still));
  }
  EXPECT_LT(median[1], c.max_median_mm);
  EXPECT_LT(median[2], c.max_median_mm);
  EXPECT_LE(median[1], median[0]);
}

INSTANTIATE_TEST_SUITE_P(Recordings, StaticSceneMovingCamera,
                         ::testing::Values(Case{"tum_fr2_desk_pair", 15.0}, Case{"pcl_grabber_static", 5.0}),
                         [](const auto& info) { return std::string(info.param.folder); });

}  // namespace
}  // namespace cmx
