#include <pivot/vision/fov_circle.hpp>
#include <pivot/vision/preprocess.hpp>
#include <pivot/vision/undistort.hpp>

#include "test_data.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>

namespace pv = pivot::vision;

TEST(FovCircleReal, StraightScopeCalibrationImagesUndistortedAlphaOne) {
  // reference §8: 50 of 53 accepted, centre (534.32 ± 0.19, 542.06 ± 0.17), r 424.15 ± 0.45;
  // left-0011 (illumination 0.948) and left-0013 (0.975) rejected.
  PIVOT_REQUIRE_DATA(dir, "storz_straight_calibration");
  const pv::CameraModel camera = pv::loadCameraInfo((dir / "ost.yaml").string());
  const pv::Undistorter undistorter(camera, 1.0);
  int accepted = 0, accepted_reduced = 0;
  double sum_x = 0, sum_y = 0, sum_r = 0;
  for (int i = 0; i < 53; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "left-%04d.png", i);
    const cv::Mat raw = cv::imread((dir / name).string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(raw.empty()) << name;
    cv::Mat undistorted;
    ASSERT_TRUE(undistorter.undistort(raw, undistorted));
    const pv::CircleDetection d = pv::detectCircle(undistorted);  // full resolution: the reference method
    // The per-frame setting (360 px copy): same centre; the radius may be off by a working pixel or two
    // (1 px there is 3 px here), and the rim artefact of left-0011/0013 may be averaged away.
    const pv::CircleDetection r = pv::detectCircle(undistorted, pv::perFrameCircleParams());
    if (r.accepted) {
      ++accepted_reduced;
      EXPECT_NEAR(r.circle.center_x, 534.3, 2.0) << name;
      EXPECT_NEAR(r.circle.center_y, 542.1, 2.0) << name;
      EXPECT_NEAR(r.circle.radius, 424.2, 6.0) << name;
    }
    if (i == 11 || i == 13) {
      EXPECT_FALSE(d.accepted) << name << " illumination " << d.illumination;
      EXPECT_LT(d.illumination, 0.98) << name;
    }
    if (!d.accepted) {
      std::printf("%s not accepted: found %d, illumination %.4f\n", name, d.found, d.illumination);
      continue;
    }
    ++accepted;
    sum_x += d.circle.center_x;
    sum_y += d.circle.center_y;
    sum_r += d.circle.radius;
    EXPECT_NEAR(d.circle.center_x, 534.3, 2.0) << name;
    EXPECT_NEAR(d.circle.center_y, 542.1, 2.0) << name;
    EXPECT_NEAR(d.circle.radius, 424.2, 2.0) << name;
  }
  std::printf("accepted %d/53, mean centre (%.2f, %.2f), mean radius %.2f\n", accepted, sum_x / accepted,
              sum_y / accepted, sum_r / accepted);
  EXPECT_GE(accepted, 48);
  EXPECT_GE(accepted_reduced, 48);
}
