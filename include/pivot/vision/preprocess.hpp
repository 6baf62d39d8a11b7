#pragma once
/// @file
/// One call from a raw endoscope frame to the working image of the servo (paper §Processing Pipeline;
/// docs/method.md §pipeline): undistort → field-of-view circle (tracked, illumination fallback) → largest 4:3 rectangle
/// inside it → rescale to 320×240, with the matching intrinsics K′. Remap tables are computed once in the
/// constructor; per frame only a reduced copy (for the circle) and the crop itself are remapped.
///
/// Usage:
///   pivot::vision::Preprocessor pre(camera);                    // once; PreprocessParams for options
///   pivot::vision::ProcessedFrame frame;
///   if (pre.process(raw_bgr, frame) == pivot::vision::PreprocessStatus::Ok)
///     use(frame.image, frame.K);                                // 320×240 BGR, K′ of that image
/// Not thread-safe (the circle tracker is state); one Preprocessor per camera stream.

#include <pivot/vision/camera_model.hpp>
#include <pivot/vision/fov_circle.hpp>
#include <pivot/vision/undistort.hpp>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace pivot::vision {

/// CircleParams with working_max_dim = 360: the per-frame setting (~4 ms instead of ~170 ms at 1080²).
inline CircleParams perFrameCircleParams() {
  CircleParams params;
  params.working_max_dim = 360;
  return params;
}

struct PreprocessParams {
  bool undistort = true;          ///< false: the raw image is taken as undistorted (K used as is)
  double alpha = 1.0;             ///< new-camera-matrix free scaling (the authors used 1)
  CircleParams circle = perFrameCircleParams();  ///< detector and tracker (reduced resolution per frame)
  double margin_px = 10.0;        ///< safety margin inside the circle, pixels of the undistorted image
  double aspect = 4.0 / 3.0;      ///< width / height of the crop
  cv::Size output_size{320, 240}; ///< working image (width, height)
};

enum class PreprocessStatus {
  Ok = 0,
  InvalidImage,    ///< empty, not 8-bit 1 or 3 channels
  SizeMismatch,    ///< not the camera's size
  NoCircle,        ///< no field-of-view circle accepted so far
  CropTooSmall,    ///< the rectangle inside the circle is degenerate
};
const char* toString(PreprocessStatus status);

struct ProcessedFrame {
  cv::Mat image;                                   ///< output_size, same channel count as the input
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity(); ///< K′ of image
  Eigen::Matrix3d K_undistorted = Eigen::Matrix3d::Identity();  ///< K of the undistorted full frame
  Circle circle;              ///< used circle, pixels of the undistorted full frame
  CircleStatus circle_status = CircleStatus::NoCircleYet;
  double illumination = 0.0;  ///< of this frame's detection
  cv::Rect crop;              ///< in the undistorted full frame
};

class Preprocessor {
 public:
  /// @throws std::invalid_argument for an invalid camera or parameters (construction only)
  explicit Preprocessor(const CameraModel& camera, const PreprocessParams& params = {});

  /// Never throws. On failure @p out keeps its previous image.
  PreprocessStatus process(const cv::Mat& raw, ProcessedFrame& out);
  /// Forget the tracked circle (e.g. after a scope change).
  void reset() { tracker_.reset(); }

  const PreprocessParams& params() const { return params_; }
  const CameraModel& camera() const { return camera_; }
  /// K of the undistorted full frame.
  const Eigen::Matrix3d& undistortedK() const { return undistorter_.newCameraMatrix(); }

 private:
  CameraModel camera_;
  PreprocessParams params_;
  Undistorter undistorter_;  // full resolution, only the crop is remapped
  Undistorter detection_;    // reduced copy for the circle detector
  double detection_scale_ = 1.0;
  CircleTracker tracker_;
  cv::Mat small_, crop_;     // reused buffers
};

}  // namespace pivot::vision
