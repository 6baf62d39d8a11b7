#pragma once
/// @file
/// Direct (photometric) refinement of a homography: robust inverse-compositional alignment of the live image
/// to the target view, started from the feature estimate (docs/method.md §direct-refinement).
/// Minimises Σ w(r) r², r(x) = a·I(G x) + b − T(x) over the target pixels x whose image G x lies inside the
/// live image (and both masks), with a gain a and bias b for the light that moves with the scope, Tukey
/// weights w on r / (1.4826 · MAD) so that content present in one image only (instruments, glare) does
/// not pull G, on a two-level pyramid. The target's gradients and Jacobians are computed once per view.
///
/// Usage:
///   pivot::vision::DirectAligner aligner;            // RefineParams for options
///   aligner.setTarget(target_processed_image);      // once per stored view
///   const pivot::vision::RefineResult r = aligner.refine(live_processed_image, G_features);
///   if (r.ok()) use(r.G);                            // target pixels → live pixels
/// Not thread-safe while setTarget runs; refine is const and may run concurrently on one aligner.

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <vector>

namespace pivot::vision {

struct RefineParams {
  int levels = 2;                 ///< pyramid levels (1 = full resolution only)
  int max_iterations = 12;        ///< per level
  int sample_step = 4;            ///< use every n-th target pixel in x and y (full level; coarse: half of it)
  double min_gradient = 2.0;      ///< target pixels with a weaker gradient (grey levels / px) carry no shape
  double tukey_c = 4.685;         ///< Tukey constant on residual / robust scale
  double stop_px = 0.01;          ///< stop when the update moves the image corners by less than this (mean)
  double max_correction_px = 20.0;  ///< refined vs initial G: larger mean corner change → Diverged
  double min_inlier_fraction = 0.4; ///< pixels with non-zero weight / pixels used, below this → Diverged
  double smoothing_sigma_px = 0.8;  ///< Gaussian pre-smoothing at each level
};

enum class RefineStatus {
  Converged = 0,
  MaxIterations,  ///< still usable: the last update was small but above stop_px
  NoTarget,
  InvalidImage,   ///< empty, wrong type, or not the target's size
  TooFewPixels,   ///< too few target pixels map inside the live image
  Diverged,       ///< moved too far from the start, too few inlier pixels or not finite
};
const char* toString(RefineStatus status);

struct RefineResult {
  RefineStatus status = RefineStatus::NoTarget;
  Eigen::Matrix3d G = Eigen::Matrix3d::Identity();  ///< target → live pixels; the initial G unless ok()
  int iterations = 0;            ///< over all levels
  double rms_residual = 0.0;     ///< weighted RMS photometric residual (grey levels), full level
  double inlier_fraction = 0.0;  ///< pixels with non-zero weight / pixels used, full level
  double correction_px = 0.0;    ///< mean corner distance between the initial and the refined G
  double gain = 1.0, bias = 0.0; ///< photometric a, b
  bool ok() const { return status == RefineStatus::Converged || status == RefineStatus::MaxIterations; }
};

/// ∂W/∂p at p = 0 of the warp W(x; p) = π((I + P(p)) x̄), P(p) = [p1 p2 p3; p4 p5 p6; p7 p8 0], at the
/// normalised point (u, v): the Jacobian of the inverse-compositional steepest-descent images.
Eigen::Matrix<double, 2, 8> warpParameterJacobian(double u, double v);

class DirectAligner {
 public:
  explicit DirectAligner(const RefineParams& params = {});
  const RefineParams& params() const { return params_; }

  /// Precomputes the target's pyramid, gradients and Jacobians. @p mask (CV_8U, non-zero = usable) optional.
  /// @return false (and no target) for an empty or unusable image.
  bool setTarget(const cv::Mat& target, const cv::Mat& mask = cv::Mat());
  bool hasTarget() const { return !levels_.empty(); }
  cv::Size targetSize() const { return size_; }

  /// Refines @p G_initial (target → live). @p live_mask optional (CV_8U, live image size). Never throws.
  RefineResult refine(const cv::Mat& live, const Eigen::Matrix3d& G_initial, const cv::Mat& live_mask = cv::Mat()) const;

 private:
  struct Level {
    double scale = 1.0;                 // level pixels = scale × full pixels (pixel-centre convention)
    cv::Size size;
    std::vector<float> x, y;            // sample coordinates (level pixels)
    std::vector<float> t;               // target grey value
    std::vector<Eigen::Matrix<float, 8, 1>> sd;  // steepest-descent rows (normalised parameters)
    double norm_scale = 1.0, norm_cx = 0.0, norm_cy = 0.0;  // normalised coords: (x − c) / s
  };
  RefineParams params_;
  cv::Size size_;
  std::vector<Level> levels_;
};

}  // namespace pivot::vision
