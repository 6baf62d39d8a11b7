#pragma once
/// @file
/// The endoscope's circular field of view (paper §Processing Pipeline; reference §3.3–3.5):
/// bilateral filter → HSV threshold (V / global max > 0.1) → centre of mass of the mask → radius from the
/// steepest gradient of the marginalised (row / column mean) mask. At full resolution (the default) it
/// reproduces the reference numbers (reference §8); on a reduced copy (working_max_dim, as the Preprocessor
/// does per frame) it is ~30× faster, centre within ~1 px, radius within ~1 px on clean discs and within
/// ~5 px on real images with rim artefacts.
/// The tracker re-detects on every frame and falls back to the last accepted circle when the illumination
/// inside the new one is below 0.98 (the authors froze the first circle forever, reference §9.15).
///
/// Usage:
///   pivot::vision::CircleTracker tracker;                     // default CircleParams
///   const pivot::vision::CircleUpdate u = tracker.update(undistorted_bgr);
///   if (u.status != pivot::vision::CircleStatus::NotFound) use(u.circle);   // NoCircleYet: nothing usable

#include <opencv2/core.hpp>

namespace pivot::vision {

struct Circle {
  double center_x = 0.0;  ///< pixels, x right
  double center_y = 0.0;  ///< pixels, y down
  double radius = 0.0;    ///< pixels
};

struct CircleParams {
  double value_threshold = 0.1;   ///< mask = V / max(H, S, V over the image) > this (reference §3.3)
  int bilateral_diameter = 15;    ///< at full resolution; scaled with the working resolution
  double sigma_color = 75.0;
  double sigma_space = 75.0;      ///< at full resolution; scaled with the working resolution
  double edge_mean_threshold = 10.0;  ///< search the edge where the marginal mean (0..255) < this (§3.4)
  double min_illumination = 0.98;     ///< accept a circle only if mean(mask inside) / 255 ≥ this (§3.5)
  double min_radius_fraction = 0.05;  ///< radius below this × min(width, height) → not found (degenerate)
  int working_max_dim = 0;            ///< detect on a copy whose larger side is at most this (0: full size)
};

struct CircleDetection {
  bool found = false;        ///< a circle of plausible size
  Circle circle;             ///< in pixels of the image given
  double illumination = 0.0; ///< mean of the mask inside the circle, 0..1
  bool accepted = false;     ///< found && illumination ≥ min_illumination
};

/// One detection on a BGR or grey 8-bit image. Never throws; an empty/tiny image gives found = false.
CircleDetection detectCircle(const cv::Mat& image, const CircleParams& params = {});

/// The segmentation of §3.3 alone (255 inside, 0 outside), at the size of @p image.
void segmentFieldOfView(const cv::Mat& image, cv::Mat& mask, const CircleParams& params = {});

/// 255 inside (radius − margin_px), 0 outside; for feature masks.
cv::Mat circleMask(cv::Size size, const Circle& circle, double margin_px = 0.0);

enum class CircleStatus {
  Accepted = 0,     ///< new circle, illumination good
  Fallback,         ///< new detection rejected (dark / not found); circle is the last accepted one
  NoCircleYet,      ///< nothing accepted so far; circle is meaningless
};
const char* toString(CircleStatus status);

struct CircleUpdate {
  CircleStatus status = CircleStatus::NoCircleYet;
  Circle circle;            ///< the circle to use
  CircleDetection detection;///< this frame's raw detection
};

class CircleTracker {
 public:
  explicit CircleTracker(const CircleParams& params = {}) : params_(params) {}
  /// Re-detects on every frame. Never throws.
  CircleUpdate update(const cv::Mat& image);
  bool hasCircle() const { return has_circle_; }
  const Circle& lastAccepted() const { return last_; }
  void reset() { has_circle_ = false; }
  const CircleParams& params() const { return params_; }

 private:
  CircleParams params_;
  Circle last_;
  bool has_circle_ = false;
};

}  // namespace pivot::vision
