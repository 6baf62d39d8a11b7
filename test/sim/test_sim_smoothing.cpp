// The highlights' depth smoothing inside the optics' footprint (src/sim/smoothing.hpp): what lies outside
// the known region changes nothing, a plane is reproduced up to the known region's edge, and inside, away
// from the edge, it is the plain Gaussian.
#include "smoothing.hpp"

#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace {

using pivot::sim::detail::EdgeAwareSmoother;

constexpr float kNoData = std::numeric_limits<float>::infinity();
constexpr double kSigma = 1.5;

// A disc of weight 1 (radius 40 of a 120 × 110 image, off centre) with a ring of fractional weights at its
// edge, as the area average of a footprint gives.
cv::Mat discWeights() {
  cv::Mat w(110, 120, CV_32F);
  for (int r = 0; r < w.rows; ++r)
    for (int c = 0; c < w.cols; ++c)
      w.at<float>(r, c) = static_cast<float>(std::clamp(40.5 - std::hypot(c - 57.0, r - 52.0), 0.0, 1.0));
  return w;
}

cv::Mat weighted(const cv::Mat& w, const cv::Mat& z) {
  cv::Mat out;
  cv::multiply(w, z, out);
  return out;
}

}  // namespace

TEST(EdgeAwareSmoother, ReproducesAPlaneUpToTheEdgeWhereAWeightedMeanIsBiased) {
  const cv::Mat w = discWeights();
  cv::Mat plane(w.size(), CV_32F);
  for (int r = 0; r < w.rows; ++r)
    for (int c = 0; c < w.cols; ++c) plane.at<float>(r, c) = static_cast<float>(0.05 + 4e-4 * c - 3e-4 * r);  // m
  const EdgeAwareSmoother smoother(w, kSigma);
  cv::Mat z = weighted(w, plane);
  smoother.apply(z, kNoData);
  cv::Mat mean_z;  // the zero-order normalised convolution, for comparison
  cv::GaussianBlur(weighted(w, plane), mean_z, cv::Size(), kSigma);
  double worst_fit = 0.0, worst_mean = 0.0;
  int edge_pixels = 0;
  for (int r = 0; r < w.rows; ++r)
    for (int c = 0; c < w.cols; ++c) {
      if (!(w.at<float>(r, c) > 0.0f)) continue;  // every known pixel, the edge's included
      const double truth = plane.at<float>(r, c);
      worst_fit = std::max(worst_fit, std::abs(z.at<float>(r, c) - truth));
      const double s = smoother.smoothedWeight().at<float>(r, c);
      if (s < 0.99) {
        ++edge_pixels;
        worst_mean = std::max(worst_mean, std::abs(mean_z.at<float>(r, c) / s - truth));
      }
    }
  EXPECT_GT(edge_pixels, 100);
  EXPECT_LT(worst_fit, 1e-6) << "m: the plane fit";
  EXPECT_GT(worst_mean, 5e-4) << "m: the weighted mean is biased by the slope at the edge";
}

TEST(EdgeAwareSmoother, WhatLiesOutsideChangesNothingAndInsideItIsThePlainGaussian) {
  const cv::Mat w = discWeights();
  std::mt19937 rng(7);  // fixed seed
  std::uniform_real_distribution<float> depth(0.03f, 0.08f), clutter(0.004f, 0.006f);
  cv::Mat a(w.size(), CV_32F), b(w.size(), CV_32F);
  for (int r = 0; r < w.rows; ++r)
    for (int c = 0; c < w.cols; ++c) {
      a.at<float>(r, c) = depth(rng);
      // Outside: something else entirely (the field-stop mask at 5 mm).
      b.at<float>(r, c) = w.at<float>(r, c) > 0.0f ? a.at<float>(r, c) : clutter(rng);
    }
  const EdgeAwareSmoother smoother(w, kSigma);
  cv::Mat za = weighted(w, a), zb = weighted(w, b);
  smoother.apply(za, kNoData);
  smoother.apply(zb, kNoData);
  int compared = 0, interior = 0;
  cv::Mat plain;
  cv::GaussianBlur(a, plain, cv::Size(), kSigma);
  // The pixels whose whole kernel (OpenCV's for float images: 2·round(4σ) + 1 = 13 wide) lies on weight 1.
  cv::Mat whole;
  cv::erode(w >= 1.0f, whole, cv::Mat::ones(13, 13, CV_8U));
  for (int r = 0; r < w.rows; ++r)
    for (int c = 0; c < w.cols; ++c) {
      const float va = za.at<float>(r, c), vb = zb.at<float>(r, c);
      if (va == kNoData) {
        EXPECT_EQ(vb, kNoData);
        EXPECT_LE(smoother.smoothedWeight().at<float>(r, c), EdgeAwareSmoother::kMinWeight);
        continue;
      }
      ++compared;
      ASSERT_EQ(va, vb) << "at (" << c << ", " << r << ")";
      if (whole.at<std::uint8_t>(r, c)) {
        ++interior;
        ASSERT_EQ(va, plain.at<float>(r, c)) << "inside, at (" << c << ", " << r << ")";
      }
    }
  EXPECT_GT(compared, 5000);
  EXPECT_GT(interior, 3000);
  // Far outside: no data.
  EXPECT_EQ(za.at<float>(0, 0), kNoData);
}

TEST(EdgeAwareSmoother, RefusesBadInput) {
  EXPECT_THROW(EdgeAwareSmoother(cv::Mat(10, 10, CV_64F, cv::Scalar(1)), kSigma), std::invalid_argument);
  EXPECT_THROW(EdgeAwareSmoother(cv::Mat(10, 10, CV_32F, cv::Scalar(1)), 0.0), std::invalid_argument);
  const EdgeAwareSmoother smoother(cv::Mat(10, 10, CV_32F, cv::Scalar(1)), kSigma);
  cv::Mat wrong(9, 10, CV_32F, cv::Scalar(0));
  EXPECT_THROW(smoother.apply(wrong, kNoData), std::invalid_argument);
}
