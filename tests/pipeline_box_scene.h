#pragma once
// A tiny ray-cast scene for pipeline tests (no dependency on the synth module): axis-aligned
// boxes in the camera frame, each moving by a translation per frame. Renders an RGBD sequence
// (TUM layout) and gives the exact trajectories of any model (points of frame 0 assigned to the
// box they lie on), so the stages after tracking can be checked end to end.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/point_cloud.h"
#include "core/sequence.h"
#include "core/trajectories.h"

namespace cmx::test {

struct Box {
  Eigen::Vector3f lo, hi;  ///< at frame 0, camera frame [m]
  Eigen::Vector3f rgb;     ///< in [0, 1]
  std::function<Eigen::Vector3f(int)> offset = [](int) { return Eigen::Vector3f::Zero(); };  ///< translation at frame t
};

struct BoxScene {
  Camera camera;
  int frames = 24;
  double fps = 30;
  std::vector<Box> boxes;

  /// Nearest hit along the ray through pixel (u, v) at frame t: depth (0 = none) and box index.
  std::pair<float, int> Cast(int t, float u, float v) const {
    const Eigen::Vector3f d((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0f);
    float best = std::numeric_limits<float>::infinity();
    int hit = -1;
    for (size_t b = 0; b < boxes.size(); ++b) {
      const Eigen::Vector3f lo = boxes[b].lo + boxes[b].offset(t), hi = boxes[b].hi + boxes[b].offset(t);
      float t0 = 0, t1 = std::numeric_limits<float>::infinity();
      bool ok = true;
      for (int a = 0; a < 3 && ok; ++a) {
        const float inv = 1.0f / d[a];
        float n = lo[a] * inv, f = hi[a] * inv;
        if (n > f) std::swap(n, f);
        t0 = std::max(t0, n);
        t1 = std::min(t1, f);
        ok = t0 <= t1;
      }
      if (ok && t0 > 0 && t0 < best) {
        best = t0;
        hit = static_cast<int>(b);
      }
    }
    return {hit < 0 ? 0.f : best, hit};  // d has z = 1: the ray parameter is the depth
  }

  void Write(const std::string& folder) const {
    RgbdSequenceWriter w(folder, camera);
    for (int t = 0; t < frames; ++t) {
      RgbdFrame f;
      f.index = t;
      f.timestamp = 1.0 + t / fps;
      f.depth = DepthImage(camera.width, camera.height, 0.f);
      f.color = ColorImage(camera.width, camera.height, 0);
      for (int v = 0; v < camera.height; ++v)
        for (int u = 0; u < camera.width; ++u) {
          const auto [z, b] = Cast(t, static_cast<float>(u), static_cast<float>(v));
          if (b < 0) continue;
          *f.depth.at(u, v) = z;
          // A little shading texture so colours are not flat.
          const float shade = 0.9f + 0.1f * static_cast<float>(((u / 4 + v / 4) % 2));
          for (int c = 0; c < 3; ++c)
            f.color.at(u, v)[c] = static_cast<uint8_t>(std::lround(std::clamp(boxes[b].rgb[c] * shade, 0.f, 1.f) * 255));
        }
      w.Write(f);
    }
    w.Finish();
  }

  /// Box a frame-0 point lies on (its pixel's ray hit), -1 if none.
  int BoxOf(const Eigen::Vector2i& px) const { return Cast(0, static_cast<float>(px.x()), static_cast<float>(px.y())).second; }

  /// Exact trajectories of the model's points (each follows the box at its frame-0 pixel).
  PointTrajectories Trajectories(const PointCloud& model, int first, int last) const {
    PointTrajectories tr(last - first + 1, static_cast<int>(model.size()));
    for (size_t i = 0; i < model.size(); ++i) {
      const int b = BoxOf(model.pixels[i]);
      for (int t = first; t <= last; ++t) {
        Eigen::Vector3f p = model.points[i];
        if (b >= 0) p += boxes[b].offset(t) - boxes[b].offset(first);
        tr.at(t - first, static_cast<int>(i)) = p;
      }
    }
    return tr;
  }
};

/// A cabinet with a drawer front pulled out by a thin arm: the arm approaches (frames 0..10),
/// touches the drawer front at frame 10, pulls it 0.15 m towards the camera (10..18), lets go
/// and withdraws (18..). Boxes: 0 wall, 1 cabinet, 2 drawer, 3 arm.
/// The drawer scene's arm at frame t: a smooth 10-frame reach to the drawer front, `pull_z` with
/// the drawer, then withdrawn towards the camera by `withdraw` per frame after frame `release`.
inline Eigen::Vector3f ArmOffset(int t, float pull_z, int release, float withdraw) {
  const float reach = std::clamp(t / 10.0f, 0.f, 1.f);
  const float s2 = reach * reach * (3 - 2 * reach);  // smooth approach
  Eigen::Vector3f o(-0.3f * s2, 0, 0.114f * s2 + pull_z);
  if (t > release) o.z() -= withdraw * (t - release);
  return o;
}

inline BoxScene DrawerScene() {
  BoxScene s;
  s.camera.width = 320;
  s.camera.height = 240;
  s.camera.fx = s.camera.fy = 262.5;
  s.camera.cx = 159.5;
  s.camera.cy = 119.5;
  s.camera.depth_scale = 5000;
  s.frames = 24;
  auto pull = [](int t) { return -0.15f * std::clamp((t - 10) / 8.0f, 0.f, 1.f); };
  s.boxes.push_back({{-2, -2, 1.8f}, {2, 2, 1.9f}, {0.55f, 0.6f, 0.65f}});              // wall
  s.boxes.push_back({{-0.35f, -0.15f, 1.25f}, {0.35f, 0.4f, 1.8f}, {0.45f, 0.3f, 0.2f}});  // cabinet
  Box drawer{{-0.2f, -0.1f, 1.22f}, {0.2f, 0.05f, 1.25f}, {0.15f, 0.25f, 0.7f}};
  drawer.offset = [pull](int t) { return Eigen::Vector3f(0, 0, pull(t)); };
  s.boxes.push_back(drawer);
  // The arm: 6 mm thick, its front face visible; back face touches the drawer at frame 10.
  Box arm{{0.32f, -0.03f, 1.10f}, {0.75f, 0.0f, 1.106f}, {0.88f, 0.67f, 0.55f}};
  arm.offset = [pull](int t) { return ArmOffset(t, pull(t), 18, 0.02f); };
  s.boxes.push_back(arm);
  return s;
}

}  // namespace cmx::test
