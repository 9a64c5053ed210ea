#pragma once
// Embree 3 ray caster of a SceneModel: one Embree scene per rigid part, instanced into a top-level
// scene whose instance transforms are the part poses of a frame, so a hit's instance id is the
// part. One primary ray per pixel centre, rows in parallel (OpenMP), no randomness: the images
// are a pure function of the frame. Embree stays inside raycaster.cpp.
#include <memory>

#include "core/image.h"
#include "synth/scene.h"

namespace cmx::synth {

struct FrameRender {
  DepthImage depth;         ///< noise-free z depth [m], 0 = nothing hit
  LabelImage labels;        ///< part id, 0 = nothing hit
  ColorImage color;         ///< Lambert-shaded albedo, 8-bit RGB
  DepthImage cos_incidence; ///< |cos| of the angle between the ray and the surface normal (0 = no hit)
};

class RayCaster {
 public:
  explicit RayCaster(const SceneModel& model);  ///< builds the per-part BVHs (model must outlive this)
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  /// Renders frame `frame` (poses from the model) with `threads` OpenMP threads.
  FrameRender Render(int frame, int threads) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cmx::synth
