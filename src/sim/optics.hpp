#pragma once
// The endoscope's optics as an image operation: the ideal pinhole render → the raw frame a Storz
// camera head delivers. Everything per pixel is precomputed once (remap tables for the plumb_bob
// distortion + principal point + fx ≠ fy, the FOV-circle and vignetting gain, a pool of seeded noise),
// so a frame costs one remap and one pass.

#include <pivot/sim/simulation.hpp>

#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

namespace pivot::sim::detail {

struct OpticsConfig {
  EndoscopeCameraModel camera;   ///< raw frame: size, K, D, FOV circle
  bool lens_distortion = true;
  double vignetting = 0.5;
  double noise_sigma = 2.0;
  std::uint64_t noise_seed = 1;
  double render_scale = 1.0;     ///< render focal / raw centre focal
};

/// Per-frame effects of a real camera head (Conditions::image), applied in the same pass as the optics.
/// Defaults = none (the exact world's frame, bit for bit).
struct FrameEffects {
  cv::Point2d blur_px{0.0, 0.0};  ///< image motion over the exposure (raw-frame pixels): linear motion blur
  double gain = 1.0;              ///< auto-exposure gain
  double black_level = 0.0;       ///< grey level of black
  double haze = 0.0;              ///< fraction blended towards a grey veil inside the field of view
  cv::Mat highlight_bottom_up;    ///< specular light added at the sensor (grey levels, CV_32F, render size)
  bool active() const {
    return blur_px != cv::Point2d(0, 0) || gain != 1.0 || black_level != 0.0 || haze != 0.0 || !highlight_bottom_up.empty();
  }
};

class Optics {
 public:
  explicit Optics(const OpticsConfig& config);
  /// The ideal pinhole render needed: square, principal point at the centre.
  cv::Size renderSize() const { return render_size_; }
  double renderFovyDeg() const { return render_fovy_deg_; }
  double renderFocalPx() const { return render_focal_; }
  /// @p rgb_bottom_up: renderSize() RGB rows bottom to top (as glReadPixels gives them).
  /// @p frame_index selects the noise of this frame. @p out: raw BGR frame.
  void apply(const cv::Mat& rgb_bottom_up, std::uint64_t frame_index, cv::Mat& out,
             const FrameEffects& effects = {}) const;
  /// Mean grey level inside the field of view of @p bgr (sampled), before any gain: for auto exposure.
  double meanInsideFov(const cv::Mat& bgr) const;
  /// The ideal render as a top-down BGR image.
  static cv::Mat toBgrTopDown(const cv::Mat& rgb_bottom_up);
  /// The part of the render a frame reads (the pixels the remap samples for the raw pixels inside the
  /// field stop), grown by @p margin_px render pixels: a star-shaped polygon of @p vertices points about
  /// the field of view's centre, as normalised ray coordinates (x right, y down, z = 1). Every render pixel
  /// the grown region contains lies inside the polygon. The renderer need not shade what lies outside it.
  std::vector<cv::Point2d> renderFootprint(double margin_px, int vertices = 128) const;
  /// The same grown region as a mask of the render (CV_8U, rows top-down, 255 inside): the pixels within
  /// @p margin_px of the part a frame reads. renderFootprint(margin_px) encloses every one of them.
  cv::Mat renderFootprintMask(double margin_px) const;

 private:
  void applyWithEffects(const cv::Mat& warped, const cv::Mat& highlight, std::uint64_t frame_index, cv::Mat& out,
                        const FrameEffects& fx) const;
  OpticsConfig config_;
  cv::Size render_size_;
  double render_fovy_deg_ = 0.0;
  double render_focal_ = 0.0;
  cv::Mat map1_, map2_;          // fixed-point remap tables
  std::vector<std::uint16_t> gain_;  // 8.8 fixed point per pixel
  std::vector<std::int16_t> noise_;  // pool
  // The footprint (renderFootprint): the render pixels (top-down) the remap reads for raw pixels with a gain.
  cv::Mat footprint_;
  std::size_t noise_period_ = 0;
};

/// Undistorts one pixel of a plumb_bob camera to normalised coordinates (fixed-point iteration to
/// 1e-12). Returns false if it did not converge.
bool undistortPixel(const cv::Matx33d& K, const cv::Matx<double, 1, 5>& D, cv::Point2d pixel, cv::Point2d& normalised);

/// splitmix64: a tiny, well-mixed deterministic hash for seeds.
std::uint64_t splitmix64(std::uint64_t x);

}  // namespace pivot::sim::detail
