#include "eval/targets.h"

#include <cmath>
#include <cstdlib>

#include "eval/json_path.h"

namespace cmx {

TargetLimits TargetLimitsFor(const std::string& noise) {
  if (noise == "none") return {};
  return {2, 0.90, 2.0, 10.0};
}

std::string TargetsText() {
  return "Targets per run: every true interaction found and none false; noise-free, onset and offset within 1 frame, "
         "segment IoU >= 0.95, median rotation error < 1 deg, median translation error < 5 mm; with sensor noise, 2 frames, "
         "0.90, 2 deg, 10 mm (docs/eval.md).";
}

TargetCheck CheckTargets(const Json& m, const TargetLimits& l) {
  TargetCheck c;
  const Json& ints = At(m, {"interactions"});
  const Json& fals = At(m, {"false_interactions"});
  c.no_false = fals.is_number() && fals.get<double>() == 0;
  if (!ints.is_array() || ints.empty()) return c;
  c.detected = c.timing = c.iou = c.rotation = c.translation = true;
  auto number = [](const Json& v, double* out) {
    if (!v.is_number()) return false;
    *out = v.get<double>();
    return std::isfinite(*out);
  };
  for (const Json& it : ints) {
    if (!it.value("detected", false)) {
      c.detected = c.timing = c.iou = c.rotation = c.translation = false;
      return c;
    }
    double on = 0, off = 0, iou = 0, rot = 0, tra = 0;
    c.timing &= number(At(it, {"onset_error_frames"}), &on) && number(At(it, {"offset_error_frames"}), &off) &&
                std::abs(on) <= l.frames && std::abs(off) <= l.frames;
    c.iou &= number(At(it, {"segmentation_iou"}), &iou) && iou >= l.iou;
    c.rotation &= number(At(it, {"rotation_error_deg", "median"}), &rot) && rot < l.rotation;
    c.translation &= number(At(it, {"translation_error_mm", "median"}), &tra) && tra < l.translation;
  }
  return c;
}

}  // namespace cmx
