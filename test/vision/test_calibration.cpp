#include <pivot/vision/calibration.hpp>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <filesystem>
#include <fstream>

namespace pv = pivot::vision;
namespace fs = std::filesystem;

namespace {

/// A chessboard with (cols+1)×(rows+1) squares of @p square px, offset by @p origin.
cv::Mat chessboard(cv::Size inner, int square, cv::Point origin, cv::Size image_size) {
  cv::Mat image(image_size, CV_8U, cv::Scalar(255));
  for (int r = 0; r <= inner.height; ++r)
    for (int c = 0; c <= inner.width; ++c)
      if ((r + c) % 2 == 0)
        cv::rectangle(image, cv::Rect(origin.x + c * square, origin.y + r * square, square, square), cv::Scalar(0), cv::FILLED);
  return image;
}

struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name) : path(fs::temp_directory_path() / name) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

}  // namespace

TEST(Calibration, FindsSyntheticBoardCornersAtFullResolution) {
  const cv::Mat image = chessboard({9, 6}, 60, {150, 200}, {1080, 1080});
  const auto corners = pv::findChessboard(image, {9, 6});
  ASSERT_TRUE(corners.has_value());
  ASSERT_EQ(corners->size(), 54u);
  // Inner corners lie at origin + (k+1)·square; refined at full resolution to well below a pixel.
  double worst = 0.0;
  for (const auto& p : *corners) {
    const double fx = (p.x - 150.0) / 60.0, fy = (p.y - 200.0) / 60.0;
    worst = std::max({worst, std::abs(fx - std::round(fx)) * 60.0, std::abs(fy - std::round(fy)) * 60.0});
  }
  EXPECT_LT(worst, 0.6);
  EXPECT_FALSE(pv::findChessboard(cv::Mat(480, 640, CV_8U, cv::Scalar(0)), {9, 6}).has_value());
  EXPECT_FALSE(pv::findChessboard(cv::Mat(), {9, 6}).has_value());
}

TEST(Calibration, PatternNeverFoundIsAnError) {
  TempDir dir("pivot_test_calibration_none");
  for (int i = 0; i < 3; ++i) {
    cv::Mat noise(240, 320, CV_8U);
    cv::randu(noise, 0, 256);
    cv::imwrite((dir.path / ("view" + std::to_string(i) + ".png")).string(), noise);
  }
  const auto files = pv::listImages(dir.path.string());
  ASSERT_EQ(files.size(), 3u);
  std::size_t calls = 0;
  EXPECT_THROW(pv::calibrateChessboard(files, pv::CalibrationParams{}, [&](std::size_t, std::size_t, const std::string&, bool found) {
    ++calls;
    EXPECT_FALSE(found);
  }), pv::CalibrationError);
  EXPECT_EQ(calls, 3u);
}

TEST(Calibration, BadInputs) {
  EXPECT_THROW(pv::listImages("/nonexistent/dir"), pv::CalibrationError);
  EXPECT_THROW(pv::listImages("/nonexistent/*.png"), pv::CalibrationError);
  EXPECT_THROW(pv::calibrateChessboard({}, pv::CalibrationParams{}), pv::CalibrationError);
  TempDir dir("pivot_test_calibration_corrupt");
  const fs::path corrupt = dir.path / "corrupt.png";
  { std::ofstream(corrupt) << "not a png"; }
  EXPECT_THROW(pv::calibrateChessboard({corrupt.string(), (dir.path / "missing.png").string()}, pv::CalibrationParams{}),
               pv::CalibrationError);
  pv::CalibrationParams bad_square;
  bad_square.square_m = 0.0;
  EXPECT_THROW(pv::calibrateChessboard({corrupt.string()}, bad_square), pv::CalibrationError);
  // Globs select by name.
  cv::imwrite((dir.path / "a-1.png").string(), cv::Mat(20, 20, CV_8U, cv::Scalar(0)));
  cv::imwrite((dir.path / "b-1.png").string(), cv::Mat(20, 20, CV_8U, cv::Scalar(0)));
  EXPECT_EQ(pv::listImages((dir.path / "a-*.png").string()).size(), 1u);
}
