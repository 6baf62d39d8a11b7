#pragma once
// Shared by the DDS factory tests: the other side an lbr robot and a ros2 camera backend need to come up.
#include <pivot/dds/peers.hpp>
#include <pivot/robot/endoscope.hpp>
#include <pivot/vision/camera_model.hpp>

#include <opencv2/core.hpp>

#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>

namespace pivot::dds::test {

/// An lbr_fri_ros2_stack-like arm at the authors' start configuration (LBRState every 5 ms) and a 64 × 48
/// camera with its camera_info (every 6th state), published on a thread of their own until stop().
class ArmAndCameraPeers {
 public:
  ArmAndCameraPeers(std::shared_ptr<Domain> domain, const std::string& ns, const std::string& image_topic)
      : arm_(domain, ns), images_(domain, image_topic) {
    Eigen::Matrix3d K;
    K << 300, 0, 32, 0, 300, 24, 0, 0, 1;
    camera_ = vision::makeCameraModel(K, vision::Vector5d::Zero(), cv::Size(64, 48));
    thread_ = std::thread([this] {
      const Eigen::VectorXd q = robot::authorsStartConfiguration();
      LbrStateSample s;
      for (int j = 0; j < 7; ++j) s.measured_joint_position[j] = q[j];
      for (int k = 0; running_; ++k) {
        s.stamp_s = 10.0 + 0.005 * k;
        arm_.publishState(s);
        if (k % 6 == 0) {
          images_.publishCameraInfo(camera_, s.stamp_s);
          images_.publish(cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3)), "bgr8", s.stamp_s);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    });
  }
  ~ArmAndCameraPeers() { stop(); }
  ArmAndCameraPeers(const ArmAndCameraPeers&) = delete;
  ArmAndCameraPeers& operator=(const ArmAndCameraPeers&) = delete;

  void stop() {
    running_ = false;
    if (thread_.joinable()) thread_.join();
  }

 private:
  LbrArmPeer arm_;
  ImagePublisher images_;
  vision::CameraModel camera_;
  std::atomic<bool> running_{true};
  std::thread thread_;
};

}  // namespace pivot::dds::test
