#include <pivot/vision/crop.hpp>

#include <algorithm>
#include <cmath>

namespace pivot::vision {

cv::Rect maxRectangleInCircle(cv::Size image_size, const Circle& circle, double margin_px, double aspect) {
  const double r = circle.radius - margin_px;
  if (!(r > 0.0) || !(aspect > 0.0) || image_size.empty() || !std::isfinite(circle.center_x) ||
      !std::isfinite(circle.center_y)) {
    return {};
  }
  const double cx = circle.center_x, cy = circle.center_y;
  if (cx < 0.0 || cy < 0.0 || cx > image_size.width - 1.0 || cy > image_size.height - 1.0) return {};
  // docs/method.md §crop: the inscribed rectangle of the aspect ratio, w = 2r / sqrt(1 + (h/w)²) …
  const double ratio = 1.0 / aspect;  // height / width
  double w = 2.0 * r / std::sqrt(ratio * ratio + 1.0);
  double h = ratio * w;
  // … clipped to the image symmetrically about the centre, keeping the aspect ratio.
  w = std::min(w, 2.0 * std::min(cx, image_size.width - 1.0 - cx) + 1.0);
  h = std::min(h, 2.0 * std::min(cy, image_size.height - 1.0 - cy) + 1.0);
  if (h > ratio * w) {
    h = ratio * w;
  } else {
    w = h / ratio;
  }
  const int width = static_cast<int>(std::floor(w + 1e-9));
  const int height = static_cast<int>(std::floor(h + 1e-9));
  if (width <= 0 || height <= 0) return {};
  const int x0 = static_cast<int>(std::lround(cx - 0.5 * (width - 1)));
  const int y0 = static_cast<int>(std::lround(cy - 0.5 * (height - 1)));
  return cv::Rect(x0, y0, width, height) & cv::Rect(cv::Point(0, 0), image_size);
}

Eigen::Matrix3d cropAndScaleIntrinsics(const Eigen::Matrix3d& K, const cv::Rect& crop, cv::Size output_size) {
  Eigen::Matrix3d K_prime = K;
  if (crop.empty() || output_size.empty()) return K_prime;
  const double sx = static_cast<double>(output_size.width) / crop.width;
  const double sy = static_cast<double>(output_size.height) / crop.height;
  // A ray through undistorted pixel x lands at (x − x0 + 0.5)·s − 0.5 after crop and cv::resize.
  K_prime(0, 0) = K(0, 0) * sx;
  K_prime(0, 1) = K(0, 1) * sx;
  K_prime(0, 2) = (K(0, 2) - crop.x + 0.5) * sx - 0.5;
  K_prime(1, 1) = K(1, 1) * sy;
  K_prime(1, 2) = (K(1, 2) - crop.y + 0.5) * sy - 0.5;
  return K_prime;
}

}  // namespace pivot::vision
