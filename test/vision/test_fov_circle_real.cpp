#include <pivot/vision/fov_circle.hpp>
#include <pivot/vision/preprocess.hpp>
#include <pivot/vision/undistort.hpp>

#include "test_data.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdio>

namespace pv = pivot::vision;

TEST(FovCircleReal, StraightScopeCalibrationImagesUndistortedAlphaOne) {
  // The authors' method (docs/method.md §real-data): 50 of 53 accepted, centre (534.32 ± 0.19, 542.06 ± 0.17),
  // r 424.15 ± 0.45; left-0011 (illumination 0.948) and left-0013 (0.975) rejected.
  // The rim method (default): every image, the same centre, the radius at the rim's steepest gradient
  // (about 2 px inside the authors' radius, which sits outside the rim), per-frame copy within 1 px of it.
  PIVOT_REQUIRE_DATA(dir, "storz_straight_calibration");
  const pv::CameraModel camera = pv::loadCameraInfo((dir / "ost.yaml").string());
  const pv::Undistorter undistorter(camera, 1.0);
  pv::CircleParams reference;
  reference.method = pv::CircleMethod::Reference;
  int accepted_reference = 0, accepted_rim = 0, accepted_reduced = 0;
  double sum_x = 0, sum_y = 0, sum_r = 0, worst_residual = 0;
  for (int i = 0; i < 53; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "left-%04d.png", i);
    const cv::Mat raw = cv::imread((dir / name).string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(raw.empty()) << name;
    cv::Mat undistorted;
    ASSERT_TRUE(undistorter.undistort(raw, undistorted));
    const pv::CircleDetection old = pv::detectCircle(undistorted, reference);
    if (i == 11 || i == 13) {
      EXPECT_FALSE(old.accepted) << name << " illumination " << old.illumination;
      EXPECT_LT(old.illumination, 0.98) << name;
    }
    if (old.accepted) {
      ++accepted_reference;
      EXPECT_NEAR(old.circle.center_x, 534.3, 2.0) << name;
      EXPECT_NEAR(old.circle.center_y, 542.1, 2.0) << name;
      EXPECT_NEAR(old.circle.radius, 424.2, 2.0) << name;
    }

    const pv::CircleDetection d = pv::detectCircle(undistorted);
    const pv::CircleDetection r = pv::detectCircle(undistorted, pv::perFrameCircleParams());
    EXPECT_TRUE(d.accepted) << name;
    EXPECT_TRUE(r.accepted) << name;
    if (d.accepted) {
      ++accepted_rim;
      sum_x += d.circle.center_x;
      sum_y += d.circle.center_y;
      sum_r += d.circle.radius;
      worst_residual = std::max(worst_residual, d.residual_px);
      EXPECT_NEAR(d.circle.center_x, 534.3, 2.0) << name;
      EXPECT_NEAR(d.circle.center_y, 542.1, 2.0) << name;
      EXPECT_NEAR(d.circle.radius, 422.0, 1.5) << name;
    }
    if (d.accepted && r.accepted) {
      ++accepted_reduced;
      EXPECT_NEAR(r.circle.center_x, d.circle.center_x, 1.0) << name;
      EXPECT_NEAR(r.circle.center_y, d.circle.center_y, 1.0) << name;
      EXPECT_NEAR(r.circle.radius, d.circle.radius, 1.0) << name;
    }
  }
  std::printf("reference method: accepted %d/53; rim method: accepted %d/53 (per-frame copy %d), mean centre "
              "(%.2f, %.2f), mean radius %.2f, worst residual %.2f px\n",
              accepted_reference, accepted_rim, accepted_reduced, sum_x / accepted_rim, sum_y / accepted_rim,
              sum_r / accepted_rim, worst_residual);
  EXPECT_GE(accepted_reference, 48);
  EXPECT_EQ(accepted_rim, 53);
  EXPECT_EQ(accepted_reduced, 53);
}

TEST(FovCircleReal, LaparoscopicViewWithItsFieldOfView) {
  // A 960×540 clinical frame whose disc is clipped at the top and bottom, with an instrument.
  PIVOT_REQUIRE_DATA(path, "laparoscopy/laparoscopic_view.png");
  const cv::Mat view = cv::imread(path.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(view.empty());
  const pv::CircleDetection d = pv::detectCircle(view);
  const pv::CircleDetection r = pv::detectCircle(view, pv::perFrameCircleParams());
  std::printf("laparoscopic_view: centre (%.2f, %.2f) r %.2f, residual %.2f px, confidence %.2f, arc %.0f°, "
              "black %.0f, peak %.0f\n",
              d.circle.center_x, d.circle.center_y, d.circle.radius, d.residual_px, d.confidence, d.arc_deg,
              d.black_level, d.peak_level);
  ASSERT_TRUE(d.accepted);
  ASSERT_TRUE(r.accepted);
  EXPECT_NEAR(r.circle.center_x, d.circle.center_x, 1.0);
  EXPECT_NEAR(r.circle.center_y, d.circle.center_y, 1.0);
  EXPECT_NEAR(r.circle.radius, d.circle.radius, 1.0);
  // the disc is clipped by the frame: its radius exceeds half the frame height
  EXPECT_GT(d.circle.radius, view.rows / 2.0);
  EXPECT_NEAR(d.circle.center_x, view.cols / 2.0, 40.0);
}
