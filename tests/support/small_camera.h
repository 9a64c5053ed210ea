#pragma once
// The 32x24 camera of the small hand-made sequences in the core tests.
#include "core/camera.h"

namespace cmx::testing {

inline Camera SmallCamera() {
  Camera c;
  c.width = 32;
  c.height = 24;
  c.fx = c.fy = 30;
  c.cx = 15.5;
  c.cy = 11.5;
  return c;
}

}  // namespace cmx::testing
