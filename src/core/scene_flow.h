#pragma once
// Scene-flow files (`.sflow`, the layout of the DeepDeform benchmark's scene flow): a header of
// three uint32 (width, height, channels = 3), then float32 [channels][height][width]: each
// pixel's 3D displacement from its frame to the next, camera frame [m]; -inf where it has none.
// Written by cmx synth (SEQ/groundtruth/scene_flow/), read by eval (docs/formats.md).
#include <Eigen/Core>
#include <string>
#include <vector>

namespace cmx {

struct SceneFlow {
  int width = 0, height = 0;
  std::vector<float> data;  ///< [3][height][width]
  void Resize(int w, int h);  ///< every pixel invalid
  bool Valid(int u, int v) const;
  Eigen::Vector3f At(int u, int v) const;
  void Set(int u, int v, const Eigen::Vector3f& flow);
};

/// Writes `flow` via a temporary file + rename; throws naming the file on a failed write.
void WriteSceneFlow(const std::string& path, const SceneFlow& flow);
/// Reads a file written as above; throws std::runtime_error naming the file on a bad header
/// (channels other than 3, a size outside 1..16384) or a size that does not match it.
SceneFlow ReadSceneFlow(const std::string& path);

}  // namespace cmx
