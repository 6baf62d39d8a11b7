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

TargetTracker::TargetTracker(const TrackerParams& params)
    : params_(params), estimator_(params.homography), aligner_(params.refine) {}

bool TargetTracker::setTarget(const cv::Mat& target, const ViewFeatures& features) {
  has_target_ = false;
  reset();
  frames_ = detections_ = tracked_frames_ = 0;
  if (target.empty() || target.cols < 16 || target.rows < 16 || features.image_size != target.size()) return false;
  if (params_.refine_enabled && !aligner_.setTarget(target)) return false;
  target_features_ = features;
  target_size_ = target.size();
  has_target_ = true;
  return true;
}

bool TargetTracker::setTarget(const cv::Mat& target) { return setTarget(target, estimator_.describe(target)); }

void TargetTracker::reset() {
  previous_grey_.release();
  points_target_.clear();
  points_live_.clear();
  have_previous_ = false;
  previous_age_ = 1 << 20;
  have_candidate_ = false;
  force_detect_ = true;
  frames_since_detection_ = 0;
}

HomographyResult TargetTracker::detect(const cv::Mat& grey) {
  ++detections_;
  frames_since_detection_ = 0;
  const ViewFeatures live = estimator_.describe(grey);
  Correspondences inliers;
  HomographyResult result = estimator_.estimate(target_features_, live, &inliers);
  points_target_.clear();
  points_live_.clear();
  if (!result.ok()) return result;
  points_target_ = std::move(inliers.target);
  points_live_ = std::move(inliers.current);
  points_at_detection_ = points_target_.size();
  return result;
}

HomographyResult TargetTracker::track(const cv::Mat& grey) {
  HomographyResult result;
  result.status = HomographyStatus::TooFewMatches;
  std::vector<cv::Point2f> forward, backward;
  std::vector<unsigned char> status_f, status_b;
  std::vector<float> err;
  const cv::Size window(params_.klt_window_px, params_.klt_window_px);
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03);
  cv::calcOpticalFlowPyrLK(previous_grey_, grey, points_live_, forward, status_f, err, window, params_.klt_levels, criteria);
  cv::calcOpticalFlowPyrLK(grey, previous_grey_, forward, backward, status_b, err, window, params_.klt_levels, criteria);
  std::vector<cv::Point2f> p_target, p_live;
  for (std::size_t i = 0; i < points_live_.size(); ++i) {
    if (!status_f[i] || !status_b[i]) continue;
    if (cv::norm(backward[i] - points_live_[i]) > params_.klt_max_fb_px) continue;
    const cv::Point2f q = forward[i];
    if (!(q.x >= 0 && q.y >= 0 && q.x < grey.cols && q.y < grey.rows)) continue;
    p_target.push_back(points_target_[i]);
    p_live.push_back(q);
  }
  const auto survivors = static_cast<double>(p_target.size());
  if (p_target.size() < static_cast<std::size_t>(std::max(4, params_.min_tracked)) ||
      survivors < params_.min_tracked_fraction * static_cast<double>(points_at_detection_)) {
    return result;
  }
  std::vector<unsigned char> inliers;
  result = estimator_.estimateFromPoints(p_target, p_live, target_size_, &inliers);
  result.tracked = true;
  result.target_features = target_features_.descriptors.rows;
  if (!result.ok()) return result;
  points_target_.clear();
  points_live_.clear();
  for (std::size_t i = 0; i < inliers.size(); ++i) {
    if (!inliers[i]) continue;
    points_target_.push_back(p_target[i]);
    points_live_.push_back(p_live[i]);
  }
  return result;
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
    bool tracked = false;
    if (params_.tracking_enabled && !force_detect_ && have_previous_ && !points_live_.empty() &&
        frames_since_detection_ < params_.redetect_every) {
      result = track(grey);
      tracked = result.ok();
    }
    if (!tracked) result = detect(grey);
    finish(result, live);
    if (tracked && result.ok()) ++tracked_frames_;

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
    previous_grey_ = grey;
    have_previous_ = true;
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
