#include <pivot/vision/undistort.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <stdexcept>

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

}  // namespace pivot::vision
