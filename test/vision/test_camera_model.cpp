#include <pivot/vision/camera_model.hpp>

#include "test_data.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace pv = pivot::vision;

TEST(CameraModel, ReadsRosOstYaml) {
  PIVOT_REQUIRE_DATA(ost, "storz_straight_calibration/ost.yaml");
  const pv::CameraModel camera = pv::loadCameraInfo(ost.string());
  EXPECT_EQ(camera.width, 1080);
  EXPECT_EQ(camera.height, 1080);
  EXPECT_EQ(camera.camera_name, "decklink");
  EXPECT_EQ(camera.distortion_model, "plumb_bob");
  EXPECT_DOUBLE_EQ(camera.fx(), 690.18781);
  EXPECT_DOUBLE_EQ(camera.fy(), 690.49132);
  EXPECT_DOUBLE_EQ(camera.cx(), 514.89903);
  EXPECT_DOUBLE_EQ(camera.cy(), 550.98426);
  EXPECT_DOUBLE_EQ(camera.D[0], -0.392587);
  EXPECT_DOUBLE_EQ(camera.D[1], 0.150600);
  EXPECT_DOUBLE_EQ(camera.D[2], -0.001278);
  EXPECT_DOUBLE_EQ(camera.D[3], -0.000242);
  EXPECT_DOUBLE_EQ(camera.D[4], 0.0);
  EXPECT_TRUE(camera.R.isIdentity());
  EXPECT_DOUBLE_EQ(camera.P(0, 0), 532.62012);
  EXPECT_DOUBLE_EQ(camera.P(1, 2), 548.52144);
  EXPECT_DOUBLE_EQ(camera.P(2, 3), 0.0);
}

TEST(CameraModel, ProjectionMatrixAsRosComputesIt) {
  // docs/method.md §real-data: getOptimalNewCameraMatrix(alpha = 0) reproduces the ost projection_matrix.
  PIVOT_REQUIRE_DATA(ost, "storz_straight_calibration/ost.yaml");
  const pv::CameraModel loaded = pv::loadCameraInfo(ost.string());
  const pv::CameraModel made = pv::makeCameraModel(loaded.K, loaded.D, loaded.size(), "decklink");
  EXPECT_NEAR(made.P(0, 0), 532.6204, 0.01);
  EXPECT_NEAR(made.P(1, 1), 533.7493, 0.01);
  EXPECT_NEAR(made.P(0, 2), 512.8718, 0.01);
  EXPECT_NEAR(made.P(1, 2), 548.5215, 0.01);
}

TEST(CameraModel, YamlRoundTrip) {
  Eigen::Matrix3d K;
  K << 1023.50924, 0.0, 503.74181, 0.0, 1030.38833, 519.45660, 0.0, 0.0, 1.0;
  pv::Vector5d D;
  D << -0.555590, 0.146052, 0.007004, -0.001259, 0.0;
  const pv::CameraModel camera = pv::makeCameraModel(K, D, {1000, 1000}, "tilt_scope");
  const auto path = std::filesystem::temp_directory_path() / "pivot_test_camera_roundtrip.yaml";
  pv::saveCameraInfo(camera, path.string());
  const pv::CameraModel back = pv::loadCameraInfo(path.string());
  std::filesystem::remove(path);
  EXPECT_EQ(back.width, 1000);
  EXPECT_EQ(back.height, 1000);
  EXPECT_EQ(back.camera_name, "tilt_scope");
  EXPECT_TRUE(back.K.isApprox(camera.K, 1e-12));
  EXPECT_TRUE(back.D.isApprox(camera.D, 1e-9));
  EXPECT_TRUE(back.R.isApprox(camera.R, 1e-12));
  EXPECT_TRUE(back.P.isApprox(camera.P, 1e-9));
  // The ost.yaml layout, key by key and in order.
  const std::string text = pv::formatCameraInfo(camera);
  std::size_t at = 0;
  for (const char* key : {"image_width: 1000", "image_height: 1000", "camera_name: tilt_scope", "camera_matrix:",
                          "  rows: 3", "  cols: 3", "  data: [", "distortion_model: plumb_bob",
                          "distortion_coefficients:", "  rows: 1", "  cols: 5", "rectification_matrix:",
                          "projection_matrix:", "  rows: 3", "  cols: 4"}) {
    const std::size_t found = text.find(key, at);
    ASSERT_NE(found, std::string::npos) << key << " after offset " << at << " in\n" << text;
    at = found;
  }
}

TEST(CameraModel, BadInputThrows) {
  EXPECT_THROW(pv::loadCameraInfo("/nonexistent/camera.yaml"), pv::CameraInfoError);
  EXPECT_THROW(pv::parseCameraInfo("image_width: [1080\n  camera_matrix: {"), pv::CameraInfoError);  // malformed
  EXPECT_THROW(pv::parseCameraInfo("just a string"), pv::CameraInfoError);
  EXPECT_THROW(pv::parseCameraInfo("image_width: 10\nimage_height: 10\n"), pv::CameraInfoError);  // no K
  const std::string good =
      "image_width: 640\nimage_height: 480\ncamera_name: c\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
      "  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistortion_model: plumb_bob\n"
      "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n";
  EXPECT_NO_THROW(pv::parseCameraInfo(good));
  std::string short_k = good;
  short_k.replace(short_k.find("0, 0, 1]"), 8, "0, 0]");
  EXPECT_THROW(pv::parseCameraInfo(short_k), pv::CameraInfoError);
  std::string negative = good;
  negative.replace(negative.find("640"), 3, "-64");
  EXPECT_THROW(pv::parseCameraInfo(negative), pv::CameraInfoError);
  std::string text_value = good;
  text_value.replace(text_value.find("500, 0, 320"), 3, "abc");
  EXPECT_THROW(pv::parseCameraInfo(text_value), pv::CameraInfoError);
  std::string other_model = good;
  other_model.replace(other_model.find("plumb_bob"), 9, "equidistant");
  EXPECT_THROW(pv::parseCameraInfo(other_model), pv::CameraInfoError);
}
