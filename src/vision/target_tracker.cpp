#include <pivot/vision/target_tracker.hpp>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include <algorithm>
#include <cmath>

namespace pivot::vision {
namespace {

bool toGrey(const cv::Mat& image, cv::Mat& grey) {
  if (image.empty() || image.depth() != CV_8U) return false;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  } else if (image.channels() == 1) {
    grey = image.clone();
  } else {
    return false;
  }
  return true;
}

}  // namespace

namespace {

/// Tracked correspondences are nearly all inliers: plain RANSAC stops after a few samples where MAGSAC++
/// scores every point at every iteration; the verification checks are the same.
HomographyParams trackedFitParams(HomographyParams params) {
  params.use_magsac = false;
  return params;
}

}  // namespace

TargetTracker::TargetTracker(const TrackerParams& params)
    : params_(params), estimator_(params.homography), tracked_estimator_(trackedFitParams(params.homography)),
      aligner_(params.refine) {}

bool TargetTracker::setTarget(const cv::Mat& target, const ViewFeatures& features) {
  has_target_ = false;
  reset();
  frames_ = detections_ = tracked_frames_ = 0;
  if (target.empty() || target.cols < 16 || target.rows < 16 || features.image_size != target.size()) return false;
  if (params_.refine_enabled && !aligner_.setTarget(target)) return false;
  target_seeds_.clear();
  if (params_.tracking_enabled && params_.refine_enabled && params_.seed_points > 0) {
    cv::Mat grey;
    if (!toGrey(target, grey)) return false;
    cv::goodFeaturesToTrack(grey, target_seeds_, params_.seed_points, 0.01, params_.seed_min_distance_px);
  }
  target_features_ = features;
  target_size_ = target.size();
  has_target_ = true;
  return true;
}

bool TargetTracker::setTarget(const cv::Mat& target) { return setTarget(target, estimator_.describe(target)); }

void TargetTracker::reset() {
  previous_pyramid_.clear();
  points_target_.clear();
  points_live_.clear();
  have_previous_ = false;
  previous_age_ = 1 << 20;
  have_candidate_ = false;
  force_detect_ = true;
  frames_since_detection_ = 0;
}

HomographyResult TargetTracker::detect(const cv::Mat& grey, Correspondences& inliers) {
  ++detections_;
  const ViewFeatures live = estimator_.describe(grey);
  inliers.target.clear();
  inliers.current.clear();
  return estimator_.estimate(target_features_, live, &inliers);
}

HomographyResult TargetTracker::track(const cv::Mat& grey, Correspondences& inliers) {
  HomographyResult result;
  result.status = HomographyStatus::TooFewMatches;
  inliers.target.clear();
  inliers.current.clear();
  const cv::Size window(params_.klt_window_px, params_.klt_window_px);
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03);
  // one pyramid per frame, kept for the next frame's backward pass
  cv::buildOpticalFlowPyramid(grey, pyramid_, window, params_.klt_levels);
  cv::calcOpticalFlowPyrLK(previous_pyramid_, pyramid_, points_live_, forward_, status_f_, err_, window,
                           params_.klt_levels, criteria);
  cv::calcOpticalFlowPyrLK(pyramid_, previous_pyramid_, forward_, backward_, status_b_, err_, window,
                           params_.klt_levels, criteria);
  std::vector<cv::Point2f> p_target, p_live;
  p_target.reserve(points_live_.size());
  p_live.reserve(points_live_.size());
  for (std::size_t i = 0; i < points_live_.size(); ++i) {
    if (!status_f_[i] || !status_b_[i]) continue;
    if (cv::norm(backward_[i] - points_live_[i]) > params_.klt_max_fb_px) continue;
    const cv::Point2f q = forward_[i];
    if (!(q.x >= 0 && q.y >= 0 && q.x < grey.cols && q.y < grey.rows)) continue;
    p_target.push_back(points_target_[i]);
    p_live.push_back(q);
  }
  if (p_target.size() < static_cast<std::size_t>(std::max(4, params_.min_tracked))) return result;
  std::vector<unsigned char> mask;
  result = tracked_estimator_.estimateFromPoints(p_target, p_live, target_size_, &mask);
  result.tracked = true;
  result.target_features = target_features_.descriptors.rows;
  if (!result.ok()) return result;
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (!mask[i]) continue;
    inliers.target.push_back(p_target[i]);
    inliers.current.push_back(p_live[i]);
  }
  return result;
}

void TargetTracker::reseed(const Eigen::Matrix3d& G) {
  points_target_.clear();
  points_live_.clear();
  const float margin = 2.0f;
  const auto w = static_cast<float>(target_size_.width), h = static_cast<float>(target_size_.height);
  for (const cv::Point2f& p : target_seeds_) {
    const double z = G(2, 0) * p.x + G(2, 1) * p.y + G(2, 2);
    if (!(z > 1e-9)) continue;
    const auto x = static_cast<float>((G(0, 0) * p.x + G(0, 1) * p.y + G(0, 2)) / z);
    const auto y = static_cast<float>((G(1, 0) * p.x + G(1, 1) * p.y + G(1, 2)) / z);
    if (!(x >= margin && y >= margin && x < w - margin && y < h - margin)) continue;
    points_target_.push_back(p);
    points_live_.emplace_back(x, y);
  }
}

void TargetTracker::finish(HomographyResult& result, const cv::Mat& live) {
  if (!result.ok()) return;
  if (params_.refine_enabled) {
    const RefineResult r = aligner_.refine(live, result.G);
    if (r.ok()) {
      result.G = r.G;
      result.refined = true;
    } else if (result.inliers < params_.unrefined_min_inliers) {
      result.status = HomographyStatus::RefinementFailed;
      return;
    }
  }
  result.servo_mpd_px = gridDisplacement(result.G, target_size_);
}

HomographyResult TargetTracker::update(const cv::Mat& live) {
  HomographyResult result;
  if (!has_target_) {
    result.status = HomographyStatus::NoTarget;
    return result;
  }
  if (live.size() != target_size_) {
    result.status = HomographyStatus::InvalidImage;
    return result;
  }
  try {
    cv::Mat grey;
    if (!toGrey(live, grey)) {
      result.status = HomographyStatus::InvalidImage;
      return result;
    }
    ++frames_;
    ++previous_age_;
    ++frames_since_detection_;
    // Track when there is a track; detect on schedule, when tracking failed or degraded, and after a failure.
    // The estimate with more inliers is used: a failed scheduled detection never drops a healthy track
    // (docs/method.md §target-tracking).
    HomographyResult tracked_result;
    Correspondences tracked_inliers;
    bool tracked = false;
    if (params_.tracking_enabled && !force_detect_ && have_previous_ && !points_live_.empty()) {
      tracked_result = track(grey, tracked_inliers);
      tracked = tracked_result.ok();
    } else if (params_.tracking_enabled) {
      cv::buildOpticalFlowPyramid(grey, pyramid_, cv::Size(params_.klt_window_px, params_.klt_window_px),
                                  params_.klt_levels);
    }
    const bool degraded = tracked && static_cast<double>(tracked_result.inliers) <
                                         params_.min_tracked_fraction * static_cast<double>(points_at_detection_);
    const bool scheduled = frames_since_detection_ >= params_.redetect_every;
    bool detected = false;
    Correspondences detected_inliers;
    if (!tracked || degraded || scheduled) {
      frames_since_detection_ = 0;
      HomographyResult d = detect(grey, detected_inliers);
      if (d.ok() && (!tracked || d.inliers >= tracked_result.inliers)) {
        result = d;
        detected = true;
      } else if (tracked) {
        result = tracked_result;
        // detection could not do better: the track's current support is the new reference for "degraded"
        points_at_detection_ = tracked_inliers.target.size();
      } else {
        result = d;
      }
    } else {
      result = tracked_result;
    }
    finish(result, live);
    Correspondences& kept = detected ? detected_inliers : tracked_inliers;
    if (result.ok()) {
      if (result.refined && !target_seeds_.empty()) {
        reseed(result.G);  // drift-free: the refined G was aligned to the target itself
      } else {
        points_target_ = std::move(kept.target);
        points_live_ = std::move(kept.current);
      }
      if (detected) points_at_detection_ = points_target_.size();
      if (!detected) ++tracked_frames_;
    }

    // consistency with the previous frame's accepted estimate (docs/method.md §target-tracking)
    if (result.ok()) {
      const double diagonal = std::hypot(target_size_.width, target_size_.height);
      const double limit = params_.max_frame_change * diagonal;
      const bool recent = previous_age_ <= params_.consistency_frames;
      if (recent && cornerDistance(result.G, previous_G_, target_size_) > limit) {
        const bool confirmed = have_candidate_ && cornerDistance(result.G, candidate_G_, target_size_) <= limit;
        if (!confirmed) {
          candidate_G_ = result.G;
          have_candidate_ = true;
          result.status = HomographyStatus::Inconsistent;
        }
      }
    }
    if (result.ok()) {
      previous_G_ = result.G;
      previous_age_ = 0;
      have_candidate_ = false;
      force_detect_ = false;
    } else {
      force_detect_ = true;  // a failed or inconsistent frame: detect on the next one
      if (result.status != HomographyStatus::Inconsistent) have_candidate_ = false;
    }
    std::swap(previous_pyramid_, pyramid_);
    have_previous_ = params_.tracking_enabled;
  } catch (const cv::Exception&) {
    result = HomographyResult{};
    result.status = HomographyStatus::Degenerate;
    force_detect_ = true;
  } catch (const std::bad_alloc&) {
    result = HomographyResult{};
    result.status = HomographyStatus::Degenerate;
    force_detect_ = true;
  }
  return result;
}

}  // namespace pivot::vision
