#pragma once
// Synthetic endoscope frames for servo unit tests: a seeded random texture inside a bright circular field
// of view on black, optionally shifted (a camera translation parallel to a plane).
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdint>
#include <vector>

namespace pivot::test {

inline cv::Mat texture(int size, std::uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat acc(size, size, CV_32FC1, cv::Scalar::all(0));
  for (int octave = 0; octave < 7; ++octave) {
    const int cells = 8 << octave;
    cv::Mat coarse(cells, cells, CV_32FC1);
    rng.fill(coarse, cv::RNG::UNIFORM, 0.0, 1.0);
    cv::Mat up;
    cv::resize(coarse, up, {size, size}, 0, 0, cv::INTER_CUBIC);
    acc += up * std::pow(0.95, octave);
  }
  cv::normalize(acc, acc, 20, 240, cv::NORM_MINMAX);
  cv::Mat grey, base;
  acc.convertTo(grey, CV_8UC1);
  cv::merge(std::vector<cv::Mat>{grey * 0.6, grey * 0.75, grey}, base);  // reddish tissue tint
  return base;
}

/// A frame of @p size × @p size: the texture shifted by (dx, dy) px inside a circle of radius 0.45 size.
inline cv::Mat endoscopeFrame(const cv::Mat& tex, int size, double dx, double dy) {
  const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, dx - (tex.cols - size) / 2.0, 0, 1, dy - (tex.rows - size) / 2.0);
  cv::Mat view;
  cv::warpAffine(tex, view, M, {size, size}, cv::INTER_LINEAR, cv::BORDER_REFLECT);
  cv::Mat mask(size, size, CV_8UC1, cv::Scalar(0));
  cv::circle(mask, {size / 2, size / 2}, static_cast<int>(0.45 * size), cv::Scalar(255), cv::FILLED, cv::LINE_AA);
  cv::Mat frame(size, size, CV_8UC3, cv::Scalar::all(0));
  view.copyTo(frame, mask);
  return frame;
}

}  // namespace pivot::test
