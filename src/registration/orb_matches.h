#pragma once
// ORB feature matches between two grey images (include only in .cpp files: it pulls in OpenCV's
// core): the flow's seeds (image_flow.cpp) and the camera motion's correspondences
// (scene_motion.cpp).
#include <opencv2/core.hpp>
#include <vector>

namespace cmx {

/// Up to `features` ORB keypoints per image; pairs (p[k] in a, q[k] in b) of mutual nearest
/// descriptors (Hamming, at most 50 of 256 bits apart) among keypoints at most `radius` pixels
/// apart. Nothing when either image has no keypoint. Deterministic.
void OrbMatches(const cv::Mat& a, const cv::Mat& b, int features, float radius, std::vector<cv::Point2f>* p,
                std::vector<cv::Point2f>* q);

}  // namespace cmx
