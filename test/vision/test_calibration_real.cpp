#include <pivot/vision/calibration.hpp>

#include "test_data.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

namespace pv = pivot::vision;

TEST(CalibrationReal, ReproducesOstYaml) {
  PIVOT_REQUIRE_DATA(dir, "storz_straight_calibration");
  const pv::CameraModel ost = pv::loadCameraInfo((dir / "ost.yaml").string());
  const auto files = pv::listImages((dir / "left-*.png").string());
  ASSERT_EQ(files.size(), 53u);
  pv::CalibrationParams params;
  params.pattern = {9, 6};  // 10×7 squares (docs/method.md §real-data)
  params.square_m = 0.025;
  const pv::CalibrationResult result = pv::calibrateChessboard(files, params);
  const pv::CameraModel& c = result.camera;
  std::printf("views %zu/53, rms %.4f px, fx %.3f fy %.3f cx %.3f cy %.3f, D %.5f %.5f %.6f %.6f %.1f\n",
              result.used.size(), result.rms_px, c.fx(), c.fy(), c.cx(), c.cy(), c.D[0], c.D[1], c.D[2], c.D[3],
              c.D[4]);
  EXPECT_GE(result.used.size(), 50u);
  EXPECT_EQ(result.used.size() + result.rejected.size(), 53u);
  EXPECT_LT(result.rms_px, 1.0);
  EXPECT_NEAR(c.fx(), ost.fx(), 0.005 * ost.fx());
  EXPECT_NEAR(c.fy(), ost.fy(), 0.005 * ost.fy());
  EXPECT_NEAR(c.cx(), ost.cx(), 3.0);
  EXPECT_NEAR(c.cy(), ost.cy(), 3.0);
  EXPECT_NEAR(c.D[0], ost.D[0], 0.01);
  EXPECT_DOUBLE_EQ(c.D[4], 0.0);  // k3 fixed
  EXPECT_EQ(c.width, 1080);
  EXPECT_EQ(c.height, 1080);
  EXPECT_EQ(result.view_rms_px.size(), result.used.size());
}
