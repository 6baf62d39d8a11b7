#include <pivot/vision/calibration.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fnmatch.h>

namespace pivot::vision {
namespace fs = std::filesystem;

namespace {

bool isImageFile(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" || ext == ".tiff" ||
         ext == ".pgm" || ext == ".ppm";
}

}  // namespace

std::vector<std::string> listImages(const std::string& dir_or_glob) {
  std::vector<std::string> files;
  std::error_code ec;
  if (fs::is_directory(dir_or_glob, ec)) {
    for (const auto& entry : fs::directory_iterator(dir_or_glob, ec)) {
      if (entry.is_regular_file() && isImageFile(entry.path())) files.push_back(entry.path().string());
    }
  } else if (dir_or_glob.find_first_of("*?[") != std::string::npos) {
    const fs::path pattern(dir_or_glob);
    const fs::path dir = pattern.has_parent_path() ? pattern.parent_path() : fs::path(".");
    const std::string name_pattern = pattern.filename().string();
    if (fs::is_directory(dir, ec)) {
      for (const auto& entry : fs::directory_iterator(dir, ec)) {
        if (entry.is_regular_file() && fnmatch(name_pattern.c_str(), entry.path().filename().c_str(), 0) == 0) {
          files.push_back(entry.path().string());
        }
      }
    }
  } else if (fs::is_regular_file(dir_or_glob, ec)) {
    files.push_back(dir_or_glob);
  }
  if (files.empty()) throw CalibrationError("no images found at '" + dir_or_glob + "'");
  std::sort(files.begin(), files.end());
  return files;
}

std::optional<std::vector<cv::Point2f>> findChessboard(const cv::Mat& image, cv::Size pattern,
                                                       int detection_max_dim) {
  if (image.empty() || image.depth() != CV_8U || pattern.width < 2 || pattern.height < 2) return std::nullopt;
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 1) {
    grey = image;
  } else {
    return std::nullopt;
  }
  // As ROS camera_calibration: search on a copy of about detection_max_dim × (3/4 of it) pixels of area,
  // refine there with a window of half the corner spacing, then refine at full resolution with a window
  // of the scale factor.
  const double area_scale =
      detection_max_dim > 0 ? std::sqrt(static_cast<double>(grey.cols) * grey.rows /
                                        (static_cast<double>(detection_max_dim) * detection_max_dim * 0.75))
                            : 1.0;
  const double scale = std::max(1.0, area_scale);
  cv::Mat small;
  if (scale > 1.0) {
    cv::resize(grey, small, cv::Size(static_cast<int>(std::lround(grey.cols / scale)),
                                      static_cast<int>(std::lround(grey.rows / scale))), 0, 0, cv::INTER_LINEAR);
  } else {
    small = grey;
  }
  std::vector<cv::Point2f> corners;
  const bool found = cv::findChessboardCorners(small, pattern, corners,
                                               cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
  if (!found || corners.size() != static_cast<std::size_t>(pattern.area())) return std::nullopt;
  double min_distance = 1e9;
  for (int r = 0; r < pattern.height; ++r) {
    for (int c = 0; c < pattern.width; ++c) {
      const cv::Point2f& p = corners[static_cast<std::size_t>(r * pattern.width + c)];
      if (c + 1 < pattern.width) {
        min_distance = std::min(min_distance, cv::norm(p - corners[static_cast<std::size_t>(r * pattern.width + c + 1)]));
      }
      if (r + 1 < pattern.height) {
        min_distance = std::min(min_distance, cv::norm(p - corners[static_cast<std::size_t>((r + 1) * pattern.width + c)]));
      }
    }
  }
  const cv::TermCriteria criteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.1);
  const int radius = std::max(1, static_cast<int>(std::ceil(0.5 * min_distance)));
  cv::cornerSubPix(small, corners, cv::Size(radius, radius), cv::Size(-1, -1), criteria);
  if (scale > 1.0) {
    const float sx = static_cast<float>(static_cast<double>(grey.cols) / small.cols);
    const float sy = static_cast<float>(static_cast<double>(grey.rows) / small.rows);
    for (auto& p : corners) p = cv::Point2f(p.x * sx, p.y * sy);
    const int full_radius = static_cast<int>(std::ceil(scale));
    cv::cornerSubPix(grey, corners, cv::Size(full_radius, full_radius), cv::Size(-1, -1), criteria);
  }
  return corners;
}

CalibrationResult calibrateChessboard(const std::vector<std::string>& files, const CalibrationParams& params,
                                      const CalibrationProgress& progress) {
  if (files.empty()) throw CalibrationError("no images given");
  if (params.pattern.width < 2 || params.pattern.height < 2) throw CalibrationError("pattern must be at least 2×2");
  if (!(params.square_m > 0.0)) throw CalibrationError("square size must be positive");

  std::vector<cv::Point3f> board;
  for (int r = 0; r < params.pattern.height; ++r)
    for (int c = 0; c < params.pattern.width; ++c)
      board.emplace_back(static_cast<float>(c * params.square_m), static_cast<float>(r * params.square_m), 0.0f);

  CalibrationResult result;
  std::vector<std::vector<cv::Point2f>> image_points;
  cv::Size size;
  for (std::size_t i = 0; i < files.size(); ++i) {
    const cv::Mat image = cv::imread(files[i], cv::IMREAD_GRAYSCALE);
    bool found = false;
    if (!image.empty()) {
      if (size.empty()) size = image.size();
      if (image.size() == size) {
        if (auto corners = findChessboard(image, params.pattern, params.detection_max_dim)) {
          image_points.push_back(std::move(*corners));
          result.used.push_back(files[i]);
          found = true;
        }
      }
    }
    if (!found) result.rejected.push_back(files[i]);
    if (progress) progress(i, files.size(), files[i], found);
  }
  if (size.empty()) throw CalibrationError("none of the " + std::to_string(files.size()) + " images could be read");
  if (static_cast<int>(image_points.size()) < params.min_views) {
    throw CalibrationError("pattern " + std::to_string(params.pattern.width) + "x" +
                           std::to_string(params.pattern.height) + " found in " + std::to_string(image_points.size()) +
                           " of " + std::to_string(files.size()) + " images; need at least " +
                           std::to_string(params.min_views));
  }

  const std::vector<std::vector<cv::Point3f>> object_points(image_points.size(), board);
  cv::Mat K, D;
  std::vector<cv::Mat> rvecs, tvecs;
  const int flags = params.fix_k3 ? cv::CALIB_FIX_K3 : 0;
  try {
    result.rms_px = cv::calibrateCamera(object_points, image_points, size, K, D, rvecs, tvecs, flags);
  } catch (const cv::Exception& e) {
    throw CalibrationError(std::string("calibrateCamera failed: ") + e.what());
  }
  for (std::size_t v = 0; v < image_points.size(); ++v) {
    std::vector<cv::Point2f> projected;
    cv::projectPoints(board, rvecs[v], tvecs[v], K, D, projected);
    double sum = 0.0;
    for (std::size_t j = 0; j < projected.size(); ++j) {
      const cv::Point2f d = projected[j] - image_points[v][j];
      sum += d.dot(d);
    }
    result.view_rms_px.push_back(std::sqrt(sum / static_cast<double>(projected.size())));
  }
  Eigen::Matrix3d K_e;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K_e(r, c) = K.at<double>(r, c);
  Vector5d D_e = Vector5d::Zero();
  for (int i = 0; i < std::min(5, static_cast<int>(D.total())); ++i) D_e[i] = D.at<double>(i);
  result.camera = makeCameraModel(K_e, D_e, size, params.camera_name);
  return result;
}

}  // namespace pivot::vision
