#pragma once
/// @file
/// Chessboard calibration as ROS camera_calibration does it (docs/method.md §real-data): inner corners found on a copy
/// downscaled to about 640 px, refined with cornerSubPix at full resolution, calibrateCamera with k3 fixed.
///
/// Usage:
///   pivot::vision::CalibrationParams params;  params.pattern = {9, 6};  params.square_m = 0.0245;
///   const auto files = pivot::vision::listImages("data/calib/");        // a folder or a glob
///   const pivot::vision::CalibrationResult result = pivot::vision::calibrateChessboard(files, params);
///   pivot::vision::saveCameraInfo(result.camera, "camera.yaml");

#include <pivot/vision/camera_model.hpp>

#include <opencv2/core.hpp>

#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace pivot::vision {

/// Thrown when calibration cannot run: no images, unreadable images only, mixed sizes, too few views.
struct CalibrationError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct CalibrationParams {
  cv::Size pattern{9, 6};      ///< inner corners (columns, rows)
  double square_m = 0.0245;    ///< edge of one square, metres
  int detection_max_dim = 640; ///< corners are searched on a copy whose larger side is at most this
  bool fix_k3 = true;          ///< without it the fit is unstable on endoscope images (docs/method.md §real-data)
  int min_views = 5;           ///< fewer views with the pattern → CalibrationError
  std::string camera_name = "camera";
};

/// Called after each image: index (0-based), total, file, whether the pattern was found.
using CalibrationProgress = std::function<void(std::size_t, std::size_t, const std::string&, bool)>;

struct CalibrationResult {
  CameraModel camera;
  double rms_px = 0.0;                 ///< RMS reprojection error over all used corners
  std::vector<std::string> used;       ///< files whose pattern was found and used
  std::vector<std::string> rejected;   ///< files without the pattern or unreadable
  std::vector<double> view_rms_px;     ///< per used view
};

/// Files of a folder (sorted; png, jpg, jpeg, bmp, tif, tiff) or of a glob pattern (`*`, `?` in the file name).
/// @throws CalibrationError when nothing matches.
std::vector<std::string> listImages(const std::string& dir_or_glob);

/// Inner corners of @p pattern in a grey or BGR image (full-resolution pixel coordinates), or nullopt.
std::optional<std::vector<cv::Point2f>> findChessboard(const cv::Mat& image, cv::Size pattern,
                                                       int detection_max_dim = 640);

/// @throws CalibrationError
CalibrationResult calibrateChessboard(const std::vector<std::string>& files, const CalibrationParams& params,
                                      const CalibrationProgress& progress = {});

}  // namespace pivot::vision
