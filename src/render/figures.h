#pragma once
// `cmx render`: the paper's figures (Section 4.2) made from any run folder RUN/ and its
// sequence SEQ/, off-screen:
//   tracking_K.png      per interaction K: a frame before, during and after it; per frame the
//                       color image beside the tracked model from two viewpoints (actor green,
//                       background red, contact area blue, warp displacements to the next
//                       frame as white lines)
//   segmentation_K.png  background model without the actor | initial motion cluster (blue)
//                       with the contact area (yellow) | final object segment (blue)
//   pose_K.png          temporal accumulation of the color frames | object before with a
//                       coordinate frame (principal axes) at the contact point | trajectory as
//                       a series of frames | object after
//   overlay/NNNNNN.png  per tracked frame: the color image with the projected labels and the
//                       contact point; overlay.mp4 when ffmpeg is on PATH
//   figures.json        the files written, notes (what was skipped and why), the effective
//                       parameters and timings
// The view frame of every rendering is the sensor's camera frame (x right, y down, z forward).
#include <string>
#include <vector>

#include "core/sequence.h"
#include "render/renderer.h"

namespace cmx {

/// Label colors of the figures (exact with render.depth_shading = 0, so tests can look for them).
inline constexpr Rgb8 kActorColor{40, 220, 40};        ///< actor points
inline constexpr Rgb8 kBackgroundColor{215, 40, 40};   ///< background points (tracking figure)
inline constexpr Rgb8 kContactAreaColor{40, 90, 255};  ///< contact area (tracking figure)
inline constexpr Rgb8 kSegmentColor{40, 90, 255};      ///< object cluster / segment
inline constexpr Rgb8 kContactColor{255, 215, 0};      ///< contact point / contact area (segmentation)
inline constexpr Rgb8 kDisplacementColor{255, 255, 255};  ///< warp displacement lines
inline constexpr Rgb8 kPanelBackground{24, 24, 24};    ///< empty space of a rendered panel
inline constexpr Rgb8 kGutterColor{255, 255, 255};     ///< space between panels

struct RenderOptions {
  int width = 480;                 ///< panel width [px] (every figure is a grid of panels)
  int height = 360;                ///< panel height [px]
  int gutter = 4;                  ///< space between panels [px]
  double point_size = 0.0;         ///< rendered point size [px]; 0 = from the model's density (no holes)
  double line_width = 1.0;         ///< displacement / axis line width [px]
  double depth_shading = 0.45;     ///< darken points with their depth in the view, 0 = flat label colors
  double fov_deg = 0.0;            ///< horizontal field of view of the views [deg]; 0 = the sensor's
  std::vector<double> views{0, 0, 40, 30};  ///< automatic views as (yaw, pitch) pairs around the model centre [deg]
  std::vector<double> look_at;     ///< explicit views: 6 numbers per view (eye xyz, target xyz, camera frame [m]); overrides views
  double margin = 1.08;            ///< automatic framing: extra room around the model bounds (>= 1)
  int segmentation_view = 0;       ///< view of the segmentation figure (index; clamped to the views given)
  int pose_view = 1;               ///< view of the pose figure (index; clamped to the views given)
  std::vector<int> frames;         ///< tracking figure frames (sequence indices); empty = before/during/after each interaction
  int gap = 5;                     ///< "before" / "after" frames: this many frames outside the interaction [frames]
  double contact_radius = 0.03;    ///< contact area: model points this close to the contact point [m]
  int displacement_stride = 3;     ///< draw the warp displacement of every n-th point
  double displacement_scale = 1.0; ///< length factor of the displacement lines
  double min_displacement = 0.0005;  ///< do not draw displacements shorter than [m]
  int trajectory_poses = 6;        ///< coordinate frames drawn along the trajectory
  int accumulation_frames = 0;     ///< color frames averaged in the pose figure; 0 = all of the interaction
  double axis_length = 0.0;        ///< coordinate frame axis length [m]; 0 = from the segment's extent
  std::string cluster_file = "object_{K}_cluster.npy";  ///< optional initial motion cluster, uint8 mask [points]; {K} = interaction
  bool overlay = true;             ///< write the per-frame overlay sequence
  int overlay_stride = 1;          ///< overlay every n-th tracked frame
  int overlay_point_size = 0;      ///< projected label splat size [px]; 0 = from the model's density
  double overlay_alpha = 0.5;      ///< label color opacity in the overlay
  bool video = true;               ///< encode overlay.mp4 when ffmpeg is on PATH

  template <class F>
  void ForEachField(F&& f) {
    f("width", width, "panel width [px]");
    f("height", height, "panel height [px]");
    f("gutter", gutter, "space between panels [px]");
    f("point_size", point_size, "rendered point size [px], 0 = from the model's density");
    f("line_width", line_width, "displacement and axis line width [px]");
    f("depth_shading", depth_shading, "darken points by their depth in the view (0 = flat colors, 1 = black at the back)");
    f("fov_deg", fov_deg, "horizontal field of view of the views [deg], 0 = the sensor's");
    f("views", views, "automatic views: yaw,pitch pairs around the model centre [deg]");
    f("look_at", look_at, "explicit views: eye x,y,z,target x,y,z per view (camera frame) [m]; overrides views");
    f("margin", margin, "automatic framing margin around the model bounds (>= 1)");
    f("segmentation_view", segmentation_view, "view index of the segmentation figure (clamped to the views given)");
    f("pose_view", pose_view, "view index of the pose figure (clamped to the views given)");
    f("frames", frames, "tracking figure frames (sequence indices); empty = before/during/after each interaction");
    f("gap", gap, "before/after frames lie this far outside the interaction [frames]");
    f("contact_radius", contact_radius, "contact area radius around the contact point [m]");
    f("displacement_stride", displacement_stride, "draw the displacement of every n-th point");
    f("displacement_scale", displacement_scale, "length factor of the displacement lines");
    f("min_displacement", min_displacement, "shortest displacement drawn [m]");
    f("trajectory_poses", trajectory_poses, "coordinate frames drawn along the trajectory");
    f("accumulation_frames", accumulation_frames, "color frames averaged in the pose figure, 0 = all");
    f("axis_length", axis_length, "coordinate frame axis length [m], 0 = from the segment's extent");
    f("cluster_file", cluster_file, "optional initial cluster mask in RUN/ ({K} = interaction number)");
    f("overlay", overlay, "write the per-frame overlay PNG sequence");
    f("overlay_stride", overlay_stride, "overlay every n-th tracked frame");
    f("overlay_point_size", overlay_point_size, "overlay label splat size [px], 0 = from the model's density");
    f("overlay_alpha", overlay_alpha, "overlay label opacity");
    f("video", video, "encode overlay.mp4 when ffmpeg is on PATH");
  }
  void Check() const;
};

struct RenderRunResult {
  std::vector<std::string> files;  ///< written, relative to the output folder
  std::vector<std::string> notes;  ///< what was skipped and why
  double seconds = 0;              ///< wall time
};

/// Renders every figure of RUN/ (+ its sequence SEQ/) into out_dir (core/output_dir.h: checked
/// first, built in a staging folder, swapped in atomically; `force` replaces a non-cmx folder). Throws std::runtime_error naming the file on bad input: a missing or
/// malformed RUN/ file, a SEQ/ of another sequence (frame count / timestamps differ from
/// result.json), frames out of range.
RenderRunResult RenderRun(const std::string& run_dir, const std::string& seq_dir, const std::string& out_dir,
                          const RenderOptions& options = {}, const SequenceOpenOptions& sequence_options = {},
                          bool force = false);

}  // namespace cmx
