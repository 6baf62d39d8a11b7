#pragma once
/// @file
/// Pinhole camera with plumb_bob distortion, and ROS `camera_info` YAML I/O in exactly the layout of
/// ROS camera_calibration's ost.yaml (image_width, image_height, camera_name, camera_matrix,
/// distortion_model, distortion_coefficients, rectification_matrix, projection_matrix).
///
/// Usage:
///   const pivot::vision::CameraModel camera = pivot::vision::loadCameraInfo("ost.yaml");   // throws
///   camera.K;  camera.D;  camera.width;  camera.height;
///   pivot::vision::saveCameraInfo(camera, "camera.yaml");                                 // throws

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <stdexcept>
#include <string>

namespace pivot::vision {

using Vector5d = Eigen::Matrix<double, 5, 1>;
using Matrix34d = Eigen::Matrix<double, 3, 4>;

/// Thrown by the YAML I/O (missing file, malformed YAML, missing or mis-sized field).
struct CameraInfoError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct CameraModel {
  int width = 0;   ///< pixels
  int height = 0;  ///< pixels
  std::string camera_name = "camera";
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  ///< [fx 0 cx; 0 fy cy; 0 0 1], pixels
  Vector5d D = Vector5d::Zero();                    ///< plumb_bob: k1 k2 p1 p2 k3
  std::string distortion_model = "plumb_bob";
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< rectification (identity for a monocular camera)
  Matrix34d P = Matrix34d::Zero();                  ///< projection; ROS: K of the alpha = 0 rectified image

  cv::Size size() const { return {width, height}; }
  double fx() const { return K(0, 0); }
  double fy() const { return K(1, 1); }
  double cx() const { return K(0, 2); }
  double cy() const { return K(1, 2); }
  cv::Mat cvK() const;  ///< 3×3 CV_64F copy of K
  cv::Mat cvD() const;  ///< 1×5 CV_64F copy of D
  /// true when the sizes are positive and K is finite with positive focal lengths.
  bool valid() const;
};

/// A model from K, D and size; P is set as ROS does (alpha = 0 optimal new camera matrix).
CameraModel makeCameraModel(const Eigen::Matrix3d& K, const Vector5d& D, cv::Size size,
                            const std::string& camera_name = "camera");

/// @throws CameraInfoError
CameraModel loadCameraInfo(const std::string& path);
/// @throws CameraInfoError
CameraModel parseCameraInfo(const std::string& yaml_text);
/// The ost.yaml text of @p camera.
std::string formatCameraInfo(const CameraModel& camera);
/// @throws CameraInfoError when the file cannot be written.
void saveCameraInfo(const CameraModel& camera, const std::string& path);

}  // namespace pivot::vision
