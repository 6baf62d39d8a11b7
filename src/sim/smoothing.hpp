#pragma once
/// @file
/// Gaussian smoothing of an image known only where a weight is positive (the highlights' depth, read only
/// inside the optics' footprint; docs/method.md §runtime, the field-stop mask).

#include <opencv2/core.hpp>

namespace pivot::sim::detail {

/// Smooths an image of which only the pixels with weight w > 0 are known, each counting w (CV_32F, in [0, 1]),
/// with a Gaussian of σ pixels, so that the unknown pixels change nothing:
/// - where G∗w ≥ `kWhole` (the Gaussian's whole kernel on pixels of weight 1, or all but its faintest taps),
///   the plain Gaussian smoothing;
/// - elsewhere (near the known region's edge, where the kernel sees it on one side), the value at the pixel
///   of a plane fitted by least squares with weights G(q − p) w(q): normalised convolution of order 1
///   (Knutsson & Westin 1993). A plane is reproduced exactly, where a weighted mean would be biased by the
///   slope;
/// - where that fit is ill-posed (the weights about the pixel spread by less than `kMinSpread` pixels² in
///   some direction), the weighted mean G∗(wz) / G∗w;
/// - where G∗w ≤ `kMinWeight`, `no_data`.
/// The fit's normal matrix depends on w alone: its solution is kept per pixel, so apply() costs four
/// Gaussian smoothings (the plain one, and the fit's three in double).
class EdgeAwareSmoother {
 public:
  static constexpr double kMinSpread = 0.2;   ///< pixels²
  static constexpr double kMinWeight = 1e-3;  ///< G∗w below this: nothing seen
  /// A weight (or G∗w) at least this is whole: 1 up to an area average's or a smoothing's float rounding.
  static constexpr float kWhole = 1.0f - 1e-6f;
  EdgeAwareSmoother() = default;
  /// @p weight: CV_32F, values in [0, 1]. @throws std::invalid_argument for another type or σ ≤ 0.
  EdgeAwareSmoother(const cv::Mat& weight, double sigma);
  /// @p weighted: w ⊙ z (CV_32F, the weights' size), replaced by the smoothed z.
  void apply(cv::Mat& weighted, float no_data) const;
  /// G∗w.
  const cv::Mat& smoothedWeight() const { return smoothed_weight_; }

 private:
  double sigma_ = 0.0;
  cv::Mat smoothed_weight_;  // CV_32F: G∗w, as the plain smoothing computes it
  cv::Mat x_, y_;            // CV_32F: each pixel's column and row
  cv::Mat fit_;              // CV_64FC3: z = k₀ G∗(wz) + k₁ G∗(wzx) + k₂ G∗(wzy); all zero: no plane fit
};

}  // namespace pivot::sim::detail
