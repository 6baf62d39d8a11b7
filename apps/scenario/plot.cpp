#include "plot.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace pivot::scenario {
namespace {

// A "nice" tick step for a range: 1, 2 or 5 × 10^k.
double tickStep(double range, int target_ticks) {
  const double raw = range / std::max(1, target_ticks);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10.0 * p;
}

std::string format(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", std::abs(v) < 1e-12 ? 0.0 : v);
  return buf;
}

}  // namespace

cv::Mat plot(const std::vector<Series>& series, const PlotSpec& spec) {
  cv::Mat img(spec.size, CV_8UC3, cv::Scalar::all(255));
  const int left = 70, right = 20, top = 34, bottom = 46;
  const cv::Rect area(left, top, spec.size.width - left - right, spec.size.height - top - bottom);

  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const Series& s : series) {
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.y[i]);
      y1 = std::max(y1, s.y[i]);
    }
  }
  if (!std::isfinite(x0)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (x1 - x0 < 1e-12) x1 = x0 + 1;
  if (y1 - y0 < 1e-12) y0 -= 0.5, y1 += 0.5;
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad;
  y1 += pad;
  if (spec.equal_axes) {
    const double sx = (x1 - x0) / area.width, sy = (y1 - y0) / area.height, s = std::max(sx, sy);
    const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
    x0 = cx - 0.5 * s * area.width, x1 = cx + 0.5 * s * area.width;
    y0 = cy - 0.5 * s * area.height, y1 = cy + 0.5 * s * area.height;
  }
  const auto px = [&](double x, double y) {
    return cv::Point(area.x + static_cast<int>(std::lround((x - x0) / (x1 - x0) * area.width)),
                     area.y + area.height - static_cast<int>(std::lround((y - y0) / (y1 - y0) * area.height)));
  };

  const cv::Scalar grid(225, 225, 225), ink(40, 40, 40);
  const double xs = tickStep(x1 - x0, 8), ys = tickStep(y1 - y0, 5);
  for (double x = std::ceil(x0 / xs) * xs; x <= x1; x += xs) {
    cv::line(img, px(x, y0), px(x, y1), grid, 1);
    cv::putText(img, format(x), px(x, y0) + cv::Point(-10, 18), cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1, cv::LINE_AA);
  }
  for (double y = std::ceil(y0 / ys) * ys; y <= y1; y += ys) {
    cv::line(img, px(x0, y), px(x1, y), grid, 1);
    cv::putText(img, format(y), cv::Point(8, px(x0, y).y + 4), cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1, cv::LINE_AA);
  }
  for (double m : spec.vertical_markers) {
    for (int yy = area.y; yy < area.y + area.height; yy += 8) {
      const int xx = px(m, y0).x;
      cv::line(img, {xx, yy}, {xx, std::min(yy + 4, area.y + area.height)}, cv::Scalar(0, 0, 0), 1);
    }
  }
  cv::rectangle(img, area, ink, 1);
  for (const Series& s : series) {
    std::vector<cv::Point> points;
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (std::isfinite(s.x[i]) && std::isfinite(s.y[i])) points.push_back(px(s.x[i], s.y[i]));
    }
    if (points.size() >= 2) cv::polylines(img, points, false, s.colour, 2, cv::LINE_AA);
    else if (points.size() == 1) cv::circle(img, points[0], 4, s.colour, cv::FILLED, cv::LINE_AA);
  }
  cv::putText(img, spec.title, {left, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.55, ink, 1, cv::LINE_AA);
  cv::putText(img, spec.x_label, {area.x + area.width / 2 - 40, spec.size.height - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.45, ink, 1, cv::LINE_AA);
  cv::putText(img, spec.y_label, {left, top + 14}, cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1, cv::LINE_AA);
  int lx = area.x + area.width - 150, ly = area.y + 16;
  for (const Series& s : series) {
    if (s.label.empty()) continue;
    cv::line(img, {lx, ly - 4}, {lx + 20, ly - 4}, s.colour, 2, cv::LINE_AA);
    cv::putText(img, s.label, {lx + 26, ly}, cv::FONT_HERSHEY_SIMPLEX, 0.42, ink, 1, cv::LINE_AA);
    ly += 16;
  }
  return img;
}

}  // namespace pivot::scenario
