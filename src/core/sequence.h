#pragma once
// RGBD sequences in the TUM RGB-D layout (docs/formats.md §2):
//   rgb/*.png (8-bit RGB), depth/*.png (16-bit, metres = value / depth_scale, 0 = missing),
//   rgb.txt, depth.txt, associations.txt ("t_rgb rgb/x.png t_depth depth/x.png"), camera.json.
// Frames are read lazily, one at a time: a long video never sits whole in memory.
#include <optional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/output_dir.h"

namespace cmx {

struct RgbdFrame {
  int index = 0;
  double timestamp = 0;  ///< seconds (the depth image's timestamp)
  DepthImage depth;      ///< metres, 0 = missing
  ColorImage color;
};

struct SequenceOpenOptions {
  /// Intrinsics to use when the folder has no camera.json (a captured TUM sequence).
  /// Unset: the TUM defaults 525/525/319.5/239.5, depth scale 5000.
  std::optional<Camera> camera_override;
  /// Use camera_override even when camera.json exists.
  bool force_camera_override = false;
  /// camera_override's intrinsics were given by the user (else they are the TUM defaults, and
  /// the reader warns when it uses them).
  bool intrinsics_given = false;
};

/// Where the intrinsics come from (stage "input"): camera.json when present, otherwise these
/// values (a captured TUM sequence), otherwise the TUM defaults.
struct SequenceInputOptions {
  std::vector<double> intrinsics;  ///< fx,fy,cx,cy [px]; empty = camera.json or TUM defaults
  double depth_scale = 5000;       ///< depth PNG units per metre when there is no camera.json
  bool override_camera_json = false;  ///< use `intrinsics` even when camera.json exists

  template <class F>
  void ForEachField(F&& f) {
    f("intrinsics", intrinsics, "fx,fy,cx,cy [px] for sequences without camera.json (empty: TUM 525,525,319.5,239.5)");
    f("depth_scale", depth_scale, "depth units per metre for sequences without camera.json");
    f("override_camera_json", override_camera_json, "use input.intrinsics even when camera.json exists");
  }
  void Check() const;
  SequenceOpenOptions ToOpenOptions() const;
};

class RgbdSequenceReader {
 public:
  /// Opens and validates the folder's lists and camera (not the images: those are checked when
  /// read). Throws std::runtime_error naming the file and the problem.
  explicit RgbdSequenceReader(const std::string& folder, const SequenceOpenOptions& options = {});

  int size() const { return static_cast<int>(entries_.size()); }
  const Camera& camera() const { return camera_; }
  bool has_camera_json() const { return has_camera_json_; }
  const std::string& folder() const { return folder_; }
  double timestamp(int i) const { return entries_.at(i).depth_time; }
  std::string rgb_path(int i) const { return folder_ + "/" + entries_.at(i).rgb_file; }
  std::string depth_path(int i) const { return folder_ + "/" + entries_.at(i).depth_file; }

  /// Reads frame i; throws naming the file on a missing/corrupt image, wrong format or size.
  RgbdFrame ReadFrame(int i) const;
  /// Only frame i's depth [m] (no colour decoded); the same checks.
  DepthImage ReadDepth(int i) const;

 private:
  struct Entry {
    double rgb_time = 0, depth_time = 0;
    std::string rgb_file, depth_file;
  };
  std::string folder_;
  Camera camera_;
  bool has_camera_json_ = false;
  std::vector<Entry> entries_;
};

/// Writes a sequence into a staging folder swapped into place in Finish() (core/output_dir.h:
/// `folder` is checked against `spec` first; an interrupted writer leaves the older folder).
class RgbdSequenceWriter {
 public:
  RgbdSequenceWriter(const std::string& folder, const Camera& camera, const OutputSpec& spec = {"sequence", {}, {}, false});
  RgbdSequenceWriter(const RgbdSequenceWriter&) = delete;
  RgbdSequenceWriter& operator=(const RgbdSequenceWriter&) = delete;

  /// Depth in metres is quantized with the camera's depth_scale (rounded, clamped to 16 bit).
  void Write(const RgbdFrame& frame);
  /// The temporary folder being written (to add extra files, e.g. ground truth, before Finish).
  const std::string& staging_folder() const { return out_.path(); }
  /// Writes rgb.txt, depth.txt, associations.txt, camera.json and swaps into place.
  void Finish();

 private:
  std::string folder_;
  Camera camera_;
  StagedOutputDir out_;
  std::vector<std::pair<double, std::string>> names_;  // timestamp, file stem
};

/// TUM file name of a timestamp ("%.6f"): frames are named by their timestamps.
std::string TumStamp(double seconds);

}  // namespace cmx
