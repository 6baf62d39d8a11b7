#pragma once
/// @file
/// The servo's per-frame vision against one target view (docs/method.md §target-tracking): a verified,
/// refined G from the target to each successive live frame, with its status.
///
///  - detection: features of the live frame matched against the target's (HomographyEstimator, with the
///    verification checks), on the first frame, every `redetect_every` frames, and whenever tracking degrades;
///  - tracking: between detections the previous frame's inlier points are tracked into the new frame
///    (pyramidal KLT with a forward–backward check); target points ↔ tracked points give G by the same robust
///    fit and checks;
///  - refinement: G is refined by direct alignment (DirectAligner) on the processed images (kept unrefined,
///    HomographyResult::refined false, when the refinement diverges on a G with many inliers; refused
///    (RefinementFailed) when it diverges on a weakly supported G);
///  - consistency: a G that moves the image corners by more than `max_frame_change` from the previous frame's
///    accepted estimate is `Inconsistent` (not used), unless the next estimate confirms it.
/// HomographyResult::servo_mpd_px is the MPD the servo uses (refined G); mpd_px stays the paper's.
///
/// Usage:
///   pivot::vision::TargetTracker tracker;                      // TrackerParams for options
///   tracker.setTarget(view.image, view.features);              // or setTarget(image): describes it
///   for each live processed frame:
///     const pivot::vision::HomographyResult h = tracker.update(processed.image);
///     if (h.ok()) servo_on(h.G, h.servo_mpd_px);
/// Not thread-safe: one tracker per live stream.

#include <pivot/vision/direct_alignment.hpp>
#include <pivot/vision/homography.hpp>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <vector>

namespace pivot::vision {

struct TrackerParams {
  HomographyParams homography;
  RefineParams refine;
  bool refine_enabled = true;
  /// A diverged refinement refuses the frame (RefinementFailed) when the feature G has fewer inliers than
  /// this; with at least this many the verified feature G is used unrefined (large viewpoint changes, where
  /// parallax defeats a single photometric homography). 0: never refuse; a huge value: always.
  int unrefined_min_inliers = 60;
  bool tracking_enabled = true;      ///< false: detect on every frame
  int redetect_every = 15;           ///< frames between detections while tracking holds
  int min_tracked = 25;              ///< fewer points surviving tracking → detect instead
  double min_tracked_fraction = 0.5; ///< fewer than this of the points tracked since the detection → detect
  /// After a refined estimate the tracked points are re-seeded: up to this many corners of the target
  /// (Shi–Tomasi, at least seed_min_distance_px apart) mapped by the refined G into the live frame. 0: keep
  /// tracking the inliers of the last detection (they decay and drift).
  int seed_points = 300;
  double seed_min_distance_px = 8.0;
  int klt_window_px = 21;
  int klt_levels = 3;
  double klt_max_fb_px = 1.0;        ///< forward–backward disagreement above this drops the point
  double max_frame_change = 0.04;    ///< × image diagonal: mean corner change from the previous estimate
  int consistency_frames = 3;        ///< the previous estimate counts only if at most this many frames old
};

class TargetTracker {
 public:
  explicit TargetTracker(const TrackerParams& params = {});
  const TrackerParams& params() const { return params_; }

  /// Sets the target view (a processed image) and its features (described with params().homography).
  /// @return false for an unusable image (no target then).
  bool setTarget(const cv::Mat& target, const ViewFeatures& features);
  /// Describes the target itself.
  bool setTarget(const cv::Mat& target);
  bool hasTarget() const { return has_target_; }
  /// Forget the live history (next update detects); the target stays.
  void reset();

  /// One live processed frame (same size as the target). Never throws.
  HomographyResult update(const cv::Mat& live);

  /// Counters since setTarget: frames, detections, tracked frames.
  int frames() const { return frames_; }
  int detections() const { return detections_; }
  int trackedFrames() const { return tracked_frames_; }

 private:
  HomographyResult detect(const cv::Mat& grey, Correspondences& inliers);
  HomographyResult track(const cv::Mat& grey, Correspondences& inliers);
  void finish(HomographyResult& result, const cv::Mat& live);
  void reseed(const Eigen::Matrix3d& G);

  TrackerParams params_;
  HomographyEstimator estimator_;
  HomographyEstimator tracked_estimator_;  // RANSAC instead of MAGSAC++ (nearly all tracked points are inliers)
  DirectAligner aligner_;
  ViewFeatures target_features_;
  std::vector<cv::Point2f> target_seeds_;  // corners of the target, re-seeded through the refined G
  cv::Size target_size_;
  bool has_target_ = false;

  // live history
  std::vector<cv::Mat> pyramid_, previous_pyramid_;  // KLT pyramids of this and the previous frame
  std::vector<cv::Point2f> forward_, backward_;       // KLT scratch, reused
  std::vector<unsigned char> status_f_, status_b_;
  std::vector<float> err_;
  std::vector<cv::Point2f> points_target_, points_live_;  // correspondences carried by tracking
  std::size_t points_at_detection_ = 0;
  int frames_since_detection_ = 0;
  bool have_previous_ = false;
  Eigen::Matrix3d previous_G_ = Eigen::Matrix3d::Identity();
  int previous_age_ = 1 << 20;  // frames since the last accepted estimate
  Eigen::Matrix3d candidate_G_ = Eigen::Matrix3d::Identity();
  bool have_candidate_ = false;
  bool force_detect_ = true;
  int frames_ = 0, detections_ = 0, tracked_frames_ = 0;
};

}  // namespace pivot::vision
