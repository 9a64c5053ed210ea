#pragma once
// The targets of the standard table (docs/eval.md "Targets"): per true interaction, detected,
// onset and offset within a few frames, segment IoU, median rotation and translation error;
// per run, no false interaction. Noise-free runs meet the tight set, sensor-noise runs the loose one.
#include <string>

#include "core/options.h"

namespace cmx {

struct TargetLimits {
  int frames = 1;          ///< |onset error| and |offset error| at most [frames]
  double iou = 0.95;       ///< segmentation IoU at least
  double rotation = 1.0;   ///< median rotation error below [deg]
  double translation = 5;  ///< median translation error below [mm]
};
/// The limits for a run's noise model: "none" the tight set (1 frame, 0.95, 1 deg, 5 mm), any
/// other the loose one (2 frames, 0.90, 2 deg, 10 mm).
TargetLimits TargetLimitsFor(const std::string& noise);

/// The targets in a sentence (for the reports).
std::string TargetsText();

/// Which targets one run meets, over all its true interactions (each must meet each).
struct TargetCheck {
  bool detected = false;  ///< every true interaction detected (and there is one)
  bool no_false = false;  ///< no false interaction
  bool timing = false;    ///< onset and offset within the frame limit
  bool iou = false, rotation = false, translation = false;
  bool all() const { return detected && no_false && timing && iou && rotation && translation; }
};
/// From a RUN/metrics.json; a value that is missing fails its target.
TargetCheck CheckTargets(const Json& metrics, const TargetLimits& limits);

}  // namespace cmx
