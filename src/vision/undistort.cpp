#include <pivot/vision/undistort.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace pivot::vision {

Undistorter::Undistorter(const CameraModel& camera, double alpha, double output_scale) {
  if (!camera.valid()) throw std::invalid_argument("Undistorter: invalid camera model");
  if (!(alpha >= 0.0 && alpha <= 1.0)) throw std::invalid_argument("Undistorter: alpha must be in [0, 1]");
  if (!(output_scale > 0.0 && output_scale <= 4.0)) throw std::invalid_argument("Undistorter: bad output_scale");
  input_size_ = camera.size();
  const cv::Mat K = camera.cvK(), D = camera.cvD();
  cv::Mat K_new = cv::getOptimalNewCameraMatrix(K, D, input_size_, alpha, input_size_);
  output_size_ = cv::Size(std::max(1, static_cast<int>(std::lround(input_size_.width * output_scale))),
                          std::max(1, static_cast<int>(std::lround(input_size_.height * output_scale))));
  // Scale K_new to the reduced output with the pixel-centre convention x' = (x + 0.5)·s − 0.5.
  const double sx = static_cast<double>(output_size_.width) / input_size_.width;
  const double sy = static_cast<double>(output_size_.height) / input_size_.height;
  K_new.at<double>(0, 0) *= sx;
  K_new.at<double>(0, 2) = (K_new.at<double>(0, 2) + 0.5) * sx - 0.5;
  K_new.at<double>(1, 1) *= sy;
  K_new.at<double>(1, 2) = (K_new.at<double>(1, 2) + 0.5) * sy - 0.5;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K_new_(r, c) = K_new.at<double>(r, c);
  cv::initUndistortRectifyMap(K, D, cv::Mat(), K_new, output_size_, CV_16SC2, map1_, map2_);
}

bool Undistorter::undistort(const cv::Mat& src, cv::Mat& dst) const {
  return undistortRegion(src, cv::Rect(cv::Point(0, 0), output_size_), dst);
}

bool Undistorter::undistortRegion(const cv::Mat& src, const cv::Rect& roi, cv::Mat& dst) const {
  const cv::Rect clipped = roi & cv::Rect(cv::Point(0, 0), output_size_);
  if (empty() || src.empty() || src.size() != input_size_ || clipped.empty()) {
    dst.release();
    return false;
  }
  try {
    cv::remap(src, dst, map1_(clipped), map2_(clipped), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  } catch (const cv::Exception&) {
    dst.release();
    return false;
  }
  return true;
}

Distorter::Distorter(const CameraModel& camera, const Eigen::Matrix3d& K_ideal, cv::Size ideal_size)
    : ideal_size_(ideal_size) {
  if (!camera.valid() || ideal_size.empty() || !K_ideal.allFinite()) {
    throw std::invalid_argument("Distorter: invalid camera model or ideal image");
  }
  // For every raw pixel: its undistorted normalised ray (cv::undistortPoints inverts D iteratively),
  // then its position in the ideal image.
  std::vector<cv::Point2f> raw_pixels;
  raw_pixels.reserve(static_cast<std::size_t>(camera.width) * static_cast<std::size_t>(camera.height));
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) raw_pixels.emplace_back(static_cast<float>(x), static_cast<float>(y));
  std::vector<cv::Point2f> rays;
  cv::undistortPoints(raw_pixels, rays, camera.cvK(), camera.cvD(), cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 1e-6));
  map_x_.create(camera.height, camera.width, CV_32F);
  map_y_.create(camera.height, camera.width, CV_32F);
  for (int y = 0; y < camera.height; ++y) {
    auto* mx = map_x_.ptr<float>(y);
    auto* my = map_y_.ptr<float>(y);
    for (int x = 0; x < camera.width; ++x) {
      const cv::Point2f& r = rays[static_cast<std::size_t>(y) * static_cast<std::size_t>(camera.width) + static_cast<std::size_t>(x)];
      mx[x] = static_cast<float>(K_ideal(0, 0) * r.x + K_ideal(0, 1) * r.y + K_ideal(0, 2));
      my[x] = static_cast<float>(K_ideal(1, 1) * r.y + K_ideal(1, 2));
    }
  }
}

bool Distorter::distort(const cv::Mat& ideal, cv::Mat& raw) const {
  if (map_x_.empty() || ideal.empty() || ideal.size() != ideal_size_) {
    raw.release();
    return false;
  }
  try {
    cv::remap(ideal, raw, map_x_, map_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  } catch (const cv::Exception&) {
    raw.release();
    return false;
  }
  return true;
}

}  // namespace pivot::vision
