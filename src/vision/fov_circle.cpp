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

/// The reference method (docs/method.md §circle) on one marginal (column or row means of the mask, 0..255).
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
  // docs/method.md §circle (reference method): mean(mask[dist < r]) / max(mask); the mask is 0/255.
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
    cv::minMaxLoc(hsv.reshape(1), nullptr, &global_max);  // ONE max over H, S, V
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

namespace {

CircleDetection detectCircleReference(const cv::Mat& image, const CircleParams& params) {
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
    // Radius in working pixels, from whichever marginal sees the larger circle.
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
    detection.confidence = detection.illumination;
    detection.accepted = detection.illumination >= params.min_illumination;
  } catch (const cv::Exception&) {
    detection = CircleDetection{};
  }
  return detection;
}

// ---- rim method (docs/method.md §circle) ----------------------------------------------------------------

struct CircleFit {
  double cx = 0.0, cy = 0.0, r = 0.0;
  bool ok = false;
};

CircleFit circleThrough(const cv::Point2d& a, const cv::Point2d& b, const cv::Point2d& c) {
  CircleFit f;
  const double d = 2.0 * (a.x * (b.y - c.y) + b.x * (c.y - a.y) + c.x * (a.y - b.y));
  if (std::abs(d) < 1e-9) return f;
  const double a2 = a.dot(a), b2 = b.dot(b), c2 = c.dot(c);
  f.cx = (a2 * (b.y - c.y) + b2 * (c.y - a.y) + c2 * (a.y - b.y)) / d;
  f.cy = (a2 * (c.x - b.x) + b2 * (a.x - c.x) + c2 * (b.x - a.x)) / d;
  f.r = std::hypot(a.x - f.cx, a.y - f.cy);
  f.ok = std::isfinite(f.r);
  return f;
}

/// Geometric least squares (Gauss–Newton on d_i = ‖p_i − c‖ − r) over the points flagged in @p use.
CircleFit refineCircle(const std::vector<cv::Point2d>& p, const std::vector<char>& use, CircleFit f) {
  for (int iteration = 0; iteration < 10; ++iteration) {
    double JtJ[3][3] = {}, Jtd[3] = {};
    int n = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (!use[i]) continue;
      const double dx = p[i].x - f.cx, dy = p[i].y - f.cy, rho = std::hypot(dx, dy);
      if (rho < 1e-9) continue;
      const double J[3] = {-dx / rho, -dy / rho, -1.0};
      const double d = rho - f.r;
      for (int a = 0; a < 3; ++a) {
        Jtd[a] += J[a] * d;
        for (int b = 0; b < 3; ++b) JtJ[a][b] += J[a] * J[b];
      }
      ++n;
    }
    if (n < 3) return CircleFit{};
    cv::Matx33d A(JtJ[0][0], JtJ[0][1], JtJ[0][2], JtJ[1][0], JtJ[1][1], JtJ[1][2], JtJ[2][0], JtJ[2][1], JtJ[2][2]);
    cv::Vec3d step;
    if (!cv::solve(A, cv::Vec3d(-Jtd[0], -Jtd[1], -Jtd[2]), step, cv::DECOMP_CHOLESKY)) return CircleFit{};
    f.cx += step[0];
    f.cy += step[1];
    f.r += step[2];
    if (std::abs(step[0]) + std::abs(step[1]) + std::abs(step[2]) < 1e-6) break;
  }
  f.ok = std::isfinite(f.cx) && std::isfinite(f.cy) && std::isfinite(f.r) && f.r > 0.0;
  return f;
}

double bilinear(const cv::Mat& img, double x, double y) {
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const double fx = x - x0, fy = y - y0;
  const float* r0 = img.ptr<float>(y0);
  const float* r1 = img.ptr<float>(std::min(y0 + 1, img.rows - 1));
  const int x1 = std::min(x0 + 1, img.cols - 1);
  return (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x1]);
}

/// Rim points on rays from @p seed (working pixels); clipped rays give none.
void castRays(const cv::Mat& smooth, cv::Point2d seed, double level, double black, int rays,
              std::vector<cv::Point2d>& points, std::vector<double>& profile) {
  points.clear();
  constexpr double step = 0.5;
  const double xmax = smooth.cols - 1.0, ymax = smooth.rows - 1.0;
  for (int k = 0; k < rays; ++k) {
    const double theta = 2.0 * CV_PI * (k + 0.5) / rays;
    const double dx = std::cos(theta), dy = std::sin(theta);
    // length until the ray leaves the image
    double len = 1e9;
    if (dx > 1e-12) len = std::min(len, (xmax - seed.x) / dx);
    if (dx < -1e-12) len = std::min(len, -seed.x / dx);
    if (dy > 1e-12) len = std::min(len, (ymax - seed.y) / dy);
    if (dy < -1e-12) len = std::min(len, -seed.y / dy);
    const int n = static_cast<int>(len / step);
    if (n < 8) continue;
    profile.resize(static_cast<std::size_t>(n) + 1);
    for (int i = 0; i <= n; ++i) profile[static_cast<std::size_t>(i)] = bilinear(smooth, seed.x + i * step * dx, seed.y + i * step * dy);
    int last = -1;  // the outermost sample above the rim level
    for (int i = n; i >= 0; --i) {
      if (profile[static_cast<std::size_t>(i)] > level) {
        last = i;
        break;
      }
    }
    if (last < 0) continue;                       // nothing bright on this ray
    if (last >= n - static_cast<int>(2.0 / step)) continue;  // still bright at the frame edge: clipped
    // steepest fall (outwards) within ±3 px of the crossing
    const int w = static_cast<int>(3.0 / step);
    int best = -1;
    double best_g = 0.0;
    for (int i = std::max(1, last - w); i <= std::min(n - 1, last + w); ++i) {
      const double g = profile[static_cast<std::size_t>(i + 1)] - profile[static_cast<std::size_t>(i - 1)];
      if (g < best_g) {
        best_g = g;
        best = i;
      }
    }
    if (best < 2 || best > n - 2) continue;
    const double gm = profile[static_cast<std::size_t>(best)] - profile[static_cast<std::size_t>(best - 2)];
    const double gp = profile[static_cast<std::size_t>(best + 2)] - profile[static_cast<std::size_t>(best)];
    const double g0 = best_g;
    double offset = 0.0;  // parabola through the central differences at best − 1, best, best + 1
    const double denom = gm - 2.0 * g0 + gp;
    if (std::abs(denom) > 1e-12) offset = std::clamp(0.5 * (gm - gp) / denom, -0.5, 0.5);
    // a real step down to the dark outside (not a dip inside the disc)
    const int outside = std::min(n, best + static_cast<int>(3.0 / step));
    const int inside = std::max(0, best - static_cast<int>(3.0 / step));
    if (profile[static_cast<std::size_t>(outside)] > level ||
        profile[static_cast<std::size_t>(inside)] - profile[static_cast<std::size_t>(outside)] < 0.5 * (level - black)) {
      continue;
    }
    const double s = (best + offset) * step;
    points.emplace_back(seed.x + s * dx, seed.y + s * dy);
  }
}

/// The @p q quantile of the grey levels. Exact zeros (the fill outside the source of an undistorted
/// image) are left out when most pixels are not zero, so they do not pass for the camera's black level.
double percentile(const cv::Mat& grey8, double q) {
  long hist[256] = {};
  for (int y = 0; y < grey8.rows; ++y) {
    const unsigned char* row = grey8.ptr<unsigned char>(y);
    for (int x = 0; x < grey8.cols; ++x) ++hist[row[x]];
  }
  const long total = static_cast<long>(grey8.total());
  const int first = hist[0] < total / 2 ? 1 : 0;
  const double target = q * static_cast<double>(total - (first ? hist[0] : 0));
  double cumulative = 0.0;
  for (int v = first; v < 256; ++v) {
    cumulative += hist[v];
    if (cumulative >= target) return v;
  }
  return 255.0;
}

double arcSpan(const std::vector<cv::Point2d>& p, const std::vector<char>& use, double cx, double cy) {
  std::vector<double> angles;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (use[i]) angles.push_back(std::atan2(p[i].y - cy, p[i].x - cx));
  if (angles.size() < 2) return 0.0;
  std::sort(angles.begin(), angles.end());
  double gap = angles.front() + 2.0 * CV_PI - angles.back();
  for (std::size_t i = 1; i < angles.size(); ++i) gap = std::max(gap, angles[i] - angles[i - 1]);
  return (2.0 * CV_PI - gap) * 180.0 / CV_PI;
}

CircleDetection detectCircleRim(const cv::Mat& image, const CircleParams& params) {
  CircleDetection detection;
  if (!usable(image)) return detection;
  try {
    cv::Mat grey;
    if (image.channels() == 3) {  // V of HSV: the largest channel
      cv::Mat ch[3];
      cv::split(image, ch);
      cv::max(ch[0], ch[1], grey);
      cv::max(grey, ch[2], grey);
    } else {
      grey = image;
    }
    const double scale = workingScale(image, params);
    cv::Mat working;
    if (scale < 1.0) {
      cv::resize(grey, working, cv::Size(), scale, scale, cv::INTER_AREA);
    } else {
      working = grey;
    }
    const double sx = static_cast<double>(working.cols) / image.cols;
    const double sy = static_cast<double>(working.rows) / image.rows;
    const double s = 0.5 * (sx + sy);
    detection.black_level = percentile(working, 0.02);
    detection.peak_level = percentile(working, 0.995);
    const double contrast = detection.peak_level - detection.black_level;
    if (!(contrast >= params.min_contrast)) return detection;
    const double level = detection.black_level + params.level_fraction * contrast;

    cv::Mat smooth;
    working.convertTo(smooth, CV_32F);
    if (params.smoothing_sigma_px > 0.0) cv::GaussianBlur(smooth, smooth, cv::Size(0, 0), params.smoothing_sigma_px);
    cv::Mat bright;
    cv::compare(smooth, level, bright, cv::CMP_GT);
    const cv::Moments m = cv::moments(bright, true);
    if (m.m00 < 16.0) return detection;
    cv::Point2d seed(m.m10 / m.m00, m.m01 / m.m00);

    std::vector<cv::Point2d> points;
    std::vector<double> profile;
    std::vector<char> inlier;
    CircleFit fit;
    const int rays = std::max(16, params.rays);
    for (int pass = 0; pass < 2; ++pass) {
      castRays(smooth, seed, level, detection.black_level, rays, points, profile);
      if (points.size() < 8) return detection;
      // RANSAC on 3-point circles, fixed seed
      cv::RNG rng(0x5eedc1c1ULL);
      const double max_radius = 2.0 * std::max(working.cols, working.rows);
      const int n = static_cast<int>(points.size());
      std::size_t best_count = 0;
      CircleFit best;
      for (int it = 0; it < params.ransac_iterations; ++it) {
        const int a = rng.uniform(0, n), b = rng.uniform(0, n), c = rng.uniform(0, n);
        if (a == b || b == c || a == c) continue;
        const CircleFit f = circleThrough(points[static_cast<std::size_t>(a)], points[static_cast<std::size_t>(b)],
                                          points[static_cast<std::size_t>(c)]);
        if (!f.ok || f.r < 4.0 || f.r > max_radius) continue;
        const double tol = std::max(0.75, params.inlier_fraction * f.r);
        // |ρ − r| < tol as a band of squared distances (no square root in the innermost loop)
        const double lo = std::max(0.0, f.r - tol), lo2 = lo * lo, hi2 = (f.r + tol) * (f.r + tol);
        std::size_t count = 0;
        for (const auto& p : points) {
          const double dx = p.x - f.cx, dy = p.y - f.cy, rho2 = dx * dx + dy * dy;
          count += rho2 > lo2 && rho2 < hi2;
        }
        if (count > best_count) {
          best_count = count;
          best = f;
        }
      }
      if (!best.ok) return detection;
      fit = best;
      for (int refit = 0; refit < 3; ++refit) {
        const double tol = std::max(0.75, params.inlier_fraction * fit.r);
        inlier.assign(points.size(), 0);
        for (std::size_t i = 0; i < points.size(); ++i)
          inlier[i] = std::abs(std::hypot(points[i].x - fit.cx, points[i].y - fit.cy) - fit.r) < tol;
        const CircleFit refined = refineCircle(points, inlier, fit);
        if (!refined.ok) return detection;
        fit = refined;
      }
      seed = cv::Point2d(std::clamp(fit.cx, 0.0, working.cols - 1.0), std::clamp(fit.cy, 0.0, working.rows - 1.0));
    }
    double sum_sq = 0.0;
    int count = 0;
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (!inlier[i]) continue;
      const double d = std::hypot(points[i].x - fit.cx, points[i].y - fit.cy) - fit.r;
      sum_sq += d * d;
      ++count;
    }
    if (count < 3) return detection;
    detection.rim_points = static_cast<int>(points.size());
    detection.inliers = count;
    detection.confidence = static_cast<double>(count) / static_cast<double>(points.size());
    detection.arc_deg = arcSpan(points, inlier, fit.cx, fit.cy);
    detection.residual_px = std::sqrt(sum_sq / count) / s;
    detection.circle.center_x = (fit.cx + 0.5) / sx - 0.5;
    detection.circle.center_y = (fit.cy + 0.5) / sy - 0.5;
    detection.circle.radius = fit.r / s;
    const double r = detection.circle.radius;
    const int min_side = std::min(image.cols, image.rows);
    if (!(r >= params.min_radius_fraction * min_side) || !(r <= 2.0 * std::max(image.cols, image.rows)) ||
        count < 16 || detection.arc_deg < params.min_arc_deg) {
      return detection;
    }
    detection.found = true;
    detection.illumination = illuminationInside(bright, fit.cx, fit.cy, fit.r);
    detection.accepted = detection.confidence >= params.min_confidence &&
                         detection.residual_px <= params.max_residual_fraction * r + 0.5 / s &&
                         detection.illumination >= params.min_fill;
  } catch (const cv::Exception&) {
    detection = CircleDetection{};
  }
  return detection;
}

}  // namespace

CircleDetection detectCircle(const cv::Mat& image, const CircleParams& params) {
  return params.method == CircleMethod::Reference ? detectCircleReference(image, params)
                                                  : detectCircleRim(image, params);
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
  const CircleDetection& d = update.detection;
  auto distance = [](const Circle& a, const Circle& b) {
    return std::max(std::hypot(a.center_x - b.center_x, a.center_y - b.center_y), std::abs(a.radius - b.radius));
  };
  auto restart = [&](const Circle& c) {
    last_ = mean_ = c;
    mean_count_ = 1;
    candidate_count_ = 0;
    has_circle_ = true;
  };
  if (!d.accepted) {
    update.status = has_circle_ ? CircleStatus::Fallback : CircleStatus::NoCircleYet;
  } else if (!has_circle_) {
    restart(d.circle);
    update.status = CircleStatus::Accepted;
  } else if (distance(d.circle, last_) <= params_.max_jump_fraction * last_.radius) {
    // consistent: a running mean, and the circle in use moves only when the mean has left it
    const int n = std::min(mean_count_ + 1, std::max(1, params_.average_frames));
    const double a = 1.0 / n;
    mean_.center_x += a * (d.circle.center_x - mean_.center_x);
    mean_.center_y += a * (d.circle.center_y - mean_.center_y);
    mean_.radius += a * (d.circle.radius - mean_.radius);
    mean_count_ = n;
    candidate_count_ = 0;
    if (distance(mean_, last_) > params_.hold_fraction * last_.radius) last_ = mean_;
    update.status = CircleStatus::Accepted;
  } else {
    // a jump: an outlier unless the next detections confirm it (the scope or the optics changed)
    if (candidate_count_ > 0 && distance(d.circle, candidate_) <= params_.max_jump_fraction * candidate_.radius) {
      ++candidate_count_;
    } else {
      candidate_ = d.circle;
      candidate_count_ = 1;
    }
    if (candidate_count_ >= std::max(1, params_.confirm_frames)) {
      restart(d.circle);
      update.status = CircleStatus::Accepted;
    } else {
      update.outlier = true;
      update.status = CircleStatus::Fallback;
    }
  }
  update.circle = has_circle_ ? last_ : d.circle;
  return update;
}

}  // namespace pivot::vision

