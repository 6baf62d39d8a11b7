#include <pivot/video/backend.hpp>
#include <pivot/vision/camera_model.hpp>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <chrono>
#include <filesystem>
#include <thread>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

struct Recording {
  fs::path dir;
  std::string path;
  pivot::vision::CameraModel camera;
  Recording(int frames, double fps) {
    dir = fs::temp_directory_path() / ("pivot_video_test_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    path = (dir / "clip.avi").string();
    cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, cv::Size(160, 120));
    for (int i = 0; i < frames; ++i) {
      cv::Mat frame(120, 160, CV_8UC3, cv::Scalar::all(20));
      cv::circle(frame, {80, 60}, 50, cv::Scalar::all(150), cv::FILLED);
      cv::putText(frame, std::to_string(i), {60, 70}, cv::FONT_HERSHEY_SIMPLEX, 1.0, cv::Scalar::all(250), 2);
      writer.write(frame);
    }
    Eigen::Matrix3d K;
    K << 120, 0, 80, 0, 120, 60, 0, 0, 1;
    camera = pivot::vision::makeCameraModel(K, pivot::vision::Vector5d::Zero(), {160, 120});
  }
  ~Recording() { fs::remove_all(dir); }
};

}  // namespace

TEST(VideoBackend, DeliversARecordingAtItsFrameRateNeverEarly) {
  const Recording rec(12, 20.0);
  const auto start = std::chrono::steady_clock::now();
  const auto camera = pivot::video::makeVideoCamera(rec.path, rec.camera);
  EXPECT_EQ(camera->name(), "video:" + rec.path);
  EXPECT_NEAR(camera->frameRate(), 20.0, 1e-6);
  EXPECT_EQ(camera->cameraModel().width, 160);
  pivot::runtime::Frame frame;
  std::uint64_t last = 0;
  double last_time = -1.0;
  while (std::chrono::steady_clock::now() - start < std::chrono::milliseconds(1200)) {
    if (camera->latestFrame(frame)) {
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      EXPECT_GE(frame.sequence, last);
      EXPECT_GE(frame.time_s, last_time);
      // frame k (time k / 20 s) is never delivered before its time
      EXPECT_LE(frame.time_s, elapsed + 1e-3);
      EXPECT_EQ(frame.image.size(), cv::Size(160, 120));
      last = frame.sequence;
      last_time = frame.time_s;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(last, 12u);  // every frame of the 0.6 s recording, then the last one stays
  EXPECT_NEAR(last_time, 11 / 20.0, 1e-9);
}

TEST(VideoBackend, BadSourcesAreBackendErrors) {
  const Recording rec(3, 10.0);
  EXPECT_THROW(pivot::video::makeVideoCamera((rec.dir / "missing.avi").string(), rec.camera), pivot::runtime::BackendError);
  EXPECT_THROW(pivot::video::makeVideoCamera("", rec.camera), pivot::runtime::BackendError);
  Eigen::Matrix3d K;
  K << 100, 0, 50, 0, 100, 50, 0, 0, 1;
  const auto other = pivot::vision::makeCameraModel(K, pivot::vision::Vector5d::Zero(), {100, 100});
  EXPECT_THROW(pivot::video::makeVideoCamera(rec.path, other), pivot::runtime::BackendError);  // size mismatch
  EXPECT_THROW(pivot::video::makeV4l2Camera("/dev/pivot-no-such-device", rec.camera), pivot::runtime::BackendError);
}

TEST(VideoBackend, RegistersItsSchemes) {
  pivot::runtime::BackendFactory factory;
  pivot::video::registerBackends(factory);
  const auto schemes = factory.cameraSchemes();
  auto has = [&](const std::string& s) {
    for (const auto& line : schemes)
      if (line.rfind(s, 0) == 0) return true;
    return false;
  };
  EXPECT_TRUE(has("video"));
  EXPECT_TRUE(has("v4l2"));
}
