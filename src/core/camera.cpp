#include "core/camera.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "core/fs.h"
#include "core/image_io.h"
#include "core/json_read.h"

namespace cmx {

void Camera::Check() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("camera: " + what); };
  if (width <= 0 || height <= 0)
    fail("width and height must be > 0 (got " + std::to_string(width) + "x" + std::to_string(height) + ")");
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy))
    fail("fx and fy must be positive focal lengths (got " + std::to_string(fx) + ", " + std::to_string(fy) + ")");
  if (!(cx >= 0 && cx <= width - 1) || !(cy >= 0 && cy <= height - 1))
    fail("principal point (" + std::to_string(cx) + ", " + std::to_string(cy) + ") must lie inside the " +
         std::to_string(width) + "x" + std::to_string(height) + " image");
  if (!(depth_scale > 0) || !std::isfinite(depth_scale))
    fail("depth_scale must be > 0 (got " + std::to_string(depth_scale) + ")");
}

Camera ReadCameraJson(const std::string& path) {
  const Json j = ReadJsonFile(path);
  Camera c;
  auto malformed = [&](const std::string& what) { return std::runtime_error(path + ": malformed camera: " + what); };
  if (!j.is_object()) throw malformed("expected a JSON object");
  for (const char* key : {"width", "height", "fx", "fy", "cx", "cy"})
    if (!j.contains(key)) throw malformed(std::string("missing field \"") + key + "\"");
  // Range-checked (get<int>() would read 4294967456 as 160); no image beyond the reader's cap
  // can be read anyway. The error names the file and the field.
  c.width = static_cast<int>(JsonInteger(j.at("width"), 1, kMaxImageSide, path, "width"));
  c.height = static_cast<int>(JsonInteger(j.at("height"), 1, kMaxImageSide, path, "height"));
  try {
    auto number = [&](const char* key) {
      if (!j.at(key).is_number()) throw std::invalid_argument(std::string("field \"") + key + "\" must be a number");
      return j.at(key).get<double>();
    };
    c.fx = number("fx");
    c.fy = number("fy");
    c.cx = number("cx");
    c.cy = number("cy");
    if (j.contains("depth_scale")) c.depth_scale = number("depth_scale");
    c.Check();
  } catch (const std::exception& e) {
    throw malformed(e.what());
  }
  return c;
}

void WriteCameraJson(const std::string& path, const Camera& c) {
  Json j;
  j["width"] = c.width;
  j["height"] = c.height;
  j["fx"] = c.fx;
  j["fy"] = c.fy;
  j["cx"] = c.cx;
  j["cy"] = c.cy;
  j["depth_scale"] = c.depth_scale;
  WriteJsonFile(path, j);
}

}  // namespace cmx
