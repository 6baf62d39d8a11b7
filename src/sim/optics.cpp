#include "optics.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

namespace pivot::sim::detail {

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

bool undistortPixel(const cv::Matx33d& K, const cv::Matx<double, 1, 5>& D, cv::Point2d pixel, cv::Point2d& normalised) {
  const double k1 = D(0), k2 = D(1), p1 = D(2), p2 = D(3), k3 = D(4);
  const double xd = (pixel.x - K(0, 2)) / K(0, 0);
  const double yd = (pixel.y - K(1, 2)) / K(1, 1);
  double x = xd, y = yd;
  for (int i = 0; i < 200; ++i) {
    const double r2 = x * x + y * y;
    const double radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
    const double dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
    const double dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
    const double ex = x * radial + dx - xd, ey = y * radial + dy - yd;
    if (ex * ex + ey * ey < 1e-24) {
      normalised = {x, y};
      return true;
    }
    x = (xd - dx) / radial;
    y = (yd - dy) / radial;
  }
  normalised = {x, y};
  return false;
}

Optics::Optics(const OpticsConfig& config) : config_(config) {
  const EndoscopeCameraModel& cam = config.camera;
  const int W = cam.image_size.width, H = cam.image_size.height;
  std::vector<cv::Point2d> rays(static_cast<std::size_t>(W) * static_cast<std::size_t>(H));
  std::vector<char> inside(rays.size(), 0);
  double extent = 0.0;
  const double reach = cam.fov_radius_px + 2.0;
  const cv::Matx33d K = cam.K;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(W) + static_cast<std::size_t>(u);
      const double rho = std::hypot(u - cam.fov_centre_px.x, v - cam.fov_centre_px.y);
      if (rho > reach) continue;
      cv::Point2d n;
      if (config.lens_distortion) {
        if (!undistortPixel(K, cam.D, {static_cast<double>(u), static_cast<double>(v)}, n)) continue;
      } else {
        n = {(u - K(0, 2)) / K(0, 0), (v - K(1, 2)) / K(1, 1)};
      }
      rays[i] = n;
      inside[i] = 1;
      extent = std::max({extent, std::abs(n.x), std::abs(n.y)});
    }
  if (extent <= 0.0) throw SimError("endoscope optics: the field of view is empty");
  render_focal_ = config.render_scale * std::max(K(0, 0), K(1, 1));
  const int side = static_cast<int>(std::ceil(2.0 * extent * render_focal_)) + 4;
  render_size_ = {side, side};
  // Fovy from the actual size, so the half-pixel convention is exact: tan(fovy/2) = (side/2) / f.
  render_fovy_deg_ = 2.0 * std::atan(0.5 * side / render_focal_) * 180.0 / std::numbers::pi;

  cv::Mat map_x(H, W, CV_32F, cv::Scalar(-10.0f)), map_y(H, W, CV_32F, cv::Scalar(-10.0f));
  gain_.assign(rays.size(), 0);
  // The footprint: the render pixels the remap reads (its four bilinear taps) for raw pixels with a gain.
  footprint_ = cv::Mat::zeros(render_size_, CV_8U);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(W) + static_cast<std::size_t>(u);
      if (!inside[i]) continue;
      // Pixel centres of the GL render: column = f x + side/2 − 1/2; rows counted from the bottom.
      const double col = render_focal_ * rays[i].x + 0.5 * side - 0.5;
      const double row_top_down = render_focal_ * rays[i].y + 0.5 * side - 0.5;
      map_x.at<float>(v, u) = static_cast<float>(col);
      map_y.at<float>(v, u) = static_cast<float>(side - 1 - row_top_down);
      const double rho = std::hypot(u - cam.fov_centre_px.x, v - cam.fov_centre_px.y);
      const double edge = std::clamp(cam.fov_radius_px - rho + 0.5, 0.0, 1.0);  // antialiased field stop
      const double t = std::min(1.0, rho / cam.fov_radius_px);
      const double vignette = 1.0 - config.vignetting * std::pow(t, 2.5);
      gain_[i] = static_cast<std::uint16_t>(std::lround(256.0 * edge * std::max(0.0, vignette)));
      if (gain_[i] == 0) continue;
      const int c0 = static_cast<int>(std::floor(col)), r0 = static_cast<int>(std::floor(row_top_down));
      for (int r = std::max(0, r0); r <= std::min(side - 1, r0 + 1); ++r)
        for (int c = std::max(0, c0); c <= std::min(side - 1, c0 + 1); ++c) footprint_.at<std::uint8_t>(r, c) = 1;
    }
  cv::convertMaps(map_x, map_y, map1_, map2_, CV_16SC2);

  // Noise pool: one frame plus a margin; each frame reads it from a seeded offset.
  const std::size_t frame_values = rays.size() * 3;
  noise_period_ = 1u << 16;
  noise_.resize(frame_values + noise_period_);
  if (config.noise_sigma > 0.0) {
    std::mt19937_64 engine(splitmix64(config.noise_seed));
    auto uniform = [&engine] { return (static_cast<double>(engine() >> 11) + 0.5) * 0x1.0p-53; };
    for (std::size_t k = 0; k < noise_.size(); ++k) {
      const double g = std::sqrt(-2.0 * std::log(uniform())) * std::cos(2.0 * std::numbers::pi * uniform());
      noise_[k] = static_cast<std::int16_t>(std::lround(std::clamp(g * config.noise_sigma, -100.0, 100.0)));
    }
  }
}

namespace {

/// A normalised line kernel along @p d (pixels), centred: the image of a point moving by d during the
/// exposure at constant speed.
cv::Mat motionKernel(cv::Point2d d) {
  const double length = std::hypot(d.x, d.y);
  const int half = static_cast<int>(std::ceil(length / 2.0)) + 1;
  const int side = 2 * half + 1;
  cv::Mat kernel(side, side, CV_32F, cv::Scalar(0));
  const int samples = std::max(2, static_cast<int>(std::ceil(length * 4)));
  for (int s = 0; s < samples; ++s) {
    const double t = (s + 0.5) / samples - 0.5;
    const double x = half + t * d.x, y = half + t * d.y;
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    const double fx = x - x0, fy = y - y0;
    kernel.at<float>(y0, x0) += static_cast<float>((1 - fx) * (1 - fy));
    kernel.at<float>(y0, x0 + 1) += static_cast<float>(fx * (1 - fy));
    kernel.at<float>(y0 + 1, x0) += static_cast<float>((1 - fx) * fy);
    kernel.at<float>(y0 + 1, x0 + 1) += static_cast<float>(fx * fy);
  }
  kernel /= cv::sum(kernel)[0];
  return kernel;
}

}  // namespace

double Optics::meanInsideFov(const cv::Mat& bgr) const {
  const cv::Size size = config_.camera.image_size;
  double sum = 0.0;
  std::size_t n = 0;
  for (int v = 0; v < size.height; v += 4) {
    const std::uint8_t* row = bgr.ptr<std::uint8_t>(v);
    const std::uint16_t* gain = gain_.data() + static_cast<std::size_t>(v) * static_cast<std::size_t>(size.width);
    for (int u = 0; u < size.width; u += 4) {
      if (gain[u] < 128) continue;
      sum += 0.114 * row[3 * u] + 0.587 * row[3 * u + 1] + 0.299 * row[3 * u + 2];
      ++n;
    }
  }
  return n ? sum / static_cast<double>(n) : 0.0;
}

void Optics::apply(const cv::Mat& rgb_bottom_up, std::uint64_t frame_index, cv::Mat& out,
                   const FrameEffects& effects) const {
  const cv::Size size = config_.camera.image_size;
  cv::Mat warped;
  cv::remap(rgb_bottom_up, warped, map1_, map2_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  if (std::hypot(effects.blur_px.x, effects.blur_px.y) >= 0.5) {
    cv::filter2D(warped, warped, -1, motionKernel(effects.blur_px), cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
  }
  out.create(size, CV_8UC3);
  if (effects.active()) {
    cv::Mat highlight;
    if (!effects.highlight_bottom_up.empty()) {
      cv::remap(effects.highlight_bottom_up, highlight, map1_, map2_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
      if (std::hypot(effects.blur_px.x, effects.blur_px.y) >= 0.5) {
        cv::filter2D(highlight, highlight, -1, motionKernel(effects.blur_px), cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
      }
    }
    applyWithEffects(warped, highlight, frame_index, out, effects);
    return;
  }
  const std::size_t offset =
      config_.noise_sigma > 0.0 ? splitmix64(config_.noise_seed ^ splitmix64(frame_index)) % noise_period_ : 0;
  const std::int16_t* noise = noise_.data() + offset;
  const bool noisy = config_.noise_sigma > 0.0;
  for (int v = 0; v < size.height; ++v) {
    const std::uint8_t* src = warped.ptr<std::uint8_t>(v);
    std::uint8_t* dst = out.ptr<std::uint8_t>(v);
    const std::uint16_t* gain = gain_.data() + static_cast<std::size_t>(v) * static_cast<std::size_t>(size.width);
    const std::int16_t* n = noise + static_cast<std::size_t>(v) * static_cast<std::size_t>(size.width) * 3;
    for (int u = 0; u < size.width; ++u) {
      const int g = gain[u];
      for (int c = 0; c < 3; ++c) {
        // RGB in, BGR out.
        int value = (src[3 * u + 2 - c] * g + 128) >> 8;
        if (noisy) value += n[3 * u + c];
        dst[3 * u + c] = static_cast<std::uint8_t>(std::clamp(value, 0, 255));
      }
    }
  }
}

void Optics::applyWithEffects(const cv::Mat& warped, const cv::Mat& highlight, std::uint64_t frame_index,
                              cv::Mat& out, const FrameEffects& fx) const {
  const cv::Size size = config_.camera.image_size;
  const std::size_t offset =
      config_.noise_sigma > 0.0 ? splitmix64(config_.noise_seed ^ splitmix64(frame_index)) % noise_period_ : 0;
  const std::int16_t* noise = noise_.data() + offset;
  // Light → (vignetting, field stop) → AE gain → haze veil → sensor noise → black level offset and
  // compression of the range above it; the sensor saturates at 255.
  const float gain = static_cast<float>(fx.gain) / 256.0f;
  const float specular_gain = static_cast<float>(fx.gain);
  const float haze = static_cast<float>(fx.haze);
  const float clear = 1.0f - haze;
  const float veil = haze * 150.0f / 256.0f;  // the haze veil's grey level, per unit of field-stop gain
  const float black = static_cast<float>(fx.black_level);
  const float range = (255.0f - black) / 255.0f;
  // The noise pool is all zeros when noise is off, and a frame without highlights reads a row of zeros:
  // one branch-free loop (no libm rounding call per value). Per row, the per-pixel factors are spread to
  // the three channels first (and the warped RGB swapped to BGR), so that the loop over the row's values
  // runs on contiguous arrays, which the compiler vectorises; the arithmetic per value is the same, in
  // the same order, so the bytes are those of the per-pixel loop.
  const auto w3 = static_cast<std::size_t>(size.width) * 3;
  std::vector<float> pixel_gain3(w3), specular3(w3), veil3(w3);
  const std::vector<float> no_highlight(highlight.empty() ? static_cast<std::size_t>(size.width) : 0, 0.0f);
  cv::Mat warped_bgr;
  cv::cvtColor(warped, warped_bgr, cv::COLOR_RGB2BGR);
  for (int v = 0; v < size.height; ++v) {
    const std::uint8_t* src = warped_bgr.ptr<std::uint8_t>(v);
    std::uint8_t* dst = out.ptr<std::uint8_t>(v);
    const std::uint16_t* g = gain_.data() + static_cast<std::size_t>(v) * static_cast<std::size_t>(size.width);
    const std::int16_t* n = noise + static_cast<std::size_t>(v) * w3;
    const float* h = highlight.empty() ? no_highlight.data() : highlight.ptr<float>(v);
    for (int u = 0; u < size.width; ++u) {
      const float stop = static_cast<float>(g[u]);
      const float pixel_gain = stop * gain;
      // Highlights only inside the field stop (g = 0 outside it).
      const float specular = std::min(stop, 1.0f) * h[u] * specular_gain;
      const float haze_veil = veil * stop;
      for (std::size_t c = 0; c < 3; ++c) {
        const std::size_t i = 3 * static_cast<std::size_t>(u) + c;
        pixel_gain3[i] = pixel_gain;
        specular3[i] = specular;
        veil3[i] = haze_veil;
      }
    }
    for (std::size_t i = 0; i < w3; ++i) {
      float value = static_cast<float>(src[i]) * pixel_gain3[i] + specular3[i];
      value = clear * value + veil3[i] + static_cast<float>(n[i]);
      value = black + std::clamp(value, 0.0f, 255.0f) * range;  // ≥ 0: rounding is + 0.5 and truncation
      dst[i] = static_cast<std::uint8_t>(static_cast<int>(value + 0.5f));
    }
  }
}

cv::Mat Optics::renderFootprintMask(double margin_px) const {
  cv::Mat outside = footprint_ == 0, distance;
  cv::distanceTransform(outside, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  return distance <= margin_px;
}

std::vector<cv::Point2d> Optics::renderFootprint(double margin_px, int vertices) const {
  if (vertices < 8) throw SimError("renderFootprint: at least 8 vertices");
  // The grown region: every pixel within margin_px of the footprint.
  const cv::Mat grown = renderFootprintMask(margin_px);
  double sx = 0.0, sy = 0.0, n = 0.0;
  for (int r = 0; r < footprint_.rows; ++r)
    for (int c = 0; c < footprint_.cols; ++c)
      if (footprint_.at<std::uint8_t>(r, c)) sx += c, sy += r, n += 1.0;
  const cv::Point2d centre(sx / n, sy / n);
  // Per angular bin about the centre, the farthest point of a grown pixel (a pixel: the disc of radius
  // √2/2 about its centre, so a pixel counts in every bin that disc reaches).
  const int bins = 8 * vertices;
  const double bin_angle = 2.0 * std::numbers::pi / bins;
  std::vector<double> reach(static_cast<std::size_t>(bins), 0.0);
  const double half_diagonal = 0.5 * std::numbers::sqrt2;
  for (int r = 0; r < grown.rows; ++r)
    for (int c = 0; c < grown.cols; ++c) {
      if (!grown.at<std::uint8_t>(r, c)) continue;
      const double dx = c - centre.x, dy = r - centre.y, rho = std::hypot(dx, dy);
      const double a = std::atan2(dy, dx);
      const double spread = rho > half_diagonal ? std::asin(half_diagonal / rho) : std::numbers::pi;
      const int b0 = static_cast<int>(std::floor((a - spread) / bin_angle));
      const int b1 = static_cast<int>(std::floor((a + spread) / bin_angle));
      for (int b = b0; b <= b1; ++b) {
        double& slot = reach[static_cast<std::size_t>(((b % bins) + bins) % bins)];
        slot = std::max(slot, rho + half_diagonal);
      }
    }
  // Vertex k sits at angle 2πk/K. Its radius is the largest reach over the bins of both its edges, divided
  // by cos(π/K): an edge between two vertices at radius ρ stays beyond ρ cos(π/K), so it encloses them.
  std::vector<cv::Point2d> polygon;
  polygon.reserve(static_cast<std::size_t>(vertices));
  const double chord = 1.0 / std::cos(std::numbers::pi / vertices);
  const int per_vertex = bins / vertices;
  for (int k = 0; k < vertices; ++k) {
    double rho = 0.0;
    for (int b = (k - 1) * per_vertex - 1; b <= (k + 1) * per_vertex; ++b)
      rho = std::max(rho, reach[static_cast<std::size_t>(((b % bins) + bins) % bins)]);
    rho *= chord;
    const double a = 2.0 * std::numbers::pi * k / vertices;
    const double col = centre.x + rho * std::cos(a), row = centre.y + rho * std::sin(a);
    polygon.push_back({(col + 0.5 - 0.5 * render_size_.width) / render_focal_,
                       (row + 0.5 - 0.5 * render_size_.height) / render_focal_});
  }
  return polygon;
}

cv::Mat Optics::toBgrTopDown(const cv::Mat& rgb_bottom_up) {
  cv::Mat flipped, bgr;
  cv::flip(rgb_bottom_up, flipped, 0);
  cv::cvtColor(flipped, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

}  // namespace pivot::sim::detail
