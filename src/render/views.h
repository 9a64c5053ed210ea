#pragma once
// Where the figures look from: robust bounds of the model, the view cameras of render.views /
// render.look_at framed around it, and the point size that closes the gaps between samples.
#include <Eigen/Core>
#include <vector>

#include "core/camera.h"
#include "core/point_cloud.h"
#include "render/figures.h"
#include "render/renderer.h"

namespace cmx {

/// Robust bounds (1st..99th percentile per axis) of a model: centre, box corners, half diagonal.
struct Framing {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> corners;
  double radius = 1;
};
Framing FrameModel(const PointCloud& model);

/// One camera per render.views (yaw, pitch) pair, far enough for the framed box to fit with
/// render.margin, or per render.look_at (eye, target) sextuple; the sensor's fov unless fov_deg.
std::vector<ViewCamera> MakeViews(const RenderOptions& o, const Framing& fr, const Camera& sensor);

/// Sampling density of a back-projected model in the sensor image and in metres.
struct Density {
  double pixel_spacing = 1;       ///< in the sensor image [px]
  double metric_spacing = 0.005;  ///< at the model's median depth [m]
};
Density ModelDensity(const PointCloud& model, const Camera& cam);

/// Point size that closes the gaps between neighbours seen from the view (at the model centre) [px].
float AutoPointSize(const Density& d, const Framing& fr, const ViewCamera& v);

}  // namespace cmx
