#pragma once
/// @file
/// Feature-based homography between a stored (target) view and the live (current) view, and the mean
/// pairwise distance (MPD) of the inlier matches (paper §Processing Pipeline;
/// docs/method.md §homography-estimation, §homography-verification).
/// An estimate is usable only if it passes checks that scale with the image: inlier count and ratio,
/// spatial coverage of the inliers over the image, conditioning and plausibility of G; each failure has its
/// own status. Never throws on the per-frame path: every failure is a status.

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace pivot::vision {

enum class Detector { Sift, Orb, Akaze };
/// "sift" | "orb" | "akaze"; @throws std::invalid_argument otherwise.
Detector detectorFromName(const std::string& name);
const char* toString(Detector detector);

struct HomographyParams {
  Detector detector = Detector::Sift;
  int max_features = 500;            ///< cap per image (matching cost grows quadratically)
  double ratio = 0.7;                ///< Lowe's ratio test
  double ransac_threshold_px = 5.0;  ///< reprojection threshold
  bool use_magsac = true;            ///< USAC MAGSAC++ if true, else RANSAC
  int min_matches = 8;               ///< fewer ratio-test matches → TooFewMatches
  int min_inliers = 15;              ///< fewer inliers → TooFewInliers
  double min_inlier_ratio = 0.3;     ///< inliers / matches below this → LowInlierRatio
  double min_coverage = 0.12;        ///< convex hull of the inliers / target image area below this → PoorCoverage
  double max_condition = 8.0;        ///< condition number of G in normalised coordinates above this → IllConditioned
  double max_scale_change = 3.0;     ///< mapped image area outside [1/s², s²] of the original → Implausible
};

/// Keypoints and descriptors of one image; computed once per stored view and cached.
struct ViewFeatures {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  cv::Size image_size;
  Detector detector = Detector::Sift;
};

enum class HomographyStatus {
  Ok = 0,
  InvalidImage,     ///< empty, too small, wrong type
  TooFewFeatures,
  TooFewMatches,
  TooFewInliers,
  Degenerate,       ///< G singular or non-finite
  DetectorMismatch, ///< target and current features from different detectors
  LowInlierRatio,   ///< inliers / matches too low: the matches are mostly wrong
  PoorCoverage,     ///< the inliers cover too little of the image: G is extrapolated
  IllConditioned,   ///< G (normalised) near singular
  Implausible,      ///< G maps the image to a non-convex, flipped, or far too large / small quadrilateral
  Inconsistent,     ///< (TargetTracker) disagrees with the previous frame's estimate
  RefinementFailed, ///< (TargetTracker) the direct refinement diverged from the feature estimate
  NoTarget,         ///< (TargetTracker) no target view set
};
const char* toString(HomographyStatus status);

struct HomographyResult {
  HomographyStatus status = HomographyStatus::InvalidImage;
  Eigen::Matrix3d G = Eigen::Matrix3d::Identity();  ///< target pixels → current pixels, G(2,2) = 1
  int target_features = 0;
  int current_features = 0;
  int matches = 0;      ///< after the ratio test
  int inliers = 0;
  double mpd_px = 0.0;      ///< the paper's MPD: mean ‖p_target − p_current‖ over inliers (pixels of the images)
  double mpd_std_px = 0.0;
  double inlier_ratio = 0.0;  ///< inliers / matches
  double coverage = 0.0;      ///< convex hull of the target inliers / target image area
  double condition = 0.0;     ///< condition number of G in normalised coordinates
  /// The MPD the servo uses (docs/method.md §mpd): mean ‖G x − x‖ over a regular grid of the target image,
  /// with the refined G when refined (TargetTracker), else with the feature G. -1 when not ok.
  double servo_mpd_px = -1.0;
  bool refined = false;       ///< G is the direct refinement's (TargetTracker)
  bool tracked = false;       ///< correspondences came from tracking, not from matching (TargetTracker)
  bool ok() const { return status == HomographyStatus::Ok; }
};

/// Mean displacement ‖G x − x‖ over a 16 × 12 grid of cell centres of an image of @p size (pixels); the
/// servo's MPD (docs/method.md §mpd). Large for a non-finite G.
double gridDisplacement(const Eigen::Matrix3d& G, cv::Size size);
/// G (target processed pixels → live processed pixels) re-expressed in the target's processed pixels:
/// K_target K_live⁻¹ G, normalised to G(2,2) = 1 (docs/method.md §mpd). Each processed image is its own crop
/// and rescale of the undistorted frame (K′ = A K_u, A affine), and the crop follows the field-of-view circle
/// frame by frame in whole pixels; without this, a one-pixel change of the crop shows in G as a shift of
/// (output size / crop size) px although the view has not changed. Identity for the same view whatever the crops.
/// Returns G unchanged if either K is not invertible or not finite.
Eigen::Matrix3d inTargetPixels(const Eigen::Matrix3d& G, const Eigen::Matrix3d& K_live, const Eigen::Matrix3d& K_target);
/// The servo's MPD of @p h (docs/method.md §mpd) between a live image processed with K′ @p K_live and the target
/// processed with @p K_target, both of @p size: gridDisplacement(inTargetPixels(h.G, K_live, K_target), size).
/// HomographyResult::servo_mpd_px is the same in the live image's own pixels, which includes the two crops'
/// difference. -1 when @p h is not ok.
double servoMpdPx(const HomographyResult& h, const Eigen::Matrix3d& K_live, const Eigen::Matrix3d& K_target, cv::Size size);
/// Mean distance between the images of the four corners of @p size under A and B (pixels).
double cornerDistance(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B, cv::Size size);
/// Condition number of G expressed in coordinates centred on the image and scaled by its half diagonal.
double normalisedCondition(const Eigen::Matrix3d& G, cv::Size size);

/// Point pairs, target image ↔ current image (pixels).
struct Correspondences {
  std::vector<cv::Point2f> target;
  std::vector<cv::Point2f> current;
};

class HomographyEstimator {
 public:
  explicit HomographyEstimator(const HomographyParams& params = {});
  const HomographyParams& params() const { return params_; }

  /// Detects and describes features of a BGR or grey image, only where @p mask is non-zero (if given).
  ViewFeatures describe(const cv::Mat& image, const cv::Mat& mask = cv::Mat()) const;
  /// G from target to current, matches, inliers and MPD; the inlier pairs into @p inliers if given.
  HomographyResult estimate(const ViewFeatures& target, const ViewFeatures& current,
                            Correspondences* inliers = nullptr) const;
  /// G from given correspondences (e.g. tracked points): robust fit, the same verification and MPD.
  /// @p inlier_mask (optional) receives the inlier flags.
  HomographyResult estimateFromPoints(const std::vector<cv::Point2f>& p_target,
                                      const std::vector<cv::Point2f>& p_current, cv::Size target_size,
                                      std::vector<unsigned char>* inlier_mask = nullptr) const;
  /// The checks alone on a given G and its inliers (status Ok or the first failing check); fills
  /// inlier_ratio, coverage, condition of @p result.
  void verify(const Eigen::Matrix3d& G, const std::vector<cv::Point2f>& target_inliers, cv::Size target_size,
              HomographyResult& result) const;

 private:
  HomographyParams params_;
};

}  // namespace pivot::vision
