#pragma once
// 2D drawing of the figures' panels: colours, filled and letterboxed panels, grids of panels,
// captions and legends, the contact marker.
#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

#include "core/image.h"
#include "render/renderer.h"

namespace cmx {

/// A colour in [0, 1] as 8-bit RGB.
Rgb8 ToRgb8(const Eigen::Vector3f& c);
/// Muted version of a point's own colour: the context around highlighted points.
Rgb8 Dim(const Rgb8& c);
/// A w x h image of one colour.
ColorImage Filled(int w, int h, Rgb8 c);
/// Box-filtered resize into a w x h panel, aspect kept (letterboxed on `bg`).
ColorImage FitInto(const ColorImage& src, int w, int h, Rgb8 bg);
/// Panels (all w x h) in a grid of `cols` columns, row by row, `gutter` pixels apart.
ColorImage Compose(const std::vector<ColorImage>& panels, int cols, int w, int h, int gutter);
/// Writes `text` into the panel's top-left corner on a dark band (the panel's title).
void Caption(ColorImage& panel, const std::string& text);
/// Height of the band WithLegend adds [px].
inline constexpr int kLegendHeight = 26;
/// The figure with a band of kLegendHeight below it: a colour swatch and a label per entry.
ColorImage WithLegend(const ColorImage& figure, const std::vector<std::pair<Rgb8, std::string>>& entries);
/// Sets one pixel; outside the image: nothing.
void PutPixel(ColorImage& img, int u, int v, Rgb8 c);
/// Contact marker: a ring (radius 7 px, 2 px thick) and a cross centred on (u, v). Symmetric,
/// so its pixels' centroid is the contact point's pixel.
void DrawContactMarker(ColorImage& img, double u, double v);

}  // namespace cmx
