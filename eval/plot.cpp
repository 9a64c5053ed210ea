#include "eval/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgproc.hpp>

namespace cmx {
namespace {

// The Mat holds RGB (not OpenCV's usual BGR): colours below are given as (r, g, b).
cv::Scalar Rgb(int r, int g, int b) { return cv::Scalar(r, g, b); }
cv::Scalar Rgb(const std::array<uint8_t, 3>& c) { return cv::Scalar(c[0], c[1], c[2]); }

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

void Text(cv::Mat& img, const std::string& s, cv::Point p, double scale = 0.45, cv::Scalar color = Rgb(30, 30, 30), int align = 0) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, scale, 1, &base);
  if (align == 1) p.x -= sz.width / 2;   // centred
  if (align == 2) p.x -= sz.width;       // right-aligned
  cv::putText(img, s, p, kFont, scale, color, 1, cv::LINE_AA);
}

std::string Num(double v) {
  char buf[32];
  const double a = std::abs(v);
  if (a != 0 && (a >= 1e5 || a < 1e-3))
    std::snprintf(buf, sizeof(buf), "%.1e", v);
  else
    std::snprintf(buf, sizeof(buf), "%.4g", v);
  return buf;
}

// About n "nice" tick values (1, 2, 5 x 10^k steps) covering [lo, hi].
std::vector<double> NiceTicks(double lo, double hi, int n = 5) {
  if (!(hi > lo)) hi = lo + 1;
  const double raw = (hi - lo) / n;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (raw <= m * mag) {
      step = m * mag;
      break;
    }
  std::vector<double> t;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  return t;
}

ColorImage ToImage(const cv::Mat& m) {
  ColorImage img(m.cols, m.rows);
  for (int v = 0; v < m.rows; ++v) std::copy(m.ptr<uint8_t>(v), m.ptr<uint8_t>(v) + 3 * m.cols, img.at(0, v));
  return img;
}

void DrawPanel(cv::Mat& img, const PlotPanel& p, cv::Rect area) {
  const int left = 84, right = 150, top = 28, bottom = 44;
  const cv::Rect plot(area.x + left, area.y + top, area.width - left - right, area.height - top - bottom);
  Text(img, p.title, {area.x + left, area.y + 18}, 0.5);

  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const PlotSeries& s : p.series)
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i])) continue;
      x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]);
      if (!std::isfinite(s.y[i])) continue;
      y0 = std::min(y0, s.y[i]), y1 = std::max(y1, s.y[i]);
    }
  for (const auto& iv : p.shaded_x) x0 = std::min(x0, iv.first), x1 = std::max(x1, iv.second);
  for (const auto& iv : p.marked_x) x0 = std::min(x0, iv.first), x1 = std::max(x1, iv.second);
  for (const PlotLine& h : p.h_lines) y0 = std::min(y0, h.y), y1 = std::max(y1, h.y);
  if (p.x_range.second > p.x_range.first) x0 = p.x_range.first, x1 = p.x_range.second;
  if (!std::isfinite(x0)) x0 = 0, x1 = 1;
  if (!std::isfinite(y0)) y0 = 0, y1 = 1;
  if (p.y_from_zero) y0 = std::min(y0, 0.0), y1 = std::max(y1, 0.0);
  if (x1 <= x0) x1 = x0 + 1;
  if (y1 <= y0) y1 = y0 + 1;
  y1 += 0.05 * (y1 - y0);
  auto X = [&](double x) { return plot.x + static_cast<int>(std::lround((x - x0) / (x1 - x0) * plot.width)); };
  auto Y = [&](double y) { return plot.y + plot.height - static_cast<int>(std::lround((y - y0) / (y1 - y0) * plot.height)); };

  for (const auto& iv : p.shaded_x)
    cv::rectangle(img, cv::Point(X(iv.first), plot.y), cv::Point(X(iv.second), plot.y + plot.height), Rgb(225, 225, 225), cv::FILLED);
  for (double t : NiceTicks(y0, y1)) {
    cv::line(img, {plot.x, Y(t)}, {plot.x + plot.width, Y(t)}, Rgb(238, 238, 238), 1);
    Text(img, Num(t), {plot.x - 6, Y(t) + 4}, 0.4, Rgb(60, 60, 60), 2);
  }
  for (double t : NiceTicks(x0, x1, 8)) {
    cv::line(img, {X(t), plot.y + plot.height}, {X(t), plot.y + plot.height + 4}, Rgb(60, 60, 60), 1);
    Text(img, Num(t), {X(t), plot.y + plot.height + 18}, 0.4, Rgb(60, 60, 60), 1);
  }
  for (const PlotLine& h : p.h_lines)
    for (int x = plot.x; x < plot.x + plot.width; x += 12) cv::line(img, {x, Y(h.y)}, {std::min(x + 6, plot.x + plot.width), Y(h.y)}, Rgb(h.rgb), 1);
  for (const auto& iv : p.marked_x)
    cv::rectangle(img, cv::Point(X(iv.first), plot.y + plot.height - 6), cv::Point(X(iv.second), plot.y + plot.height - 1), Rgb(255, 127, 14), cv::FILLED);
  cv::rectangle(img, plot, Rgb(60, 60, 60), 1);

  int legend_y = plot.y + 12;
  for (const PlotSeries& s : p.series) {
    bool have_prev = false;
    cv::Point prev;
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) {
        have_prev = false;
        continue;
      }
      const cv::Point q(X(s.x[i]), Y(s.y[i]));
      if (have_prev) cv::line(img, prev, q, Rgb(s.rgb), 2, cv::LINE_AA);
      else cv::circle(img, q, 2, Rgb(s.rgb), cv::FILLED);
      prev = q;
      have_prev = true;
    }
    cv::line(img, {plot.x + plot.width + 10, legend_y - 4}, {plot.x + plot.width + 30, legend_y - 4}, Rgb(s.rgb), 2);
    Text(img, s.name, {plot.x + plot.width + 35, legend_y}, 0.4);
    legend_y += 18;
  }
  if (!p.shaded_x.empty()) {
    cv::rectangle(img, cv::Rect(plot.x + plot.width + 10, legend_y - 10, 20, 10), Rgb(225, 225, 225), cv::FILLED);
    Text(img, "true interval", {plot.x + plot.width + 35, legend_y}, 0.4);
    legend_y += 18;
  }
  if (!p.marked_x.empty()) {
    cv::rectangle(img, cv::Rect(plot.x + plot.width + 10, legend_y - 8, 20, 5), Rgb(255, 127, 14), cv::FILLED);
    Text(img, "detected", {plot.x + plot.width + 35, legend_y}, 0.4);
    legend_y += 18;
  }
  for (const PlotLine& h : p.h_lines) {
    for (int x = plot.x + plot.width + 10; x < plot.x + plot.width + 30; x += 8) cv::line(img, {x, legend_y - 4}, {x + 4, legend_y - 4}, Rgb(h.rgb), 1);
    Text(img, h.label.empty() ? "threshold" : h.label, {plot.x + plot.width + 35, legend_y}, 0.4);
    legend_y += 18;
  }
  Text(img, p.x_label, {plot.x + plot.width / 2, area.y + area.height - 6}, 0.45, Rgb(30, 30, 30), 1);
  // Vertical y label: draw horizontally into a small image and rotate it.
  if (!p.y_label.empty()) {
    int base = 0;
    const cv::Size sz = cv::getTextSize(p.y_label, kFont, 0.45, 1, &base);
    cv::Mat lab(sz.height + base + 4, sz.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(lab, p.y_label, {2, sz.height + 2}, kFont, 0.45, Rgb(30, 30, 30), 1, cv::LINE_AA);
    cv::Mat rot;
    cv::rotate(lab, rot, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int x = area.x + 4, y = plot.y + std::max(0, (plot.height - rot.rows) / 2);
    if (x + rot.cols <= img.cols && y + rot.rows <= img.rows) rot.copyTo(img(cv::Rect(x, y, rot.cols, rot.rows)));
  }
}

}  // namespace

ColorImage RenderLinePlot(const std::vector<PlotPanel>& panels, int width, int panel_height) {
  const int n = std::max<int>(1, static_cast<int>(panels.size()));
  cv::Mat img(n * panel_height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  for (size_t i = 0; i < panels.size(); ++i) DrawPanel(img, panels[i], cv::Rect(0, static_cast<int>(i) * panel_height, width, panel_height));
  return ToImage(img);
}

// Heat-map colour of s in [0, 1]: 0 = best (green) .. 1 = worst (red), through yellow.
cv::Scalar Goodness(double s) {
  const int red = static_cast<int>(std::lround(s < 0.5 ? 80 + 2 * s * 175 : 255));
  const int green = static_cast<int>(std::lround(s < 0.5 ? 190 : 190 - (s - 0.5) * 2 * 120));
  return Rgb(red, green, 90);
}

ColorImage RenderHeatMap(const HeatMap& map, int cell_width, int cell_height) {
  const int rows = static_cast<int>(map.values.size());
  int cols = 0;
  for (const auto& r : map.values) cols = std::max(cols, static_cast<int>(r.size()));
  int left = 40;
  for (const std::string& t : map.y_ticks) left = std::max(left, cv::getTextSize(t, kFont, 0.42, 1, nullptr).width + 20);
  const int top = 50, bottom = 50, bar = 110;  // bar: the colour bar and its labels at the right
  int base = 0;
  const int title_width = cv::getTextSize(map.title, kFont, 0.5, 1, &base).width;
  const int width = std::max(left + std::max(1, cols) * cell_width + bar, title_width + 30);
  cv::Mat img(top + bottom + std::max(1, rows) * cell_height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  Text(img, map.title, {15, 22}, 0.5);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& r : map.values)
    for (double v : r)
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  double best = map.higher_is_better ? hi : lo;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < static_cast<int>(map.values[static_cast<size_t>(r)].size()); ++c) {
      const double v = map.values[static_cast<size_t>(r)][static_cast<size_t>(c)];
      const cv::Rect cell(left + c * cell_width, top + r * cell_height, cell_width, cell_height);
      cv::Scalar col = Rgb(235, 235, 235);
      if (std::isfinite(v)) {
        double s = hi > lo ? (v - lo) / (hi - lo) : 0.0;
        if (map.higher_is_better) s = 1.0 - s;
        col = Goodness(s);
      }
      cv::rectangle(img, cell, col, cv::FILLED);
      cv::rectangle(img, cell, Rgb(255, 255, 255), 2);
      const std::string label = std::isfinite(v) ? Num(v) : "n/a";
      Text(img, label, {cell.x + cell.width / 2, cell.y + cell.height / 2 + 5}, 0.5, Rgb(20, 20, 20), 1);
      if (std::isfinite(v) && v == best) cv::rectangle(img, cell, Rgb(20, 20, 20), 2);
    }
  for (int c = 0; c < cols && c < static_cast<int>(map.x_ticks.size()); ++c)
    Text(img, map.x_ticks[static_cast<size_t>(c)], {left + c * cell_width + cell_width / 2, top + rows * cell_height + 18}, 0.42, Rgb(30, 30, 30), 1);
  for (int r = 0; r < rows && r < static_cast<int>(map.y_ticks.size()); ++r)
    Text(img, map.y_ticks[static_cast<size_t>(r)], {left - 8, top + r * cell_height + cell_height / 2 + 5}, 0.42, Rgb(30, 30, 30), 2);
  Text(img, map.x_label, {left + cols * cell_width / 2, top + rows * cell_height + 40}, 0.45, Rgb(30, 30, 30), 1);
  Text(img, map.y_label, {8, top - 10}, 0.45, Rgb(30, 30, 30));
  // Colour bar: best at the top, worst at the bottom, with the values they stand for.
  if (std::isfinite(lo)) {
    const int x0 = left + std::max(1, cols) * cell_width + 15, h = std::max(1, rows) * cell_height;
    for (int y = 0; y < h; ++y) cv::line(img, {x0, top + y}, {x0 + 16, top + y}, Goodness(h > 1 ? static_cast<double>(y) / (h - 1) : 0.0));
    cv::rectangle(img, cv::Rect(x0, top, 17, h), Rgb(120, 120, 120), 1);
    Text(img, Num(map.higher_is_better ? hi : lo) + " best", {x0 + 22, top + 10}, 0.4);
    Text(img, Num(map.higher_is_better ? lo : hi), {x0 + 22, top + h}, 0.4);
  }
  return ToImage(img);
}

}  // namespace cmx
