#include <pivot/vision/fov_circle.hpp>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

namespace pivot::vision {
namespace {

/// numpy.gradient: central differences inside, one-sided at both ends.
void gradient(const std::vector<double>& f, std::vector<double>& g) {
  const std::size_t n = f.size();
  g.assign(n, 0.0);
  if (n < 2) return;
  g[0] = f[1] - f[0];
  g[n - 1] = f[n - 1] - f[n - 2];
  for (std::size_t i = 1; i + 1 < n; ++i) g[i] = 0.5 * (f[i + 1] - f[i - 1]);
}

struct Marginal {
  double center = 0.0;  ///< centre of mass
  double radius = 0.0;  ///< half the distance between the steepest rising and falling edges
  bool valid = false;
};

/// Reference §3.4 on one marginal (column or row means of the mask, 0..255).
Marginal analyseMarginal(const std::vector<double>& mean, double edge_threshold) {
  Marginal m;
  double total = 0.0, moment = 0.0;
  for (std::size_t i = 0; i < mean.size(); ++i) {
    total += mean[i];
    moment += static_cast<double>(i) * mean[i];
  }
  if (total <= 0.0) return m;
  m.center = moment / total;
  std::vector<double> searched;
  gradient(mean, searched);
  for (std::size_t i = 0; i < mean.size(); ++i) {
    if (mean[i] >= edge_threshold) searched[i] = 0.0;  // search the edge only where the mean is low
  }
  const auto max_it = std::max_element(searched.begin(), searched.end());
  const auto min_it = std::min_element(searched.begin(), searched.end());
  const auto i_rise = static_cast<std::size_t>(max_it - searched.begin());
  const auto i_fall = static_cast<std::size_t>(min_it - searched.begin());
  if (*max_it <= 0.0 || *min_it >= 0.0) {
    // No edge on one side (e.g. the circle touches both image borders): the other marginal decides.
    m.valid = true;
    m.radius = 0.0;
    return m;
  }
  m.radius = 0.5 * (static_cast<double>(i_fall) - static_cast<double>(i_rise));
  m.valid = true;
  return m;
}

double illuminationInside(const cv::Mat& mask, double cx, double cy, double r) {
  // reference §3.5: mean(mask[dist < r]) / max(mask); the mask is 0/255.
  long inside = 0, bright = 0;
  const int y0 = std::max(0, static_cast<int>(std::floor(cy - r)));
  const int y1 = std::min(mask.rows - 1, static_cast<int>(std::ceil(cy + r)));
  for (int y = y0; y <= y1; ++y) {
    const double dy = y - cy;
    const double h2 = r * r - dy * dy;
    if (h2 <= 0.0) continue;
    const double h = std::sqrt(h2);
    int x0 = static_cast<int>(std::ceil(cx - h));
    int x1 = static_cast<int>(std::floor(cx + h));
    if (cx - h == x0) ++x0;  // strict inequality
    if (cx + h == x1) --x1;
    x0 = std::max(x0, 0);
    x1 = std::min(x1, mask.cols - 1);
    if (x1 < x0) continue;
    inside += x1 - x0 + 1;
    bright += cv::countNonZero(mask.row(y).colRange(x0, x1 + 1));
  }
  return inside > 0 ? static_cast<double>(bright) / static_cast<double>(inside) : 0.0;
}

void segmentWorking(const cv::Mat& image, cv::Mat& mask, const CircleParams& params, double scale) {
  int d = static_cast<int>(std::lround(params.bilateral_diameter * scale));
  d = std::max(3, d | 1);
  const double sigma_space = std::max(1.0, params.sigma_space * scale);
  cv::Mat filtered;
  cv::bilateralFilter(image, filtered, d, params.sigma_color, sigma_space);
  double global_max = 0.0;
  cv::Mat value;
  if (filtered.channels() == 3) {
    cv::Mat hsv;
    cv::cvtColor(filtered, hsv, cv::COLOR_BGR2HSV);
    cv::minMaxLoc(hsv.reshape(1), nullptr, &global_max);  // ONE max over H, S, V (reference §3.3)
    cv::extractChannel(hsv, value, 2);
  } else {
    value = filtered;
    cv::minMaxLoc(value, nullptr, &global_max);
  }
  if (global_max <= 0.0) {
    mask = cv::Mat::zeros(image.size(), CV_8U);
    return;
  }
  // inRange(hsv / max, 0, (1, 1, th)) is V/max ≤ th; its complement is the mask.
  cv::threshold(value, mask, params.value_threshold * global_max, 255, cv::THRESH_BINARY);
}

double workingScale(const cv::Mat& image, const CircleParams& params) {
  const int larger = std::max(image.cols, image.rows);
  if (params.working_max_dim <= 0 || larger <= params.working_max_dim) return 1.0;
  return static_cast<double>(params.working_max_dim) / larger;
}

bool usable(const cv::Mat& image) {
  return !image.empty() && image.depth() == CV_8U && (image.channels() == 1 || image.channels() == 3) &&
         image.cols >= 16 && image.rows >= 16;
}

}  // namespace

void segmentFieldOfView(const cv::Mat& image, cv::Mat& mask, const CircleParams& params) {
  if (!usable(image)) {
    mask.release();
    return;
  }
  segmentWorking(image, mask, params, 1.0);
}

CircleDetection detectCircle(const cv::Mat& image, const CircleParams& params) {
  CircleDetection detection;
  if (!usable(image)) return detection;
  try {
    const double scale = workingScale(image, params);
    cv::Mat working;
    if (scale < 1.0) {
      cv::resize(image, working, cv::Size(), scale, scale, cv::INTER_AREA);
    } else {
      working = image;
    }
    const double sx = static_cast<double>(working.cols) / image.cols;
    const double sy = static_cast<double>(working.rows) / image.rows;
    cv::Mat mask;
    segmentWorking(working, mask, params, std::min(sx, sy));

    cv::Mat col_mean, row_mean;
    cv::reduce(mask, col_mean, 0, cv::REDUCE_AVG, CV_64F);  // 1 × cols
    cv::reduce(mask, row_mean, 1, cv::REDUCE_AVG, CV_64F);  // rows × 1
    const std::vector<double> cols(col_mean.begin<double>(), col_mean.end<double>());
    const std::vector<double> rows(row_mean.begin<double>(), row_mean.end<double>());
    const Marginal mx = analyseMarginal(cols, params.edge_mean_threshold);
    const Marginal my = analyseMarginal(rows, params.edge_mean_threshold);
    if (!mx.valid || !my.valid) return detection;
    // Radius in working pixels, from whichever marginal sees the larger circle (reference §3.4).
    const double radius_x = mx.radius / sx, radius_y = my.radius / sy;
    const double radius = std::max(radius_x, radius_y);
    detection.circle.center_x = (mx.center + 0.5) / sx - 0.5;
    detection.circle.center_y = (my.center + 0.5) / sy - 0.5;
    detection.circle.radius = radius;
    if (!(radius >= params.min_radius_fraction * std::min(image.cols, image.rows)) || !std::isfinite(radius)) {
      return detection;
    }
    detection.found = true;
    detection.illumination = illuminationInside(mask, mx.center, my.center, radius * std::min(sx, sy));
    detection.accepted = detection.illumination >= params.min_illumination;
  } catch (const cv::Exception&) {
    detection = CircleDetection{};
  }
  return detection;
}

cv::Mat circleMask(cv::Size size, const Circle& circle, double margin_px) {
  cv::Mat mask = cv::Mat::zeros(size, CV_8U);
  const double r = circle.radius - margin_px;
  if (r > 0.0 && std::isfinite(circle.center_x) && std::isfinite(circle.center_y)) {
    constexpr int shift = 4;  // sub-pixel centre and radius
    constexpr double one = 1 << shift;
    cv::circle(mask, cv::Point(static_cast<int>(std::lround(circle.center_x * one)), static_cast<int>(std::lround(circle.center_y * one))),
               static_cast<int>(std::lround(r * one)), cv::Scalar(255), cv::FILLED, cv::LINE_8, shift);
  }
  return mask;
}

const char* toString(CircleStatus status) {
  switch (status) {
    case CircleStatus::Accepted: return "accepted";
    case CircleStatus::Fallback: return "fallback";
    case CircleStatus::NoCircleYet: return "no_circle_yet";
  }
  return "unknown";
}

CircleUpdate CircleTracker::update(const cv::Mat& image) {
  CircleUpdate update;
  update.detection = detectCircle(image, params_);
  if (update.detection.accepted) {
    last_ = update.detection.circle;
    has_circle_ = true;
    update.status = CircleStatus::Accepted;
  } else {
    update.status = has_circle_ ? CircleStatus::Fallback : CircleStatus::NoCircleYet;
  }
  update.circle = has_circle_ ? last_ : update.detection.circle;
  return update;
}

}  // namespace pivot::vision
