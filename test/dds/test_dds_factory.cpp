// The DDS backends by name through the runtime's factory: start-up waits with clear errors, refusal of an
// arm whose joints do not match the URDF, and a working lbr + ros2 pair against peers.
#include "dds_test_env.hpp"
#include "test_dds_peers.hpp"
#include "test_dds_support.hpp"

#include <pivot/dds/backends.hpp>
#include <pivot/dds/peers.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

namespace pivot::dds {
namespace {

using test::lbrModel;

class DdsFactory : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { test::useLoopback(); }
  void SetUp() override {
    registerBackends(factory_);
    request_.model = &lbrModel();
    request_.options["domain"] = std::to_string(test::testDomainId());
    request_.options["wait_s"] = "0.5";
  }
  runtime::BackendFactory factory_;
  runtime::BackendRequest request_;
};

std::string errorOf(const runtime::BackendFactory& factory, const runtime::BackendRequest& request) {
  try {
    factory.make(request);
  } catch (const runtime::BackendError& e) {
    return e.what();
  }
  return "";
}

TEST_F(DdsFactory, NoRobotAnsweringIsAClearError) {
  request_.robot = "lbr:" + test::testNamespace("absent");
  request_.camera = "ros2:/absent/image_raw";
  const std::string error = errorOf(factory_, request_);
  EXPECT_NE(error.find("no joint state on /" + test::testNamespace("absent") + "/state"), std::string::npos) << error;
}

TEST_F(DdsFactory, BadDomainOptionIsRefused) {
  request_.robot = "lbr";
  request_.options["domain"] = "999";
  EXPECT_NE(errorOf(factory_, request_).find("domain"), std::string::npos);
}

TEST_F(DdsFactory, Ros2ControlArmWithoutTheUrdfsJointsIsRefusedAtStartUp) {
  const std::string ns = test::testNamespace("arm");
  auto domain = sharedDomain(test::testDomainId());
  Ros2ControlPeer arm(domain, ns);
  std::vector<std::string> names(lbrModel().jointNames().begin(), lbrModel().jointNames().end() - 1);
  std::atomic<bool> running{true};
  std::thread publisher([&] {
    for (double t = 1.0; running; t += 0.01) {
      arm.publishJointState(names, std::vector<double>(names.size(), 0.0), t);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  request_.robot = "ros2-control:" + ns;
  request_.camera = "ros2";
  request_.options["wait_s"] = "1.0";
  const std::string error = errorOf(factory_, request_);
  running = false;
  publisher.join();
  EXPECT_NE(error.find("lacks the URDF's joints " + lbrModel().jointNames().back()), std::string::npos) << error;
}

TEST_F(DdsFactory, LbrAndRos2CameraAgainstPeers) {
  const std::string ns = test::testNamespace("lbr");
  const std::string topic = "/" + test::testNamespace("scope") + "/image_raw";
  test::ArmAndCameraPeers peers(sharedDomain(test::testDomainId()), ns, topic);
  request_.robot = "lbr:" + ns;
  request_.camera = "ros2:" + topic;
  request_.options["wait_s"] = "10";
  runtime::Backends b;
  std::string error;
  try {
    b = factory_.make(request_);
  } catch (const runtime::BackendError& e) {
    error = e.what();
  }
  peers.stop();
  ASSERT_TRUE(error.empty()) << error;
  EXPECT_EQ(b.robot->name(), "lbr:" + ns);
  EXPECT_EQ(b.camera->name(), "ros2:" + topic);
  EXPECT_DOUBLE_EQ(b.robot->period(), 0.005);
  ASSERT_TRUE(b.clock);
  EXPECT_FALSE(b.clock->simulated());
  EXPECT_EQ(b.camera->cameraModel().width, 64);
  EXPECT_FALSE(b.world) << "a real system has no world";
}

}  // namespace
}  // namespace pivot::dds
