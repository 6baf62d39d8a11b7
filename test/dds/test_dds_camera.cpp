// Camera backend ros2:TOPIC against an image publisher in the same process (loopback): encodings,
// K and D from camera_info, refusal and counting of frames with the wrong size or encoding.
#include "dds_test_env.hpp"
#include "test_dds_support.hpp"

#include <pivot/dds/camera_backend.hpp>
#include <pivot/dds/peers.hpp>

#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

namespace pivot::dds {
namespace {

using test::waitFor;

class DdsCamera : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { test::useLoopback(); }
  void SetUp() override {
    domain_ = std::make_shared<Domain>(test::testDomainId());
    clock_ = std::make_shared<test::SteadyClock>();
    topic_ = "/" + test::testNamespace("scope") + "/image_raw";
    Eigen::Matrix3d K;
    K << 400, 0, 31.5, 0, 410, 23.5, 0, 0, 1;
    vision::Vector5d D;
    D << -0.3, 0.12, 0.001, -0.002, 0.01;
    model_ = vision::makeCameraModel(K, D, cv::Size(64, 48));
  }
  /// A 64×48 image with a distinct colour per channel: B = 10, G = 20, R = 30 (as BGR).
  static cv::Mat bgrImage() { return cv::Mat(48, 64, CV_8UC3, cv::Scalar(10, 20, 30)); }
  std::shared_ptr<Domain> domain_;
  std::shared_ptr<test::SteadyClock> clock_;
  std::string topic_;
  vision::CameraModel model_;
};

TEST_F(DdsCamera, SiblingCameraInfoTopic) {
  EXPECT_EQ(cameraInfoTopicFor("/endoscope/image_raw"), "/endoscope/camera_info");
  EXPECT_EQ(cameraInfoTopicFor("image"), "camera_info");
}

TEST_F(DdsCamera, FramesInEveryEncodingArriveAsBgrWithTheCalibration) {
  ImagePublisher publisher(domain_, topic_);
  auto camera = makeRos2Camera(domain_, topic_, clock_);
  EXPECT_EQ(camera->name(), "ros2:" + topic_);
  ASSERT_TRUE(waitFor([&] { return publisher.matchedReaders() == 1; }));
  runtime::Frame frame;
  // Frames before any camera_info are ignored.
  publisher.publish(bgrImage(), "bgr8", 1.0);
  ASSERT_TRUE(waitFor([&] { return camera->stats().frames_before_info == 1; }));
  EXPECT_FALSE(camera->latestFrame(frame));

  publisher.publishCameraInfo(model_, 1.0);
  ASSERT_TRUE(waitFor([&] { return camera->cameraModel().width == 64; }));
  const vision::CameraModel received = camera->cameraModel();
  EXPECT_EQ(received.height, 48);
  EXPECT_TRUE(received.K.isApprox(model_.K, 0.0));
  EXPECT_TRUE(received.D.isApprox(model_.D, 0.0));

  publisher.publish(bgrImage(), "bgr8", 1.1);
  ASSERT_TRUE(camera->waitForFirstFrame(2.0));
  ASSERT_TRUE(camera->latestFrame(frame));
  EXPECT_EQ(frame.sequence, 1u);
  EXPECT_EQ(frame.image.type(), CV_8UC3);
  EXPECT_EQ(frame.image.at<cv::Vec3b>(5, 5), cv::Vec3b(10, 20, 30));

  cv::Mat rgb;
  cv::cvtColor(bgrImage(), rgb, cv::COLOR_BGR2RGB);
  publisher.publish(rgb, "rgb8", 1.2);
  ASSERT_TRUE(waitFor([&] { return camera->latestFrame(frame) && frame.sequence == 2; }));
  EXPECT_EQ(frame.image.at<cv::Vec3b>(47, 63), cv::Vec3b(10, 20, 30)) << "rgb8 is delivered as BGR";

  // A recent system-time stamp: the frame's time is its capture time on the runtime's clock.
  const double system_now =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  publisher.publish(cv::Mat(48, 64, CV_8UC1, cv::Scalar(77)), "mono8", system_now - 0.25);
  ASSERT_TRUE(waitFor([&] { return camera->latestFrame(frame) && frame.sequence == 3; }));
  EXPECT_EQ(frame.image.at<cv::Vec3b>(0, 0), cv::Vec3b(77, 77, 77));
  EXPECT_LT(frame.time_s, clock_->now() - 0.2) << "capture time, not arrival";
  EXPECT_GT(frame.time_s, clock_->now() - 5.0);
  EXPECT_EQ(camera->stats().frames_received, 3u);
  EXPECT_EQ(camera->stats().frames_refused, 0u);
}

TEST_F(DdsCamera, WrongSizeAndUnknownEncodingAreRefusedAndCounted) {
  ImagePublisher publisher(domain_, topic_);
  auto camera = makeRos2Camera(domain_, topic_, clock_);
  ASSERT_TRUE(waitFor([&] { return publisher.matchedReaders() == 1; }));
  publisher.publishCameraInfo(model_, 1.0);
  ASSERT_TRUE(waitFor([&] { return camera->cameraModel().width == 64; }));

  publisher.publish(cv::Mat(48, 60, CV_8UC3, cv::Scalar(1, 2, 3)), "bgr8", 1.1);
  ASSERT_TRUE(waitFor([&] { return camera->stats().refused_size == 1; }));
  EXPECT_NE(camera->stats().last_refusal.find("60"), std::string::npos) << camera->stats().last_refusal;
  publisher.publish(bgrImage(), "yuv422", 1.2);
  ASSERT_TRUE(waitFor([&] { return camera->stats().refused_encoding == 1; }));
  EXPECT_NE(camera->stats().last_refusal.find("yuv422"), std::string::npos);
  // A bgr8 frame of the right size but with mono8's byte count.
  publisher.publish(cv::Mat(48, 64, CV_8UC1, cv::Scalar(5)), "bgr8", 1.3);
  ASSERT_TRUE(waitFor([&] { return camera->stats().refused_size == 2; }));
  runtime::Frame frame;
  EXPECT_FALSE(camera->latestFrame(frame));

  publisher.publish(bgrImage(), "bgr8", 1.4);
  ASSERT_TRUE(camera->waitForFirstFrame(2.0));
  EXPECT_EQ(camera->stats().frames_refused, 3u);
}

TEST_F(DdsCamera, RefusesANonPlumbBobCalibration) {
  ImagePublisher publisher(domain_, topic_);
  auto camera = makeRos2Camera(domain_, topic_, clock_);
  ASSERT_TRUE(waitFor([&] { return publisher.matchedReaders() == 1; }));
  vision::CameraModel fisheye = model_;
  fisheye.distortion_model = "equidistant";
  publisher.publishCameraInfo(fisheye, 1.0);
  ASSERT_TRUE(waitFor([&] { return camera->stats().camera_infos_refused == 1; }));
  EXPECT_NE(camera->stats().last_refusal.find("equidistant"), std::string::npos);
  EXPECT_EQ(camera->cameraModel().width, 0);
}

}  // namespace
}  // namespace pivot::dds
