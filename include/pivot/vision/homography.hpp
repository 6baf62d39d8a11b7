#pragma once
/// @file
/// Feature-based homography between a stored (target) view and the live (current) view, and the mean
/// pairwise distance (MPD) of the inlier matches (paper §Processing Pipeline; reference §2.1).
/// Never throws on the per-frame path: every failure is a status.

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
  int min_inliers = 8;               ///< fewer inliers → TooFewInliers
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
  Degenerate,       ///< G singular, non-finite or wildly non-rigid
  DetectorMismatch, ///< target and current features from different detectors
};
const char* toString(HomographyStatus status);

struct HomographyResult {
  HomographyStatus status = HomographyStatus::InvalidImage;
  Eigen::Matrix3d G = Eigen::Matrix3d::Identity();  ///< target pixels → current pixels, G(2,2) = 1
  int target_features = 0;
  int current_features = 0;
  int matches = 0;      ///< after the ratio test
  int inliers = 0;
  double mpd_px = 0.0;      ///< mean ‖p_target − p_current‖ over inliers (pixels of the given images)
  double mpd_std_px = 0.0;
  bool ok() const { return status == HomographyStatus::Ok; }
};

class HomographyEstimator {
 public:
  explicit HomographyEstimator(const HomographyParams& params = {});
  const HomographyParams& params() const { return params_; }

  /// Detects and describes features of a BGR or grey image, only where @p mask is non-zero (if given).
  ViewFeatures describe(const cv::Mat& image, const cv::Mat& mask = cv::Mat()) const;
  /// G from target to current, matches, inliers and MPD.
  HomographyResult estimate(const ViewFeatures& target, const ViewFeatures& current) const;

 private:
  HomographyParams params_;
};

}  // namespace pivot::vision
