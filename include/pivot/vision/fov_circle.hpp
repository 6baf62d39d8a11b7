#pragma once
/// @file
/// The endoscope's circular field of view (paper §Processing Pipeline; docs/method.md §circle).
///
/// Default method (CircleMethod::Rim), found from the rim itself: on a lightly smoothed grey copy the black
/// level (2nd percentile) and the peak (99.5th percentile) set a level between them; rays are cast from a
/// seed (the centre of mass of the pixels above that level, then the fitted centre); on each ray the outermost
/// crossing of the level is refined to the steepest falling radial gradient (sub-pixel, parabolic); rays that
/// leave the frame while still bright (a disc clipped by the frame) give no point. A RANSAC circle fit to the
/// rim points, refined by geometric least squares on the inliers, gives centre, radius, residual and a
/// confidence. Dim frames, a raised black level, dark content inside the disc and a clipped disc all work.
/// CircleMethod::Reference is the authors' method (bilateral filter, HSV threshold at 10 % of the maximum,
/// centre of mass, marginal gradients; reference numbers of the shared calibration images), kept to compare.
///
/// The tracker re-detects on every frame, rejects outlier detections (a jump of the circle not confirmed by
/// the next frames) and holds the circle still while detections agree (so the crop does not flicker).
///
/// Usage:
///   pivot::vision::CircleTracker tracker;                     // default CircleParams
///   const pivot::vision::CircleUpdate u = tracker.update(undistorted_bgr);
///   if (u.status != pivot::vision::CircleStatus::NoCircleYet) use(u.circle);

#include <opencv2/core.hpp>

namespace pivot::vision {

struct Circle {
  double center_x = 0.0;  ///< pixels, x right
  double center_y = 0.0;  ///< pixels, y down
  double radius = 0.0;    ///< pixels
};

enum class CircleMethod {
  Rim,        ///< rim rays + robust circle fit (default)
  Reference,  ///< the authors' threshold / centre of mass / marginal gradients (reference numbers)
};

struct CircleParams {
  CircleMethod method = CircleMethod::Rim;
  int working_max_dim = 0;            ///< detect on a copy whose larger side is at most this (0: full size)
  double min_radius_fraction = 0.05;  ///< radius below this × min(width, height) → not found (degenerate)

  // Rim method.
  int rays = 256;                     ///< rays cast from the seed
  double level_fraction = 0.2;        ///< rim level = black + this × (peak − black)
  double min_contrast = 12.0;         ///< peak − black below this (grey levels): no disc (black / uniform frame)
  double smoothing_sigma_px = 1.0;    ///< Gaussian smoothing of the working copy, working pixels
  double inlier_fraction = 0.006;     ///< RANSAC inlier band, × radius (at least 0.75 working px)
  int ransac_iterations = 200;        ///< fixed-seed RANSAC: the same image gives the same circle
  double min_arc_deg = 100.0;         ///< inliers must span this much of the circle
  double min_confidence = 0.35;       ///< accepted: inliers / rim points ≥ this (clinical frames: overlays) …
  double max_residual_fraction = 0.006;  ///< … and RMS inlier residual ≤ this × radius …
  double min_fill = 0.5;              ///< … and this fraction of the disc above the rim level

  // Reference method (docs/method.md §circle).
  double value_threshold = 0.1;   ///< mask = V / max(H, S, V over the image) > this
  int bilateral_diameter = 15;    ///< at full resolution; scaled with the working resolution
  double sigma_color = 75.0;
  double sigma_space = 75.0;      ///< at full resolution; scaled with the working resolution
  double edge_mean_threshold = 10.0;  ///< search the edge where the marginal mean (0..255) < this
  double min_illumination = 0.98;     ///< accept a circle only if mean(mask inside) / 255 ≥ this

  // Tracker.
  double max_jump_fraction = 0.03;  ///< a detection farther than this × radius from the tracked circle …
  int confirm_frames = 3;           ///< … is an outlier unless this many consecutive detections agree on it
  double hold_fraction = 0.0015;    ///< the tracked circle moves only when the running mean leaves it by this × r
  int average_frames = 10;          ///< running mean over this many consistent detections
};

struct CircleDetection {
  bool found = false;        ///< a circle of plausible size
  Circle circle;             ///< in pixels of the image given
  double illumination = 0.0; ///< Rim: fraction of the disc above the rim level; Reference: mask mean inside
  bool accepted = false;     ///< usable: Rim — found, confidence, residual and fill pass; Reference — illumination
  double residual_px = 0.0;  ///< RMS distance of the inlier rim points from the circle (pixels of the image)
  double confidence = 0.0;   ///< inlier rim points / rim points (Reference: illumination)
  double arc_deg = 0.0;      ///< angular span of the inlier rim points
  int rim_points = 0;        ///< rays that found a rim (not clipped by the frame)
  int inliers = 0;
  double black_level = 0.0;  ///< grey levels
  double peak_level = 0.0;
};

/// One detection on a BGR or grey 8-bit image (params.method). Never throws; an empty/tiny image gives
/// found = false.
CircleDetection detectCircle(const cv::Mat& image, const CircleParams& params = {});

/// The reference method's segmentation alone (255 inside, 0 outside), at the size of @p image.
void segmentFieldOfView(const cv::Mat& image, cv::Mat& mask, const CircleParams& params = {});

/// 255 inside (radius − margin_px), 0 outside; for feature masks.
cv::Mat circleMask(cv::Size size, const Circle& circle, double margin_px = 0.0);

enum class CircleStatus {
  Accepted = 0,     ///< this frame's detection is consistent with the tracked circle (or confirmed a move)
  Fallback,         ///< detection rejected (not accepted, or an unconfirmed jump); circle is the tracked one
  NoCircleYet,      ///< nothing accepted so far; circle is meaningless
};
const char* toString(CircleStatus status);

struct CircleUpdate {
  CircleStatus status = CircleStatus::NoCircleYet;
  Circle circle;            ///< the circle to use
  CircleDetection detection;///< this frame's raw detection
  bool outlier = false;     ///< the detection was accepted but jumped away from the tracked circle
};

class CircleTracker {
 public:
  explicit CircleTracker(const CircleParams& params = {}) : params_(params) {}
  /// Re-detects on every frame. Never throws.
  CircleUpdate update(const cv::Mat& image);
  bool hasCircle() const { return has_circle_; }
  const Circle& lastAccepted() const { return last_; }
  void reset() {
    has_circle_ = false;
    candidate_count_ = 0;
    mean_count_ = 0;
  }
  const CircleParams& params() const { return params_; }

 private:
  CircleParams params_;
  Circle last_;           // the circle in use (held still within hold_fraction)
  Circle mean_;           // running mean of the consistent detections
  int mean_count_ = 0;
  Circle candidate_;      // a jump waiting for confirmation
  int candidate_count_ = 0;
  bool has_circle_ = false;
};

}  // namespace pivot::vision
