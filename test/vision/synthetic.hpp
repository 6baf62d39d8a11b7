#pragma once
// Synthetic endoscope images for the vision tests.
#include <pivot/vision/fov_circle.hpp>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace pivot::vision::test {

/// A textured bright disc (values 90..255, blurred noise) in a dark frame (values 0..8); fixed seed.
inline cv::Mat texturedDisc(cv::Size size, const Circle& circle, unsigned seed = 7) {
  cv::RNG rng(seed);
  cv::Mat texture(size, CV_8UC3);
  rng.fill(texture, cv::RNG::UNIFORM, cv::Scalar::all(90), cv::Scalar::all(256));
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 2.0);
  cv::Mat frame(size, CV_8UC3);
  rng.fill(frame, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(9));
  texture.copyTo(frame, circleMask(size, circle));
  return frame;
}

}  // namespace pivot::vision::test
