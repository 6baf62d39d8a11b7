#include <pivot/vision/homography.hpp>

#include "homography_util.hpp"
#include "test_data.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <random>

namespace pv = pivot::vision;

TEST(HomographyReal, RecoversOneHundredRandomWarpsOfALaparoscopicView) {
  PIVOT_REQUIRE_DATA(path, "laparoscopy/laparoscopic_view.png");
  const cv::Mat view = cv::imread(path.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(view.empty());
  const pv::HomographyEstimator estimator;
  const pv::ViewFeatures target = estimator.describe(view);  // cached once, as for a stored view
  const unsigned seed = 20240611;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> jitter(-40.0f, 40.0f);
  const float w = static_cast<float>(view.cols), h = static_cast<float>(view.rows);
  const std::vector<cv::Point2f> corners{{0, 0}, {w, 0}, {w, h}, {0, h}};
  cv::theRNG().state = seed;
  double sum = 0.0, worst = 0.0;
  int failures = 0;
  for (int k = 0; k < 100; ++k) {
    std::vector<cv::Point2f> moved = corners;
    for (auto& p : moved) p += cv::Point2f(jitter(rng), jitter(rng));
    const cv::Mat G_cv = cv::getPerspectiveTransform(corners, moved);
    Eigen::Matrix3d G_true;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) G_true(r, c) = G_cv.at<double>(r, c);
    cv::Mat current;
    cv::warpPerspective(view, current, G_cv, view.size(), cv::INTER_LINEAR);
    cv::Mat noise(current.size(), CV_16SC3);
    cv::randn(noise, 0, 3.0);  // sensor noise, σ = 3 grey levels; cv::theRNG is seeded below
    cv::Mat noisy;
    current.convertTo(noisy, CV_16SC3);
    noisy += noise;
    noisy.convertTo(current, CV_8UC3);
    const pv::HomographyResult r = estimator.estimate(target, estimator.describe(current));
    if (!r.ok()) {
      ++failures;
      continue;
    }
    const double e = pv::test::cornerError(r.G, G_true, view.size());
    sum += e;
    worst = std::max(worst, e);
  }
  const double mean = sum / (100 - failures);
  std::printf("seed %u: %d failures, mean corner error %.3f px, worst %.3f px\n", seed, failures, mean, worst);
  EXPECT_EQ(failures, 0);
  EXPECT_LT(mean, 0.5);
}
