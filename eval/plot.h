#pragma once
// Small plots for reports (line plots with shaded intervals, heat maps), drawn with OpenCV
// inside plot.cpp and returned as plain images (write them with cmx::WriteColorPng).
#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/image.h"

namespace cmx {

struct PlotSeries {
  std::string name;
  std::vector<double> x, y;  ///< non-finite y = gap
  std::array<uint8_t, 3> rgb = {31, 119, 180};
};

/// A dashed horizontal line with its legend entry (e.g. a threshold).
struct PlotLine {
  double y = 0;
  std::string label;
  std::array<uint8_t, 3> rgb = {200, 40, 40};
};

struct PlotPanel {
  std::string title, x_label, y_label;
  std::vector<PlotSeries> series;
  std::vector<std::pair<double, double>> shaded_x;  ///< x intervals drawn as grey bands (e.g. the true contact)
  std::vector<std::pair<double, double>> marked_x;  ///< x intervals drawn as a bar under the axis (e.g. detections)
  std::vector<PlotLine> h_lines;
  bool y_from_zero = true;                          ///< include 0 in the y range
  std::pair<double, double> x_range = {0, 0};       ///< fixed x range when non-empty (e.g. the whole sequence), else the data's
};

/// Panels stacked vertically, each `panel_height` pixels high.
ColorImage RenderLinePlot(const std::vector<PlotPanel>& panels, int width = 900, int panel_height = 320);

struct HeatMap {
  std::string title, x_label, y_label;
  std::vector<std::string> x_ticks, y_ticks;  ///< column / row labels
  std::vector<std::vector<double>> values;    ///< [row][column], non-finite = no data
  bool higher_is_better = false;              ///< colours: good = green, bad = red
};
ColorImage RenderHeatMap(const HeatMap& map, int cell_width = 110, int cell_height = 60);

}  // namespace cmx
