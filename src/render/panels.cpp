#include "render/panels.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "render/figures.h"

namespace cmx {

Rgb8 ToRgb8(const Eigen::Vector3f& c) {
  auto q = [](float x) { return static_cast<uint8_t>(std::lround(255.0f * std::clamp(x, 0.0f, 1.0f))); };
  return {q(c.x()), q(c.y()), q(c.z())};
}

// Muted version of a point's own color: the context around highlighted points.
Rgb8 Dim(const Rgb8& c) {
  const double gray = (c[0] + c[1] + c[2]) / 3.0;
  Rgb8 out;
  for (int k = 0; k < 3; ++k) out[k] = static_cast<uint8_t>(std::lround(0.25 * c[k] + 0.45 * gray + 30));
  return out;
}

ColorImage Filled(int w, int h, Rgb8 c) {
  ColorImage img(w, h);
  for (size_t i = 0; i < img.data.size(); i += 3) img.data[i] = c[0], img.data[i + 1] = c[1], img.data[i + 2] = c[2];
  return img;
}

// Box-filtered resize into a w x h panel, aspect kept (letterboxed on `bg`).
ColorImage FitInto(const ColorImage& src, int w, int h, Rgb8 bg) {
  ColorImage out = Filled(w, h, bg);
  if (src.empty()) return out;
  const double s = std::min(static_cast<double>(w) / src.width, static_cast<double>(h) / src.height);
  const int ow = std::max(1, static_cast<int>(std::lround(src.width * s))), oh = std::max(1, static_cast<int>(std::lround(src.height * s)));
  const int x0 = (w - ow) / 2, y0 = (h - oh) / 2;
  for (int y = 0; y < oh; ++y) {
    const int sy0 = static_cast<int>(std::floor(y / s)), sy1 = std::max(sy0 + 1, std::min(src.height, static_cast<int>(std::floor((y + 1) / s))));
    for (int x = 0; x < ow; ++x) {
      const int sx0 = static_cast<int>(std::floor(x / s)), sx1 = std::max(sx0 + 1, std::min(src.width, static_cast<int>(std::floor((x + 1) / s))));
      unsigned sum[3] = {0, 0, 0}, count = 0;
      for (int sy = sy0; sy < sy1 && sy < src.height; ++sy)
        for (int sx = sx0; sx < sx1 && sx < src.width; ++sx) {
          const uint8_t* p = src.at(sx, sy);
          sum[0] += p[0], sum[1] += p[1], sum[2] += p[2], ++count;
        }
      uint8_t* d = out.at(x0 + x, y0 + y);
      for (int k = 0; k < 3; ++k) d[k] = static_cast<uint8_t>(count ? (sum[k] + count / 2) / count : 0);
    }
  }
  return out;
}

// Panels (all w x h) in a grid, row by row.
ColorImage Compose(const std::vector<ColorImage>& panels, int cols, int w, int h, int gutter) {
  const int rows = static_cast<int>((panels.size() + cols - 1) / cols);
  ColorImage fig = Filled(cols * w + (cols - 1) * gutter, rows * h + (rows - 1) * gutter, kGutterColor);
  for (size_t i = 0; i < panels.size(); ++i) {
    const int x0 = static_cast<int>(i % cols) * (w + gutter), y0 = static_cast<int>(i / cols) * (h + gutter);
    for (int y = 0; y < h; ++y) std::copy(panels[i].at(0, y), panels[i].at(0, y) + 3 * w, fig.at(x0, y0 + y));
  }
  return fig;
}

void PutPixel(ColorImage& img, int u, int v, Rgb8 c) {
  if (u < 0 || v < 0 || u >= img.width || v >= img.height) return;
  uint8_t* p = img.at(u, v);
  p[0] = c[0], p[1] = c[1], p[2] = c[2];
}

// Contact marker: a ring (radius 7 px, 2 px thick) and a cross centred on (u, v). Symmetric,
// so its pixels' centroid is the contact point's pixel.
void DrawContactMarker(ColorImage& img, double u, double v) {
  const int cu = static_cast<int>(std::lround(u)), cv = static_cast<int>(std::lround(v));
  for (int dy = -8; dy <= 8; ++dy)
    for (int dx = -8; dx <= 8; ++dx) {
      const double r = std::sqrt(double(dx * dx + dy * dy));
      const bool ring = r >= 6.0 && r <= 8.0;
      const bool cross = (dx == 0 || dy == 0) && r <= 3.0;
      if (ring || cross) PutPixel(img, cu + dx, cv + dy, kContactColor);
    }
}

namespace {

// An OpenCV view of the image's own pixels (RGB, 8 bit): drawing on it draws on the image.
cv::Mat View(ColorImage& img) { return cv::Mat(img.height, img.width, CV_8UC3, img.data.data()); }

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

}  // namespace

void Caption(ColorImage& panel, const std::string& text) {
  if (text.empty() || panel.width < 8 || panel.height < 24) return;
  cv::Mat m = View(panel);
  const double scale = std::clamp(panel.height / 480.0, 0.35, 0.6);
  int base = 0;
  const cv::Size sz = cv::getTextSize(text, kFont, scale, 1, &base);
  const cv::Rect band(0, 0, std::min(panel.width, sz.width + 12), std::min(panel.height, sz.height + base + 8));
  cv::Mat roi = m(band);
  roi = roi * 0.35;  // darken what is under the band
  cv::putText(m, text, {6, sz.height + 4}, kFont, scale, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

ColorImage WithLegend(const ColorImage& figure, const std::vector<std::pair<Rgb8, std::string>>& entries) {
  ColorImage out(figure.width, figure.height + kLegendHeight);
  std::copy(figure.data.begin(), figure.data.end(), out.data.begin());
  cv::Mat m = View(out);
  m(cv::Rect(0, figure.height, figure.width, kLegendHeight)).setTo(cv::Scalar(kPanelBackground[0], kPanelBackground[1], kPanelBackground[2]));
  int x = 8;
  const int y = figure.height + kLegendHeight / 2;
  for (const auto& [c, label] : entries) {
    if (x + 14 >= figure.width) break;
    cv::rectangle(m, cv::Rect(x, y - 6, 12, 12), cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
    int base = 0;
    const cv::Size sz = cv::getTextSize(label, kFont, 0.42, 1, &base);
    cv::putText(m, label, {x + 18, y + sz.height / 2}, kFont, 0.42, cv::Scalar(230, 230, 230), 1, cv::LINE_AA);
    x += 18 + sz.width + 22;
  }
  return out;
}

}  // namespace cmx
