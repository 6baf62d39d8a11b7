#pragma once
/// @file
/// Undistortion with remap tables computed once per camera (never per frame; the authors called
/// cv::undistort, which rebuilds them every frame — docs/method.md §pipeline). Can remap only a region of the
/// output, so a crop costs only its own pixels.
///
/// Usage:
///   const pivot::vision::Undistorter undistorter(camera, /*alpha=*/1.0);
///   cv::Mat rectified;  undistorter.undistort(raw, rectified);
///   undistorter.undistortRegion(raw, crop_rect, crop);          // only the crop
///   undistorter.newCameraMatrix();                              // K of the undistorted image
///   const pivot::vision::Distorter lens(camera, K_ideal, ideal.size());  // the inverse: ideal → raw
///   lens.distort(ideal, raw);                                   // what the real lens would record

#include <pivot/vision/camera_model.hpp>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace pivot::vision {

class Undistorter {
 public:
  Undistorter() = default;
  /// @param alpha        getOptimalNewCameraMatrix free scaling: 0 = only valid pixels, 1 = all source pixels
  /// @param output_scale the undistorted image is (width, height) × output_scale, its K scaled to match
  ///                     (a reduced copy for the field-of-view detector costs little)
  /// @throws std::invalid_argument for an invalid camera or parameters
  explicit Undistorter(const CameraModel& camera, double alpha = 1.0, double output_scale = 1.0);

  bool empty() const { return map1_.empty(); }
  cv::Size inputSize() const { return input_size_; }
  cv::Size outputSize() const { return output_size_; }
  /// K of the undistorted image (pixels of outputSize()).
  const Eigen::Matrix3d& newCameraMatrix() const { return K_new_; }

  /// Whole image. Returns false (and leaves @p dst empty) when @p src is not of inputSize().
  bool undistort(const cv::Mat& src, cv::Mat& dst) const;
  /// Only @p roi (output pixels, clipped to the output) of the undistorted image.
  bool undistortRegion(const cv::Mat& src, const cv::Rect& roi, cv::Mat& dst) const;

 private:
  cv::Size input_size_, output_size_;
  Eigen::Matrix3d K_new_ = Eigen::Matrix3d::Identity();
  cv::Mat map1_, map2_;  // CV_16SC2 + CV_16UC1 fixed-point tables (fastest remap)
};

/// The inverse of Undistorter: renders the raw (distorted) frame a camera with @p camera's K and D records
/// of an ideal pinhole image with intrinsics @p K_ideal. Tables computed once. For simulation and tests.
class Distorter {
 public:
  Distorter() = default;
  /// @throws std::invalid_argument for an invalid camera
  Distorter(const CameraModel& camera, const Eigen::Matrix3d& K_ideal, cv::Size ideal_size);
  /// Returns false (and leaves @p raw empty) when @p ideal is not of the ideal size.
  bool distort(const cv::Mat& ideal, cv::Mat& raw) const;

 private:
  cv::Size ideal_size_;
  cv::Mat map_x_, map_y_;
};

}  // namespace pivot::vision
