#include <pivot/vision/preprocess.hpp>

#include <pivot/vision/crop.hpp>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pivot::vision {
namespace {

CircleParams detectionParams(const CircleParams& params, double scale) {
  // The reduced copy is made by the undistorter, so the detector runs at its size; the bilateral
  // filter's spatial parameters shrink with it.
  CircleParams p = params;
  p.bilateral_diameter = std::max(3, static_cast<int>(std::lround(params.bilateral_diameter * scale)));
  p.sigma_space = std::max(1.0, params.sigma_space * scale);
  p.working_max_dim = 0;
  return p;
}

double detectionScale(const CameraModel& camera, const CircleParams& params) {
  const int larger = std::max(camera.width, camera.height);
  if (params.working_max_dim <= 0 || larger <= params.working_max_dim) return 1.0;
  return static_cast<double>(params.working_max_dim) / larger;
}

}  // namespace

const char* toString(PreprocessStatus status) {
  switch (status) {
    case PreprocessStatus::Ok: return "ok";
    case PreprocessStatus::InvalidImage: return "invalid_image";
    case PreprocessStatus::SizeMismatch: return "size_mismatch";
    case PreprocessStatus::NoCircle: return "no_circle";
    case PreprocessStatus::CropTooSmall: return "crop_too_small";
  }
  return "unknown";
}

Preprocessor::Preprocessor(const CameraModel& camera, const PreprocessParams& params)
    : camera_(camera), params_(params) {
  if (!camera.valid()) throw std::invalid_argument("Preprocessor: invalid camera model");
  if (params.output_size.width < 8 || params.output_size.height < 8) {
    throw std::invalid_argument("Preprocessor: output size must be at least 8×8");
  }
  if (!(params.aspect > 0.0) || !(params.margin_px >= 0.0)) {
    throw std::invalid_argument("Preprocessor: aspect must be positive and margin non-negative");
  }
  detection_scale_ = detectionScale(camera, params.circle);
  if (params.undistort) {
    undistorter_ = Undistorter(camera, params.alpha, 1.0);
    detection_ = Undistorter(camera, params.alpha, detection_scale_);
    // The reduced copy's size is rounded; use its exact scale.
    detection_scale_ = static_cast<double>(detection_.outputSize().width) / camera.width;
  } else if (detection_scale_ < 1.0) {
    const int w = std::max(1, static_cast<int>(std::lround(camera.width * detection_scale_)));
    detection_scale_ = static_cast<double>(w) / camera.width;
  }
  tracker_ = CircleTracker(detectionParams(params.circle, detection_scale_));
}

PreprocessStatus Preprocessor::process(const cv::Mat& raw, ProcessedFrame& out) {
  if (raw.empty() || raw.depth() != CV_8U || (raw.channels() != 1 && raw.channels() != 3)) {
    return PreprocessStatus::InvalidImage;
  }
  if (raw.size() != camera_.size()) return PreprocessStatus::SizeMismatch;
  try {
    // 1. a reduced undistorted copy for the field-of-view circle (tables computed once)
    if (params_.undistort) {
      if (!detection_.undistort(raw, small_)) return PreprocessStatus::InvalidImage;
    } else if (detection_scale_ < 1.0) {
      cv::resize(raw, small_, cv::Size(), detection_scale_, detection_scale_, cv::INTER_AREA);
    } else {
      small_ = raw;
    }
    const CircleUpdate update = tracker_.update(small_);
    out.circle_status = update.status;
    out.illumination = update.detection.illumination;
    if (update.status == CircleStatus::NoCircleYet) return PreprocessStatus::NoCircle;
    const double s = params_.undistort ? detection_scale_ : (detection_scale_ < 1.0 ? detection_scale_ : 1.0);
    Circle circle;
    circle.center_x = (update.circle.center_x + 0.5) / s - 0.5;
    circle.center_y = (update.circle.center_y + 0.5) / s - 0.5;
    circle.radius = update.circle.radius / s;

    // 2. the largest rectangle inside it; 3. undistort only that rectangle; 4. rescale
    const cv::Rect crop = maxRectangleInCircle(camera_.size(), circle, params_.margin_px, params_.aspect);
    if (crop.width < 8 || crop.height < 8) return PreprocessStatus::CropTooSmall;
    const Eigen::Matrix3d& K_full = params_.undistort ? undistorter_.newCameraMatrix() : camera_.K;
    if (params_.undistort) {
      if (!undistorter_.undistortRegion(raw, crop, crop_)) return PreprocessStatus::InvalidImage;
    } else {
      crop_ = raw(crop);
    }
    const bool shrinking = crop.width > params_.output_size.width || crop.height > params_.output_size.height;
    cv::resize(crop_, out.image, params_.output_size, 0, 0, shrinking ? cv::INTER_AREA : cv::INTER_LINEAR);
    out.K = cropAndScaleIntrinsics(K_full, crop, params_.output_size);
    out.K_undistorted = K_full;
    out.circle = circle;
    out.crop = crop;
    return PreprocessStatus::Ok;
  } catch (const cv::Exception&) {
    return PreprocessStatus::InvalidImage;
  } catch (const std::bad_alloc&) {
    return PreprocessStatus::InvalidImage;
  }
}

}  // namespace pivot::vision
