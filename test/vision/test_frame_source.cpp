#include <pivot/vision/frame_source.hpp>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <filesystem>
#include <fstream>
#include <unistd.h>

namespace pv = pivot::vision;
namespace fs = std::filesystem;

namespace {

fs::path tempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("pivot_frame_source_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

cv::Mat frameWithSquare(int i) {
  cv::Mat frame(120, 160, CV_8UC3, cv::Scalar::all(30));
  cv::rectangle(frame, cv::Rect(10 + 5 * i, 40, 30, 30), cv::Scalar(200, 180, 160), cv::FILLED);
  return frame;
}

}  // namespace

TEST(FrameSource, VideoFileFramesAndTimes) {
  const fs::path dir = tempDir("video");
  const std::string path = (dir / "clip.avi").string();
  cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0, cv::Size(160, 120));
  ASSERT_TRUE(writer.isOpened());
  for (int i = 0; i < 12; ++i) writer.write(frameWithSquare(i));
  writer.release();
  pv::FrameSource source(path);
  EXPECT_TRUE(source.isVideo());
  EXPECT_NEAR(source.frameRate(), 25.0, 1e-6);
  EXPECT_EQ(source.frameSize(), cv::Size(160, 120));
  cv::Mat frame;
  double t = -1.0;
  int n = 0;
  while (source.next(frame, t)) {
    EXPECT_NEAR(t, n / 25.0, 1e-9);
    // the square moved 5 px per frame (MJPG is lossy: compare the square's centre of mass)
    cv::Mat grey, bright;
    cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
    cv::threshold(grey, bright, 100, 255, cv::THRESH_BINARY);
    const cv::Moments m = cv::moments(bright, true);
    EXPECT_NEAR(m.m10 / m.m00, 10 + 5 * n + 14.5, 1.0) << n;
    ++n;
  }
  EXPECT_EQ(n, 12);
  source.rewind();
  ASSERT_TRUE(source.next(frame, t));
  EXPECT_EQ(t, 0.0);
  fs::remove_all(dir);
}

TEST(FrameSource, ImageFolderAndGlob) {
  const fs::path dir = tempDir("images");
  for (int i = 0; i < 4; ++i) cv::imwrite((dir / ("f" + std::to_string(i) + ".png")).string(), frameWithSquare(i));
  pv::FrameSource folder(dir.string(), 10.0);
  EXPECT_FALSE(folder.isVideo());
  cv::Mat frame;
  double t = 0.0;
  int n = 0;
  while (folder.next(frame, t)) {
    EXPECT_NEAR(t, n * 0.1, 1e-12);
    ++n;
  }
  EXPECT_EQ(n, 4);
  pv::FrameSource glob((dir / "f?.png").string());
  n = 0;
  while (glob.next(frame, t)) ++n;
  EXPECT_EQ(n, 4);
  fs::remove_all(dir);
}

TEST(FrameSource, BadSourcesAreClearErrors) {
  const fs::path dir = tempDir("bad");
  EXPECT_THROW(pv::FrameSource((dir / "missing.avi").string()), pv::FrameSourceError);
  std::ofstream((dir / "junk.avi").string()) << "not a video";
  EXPECT_THROW(pv::FrameSource((dir / "junk.avi").string()), pv::FrameSourceError);
  EXPECT_THROW(pv::FrameSource((dir / "none-*.png").string()), pv::FrameSourceError);
  EXPECT_THROW(pv::FrameSource(dir.string(), 0.0), pv::FrameSourceError);
  fs::remove_all(dir);
}
