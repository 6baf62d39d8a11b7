#pragma once
// The runtime on test doubles of its ports (fake_ports.hpp): an LBR behind a fake arm, a camera showing a
// synthetic endoscope frame, a simulated clock.
#include <pivot/runtime/runtime.hpp>

#include "../servo/synthetic_frames.hpp"
#include "fake_ports.hpp"
#include "test_data.hpp"

#include <gtest/gtest.h>

namespace pivot::test {

inline vision::CameraModel cameraModel() {
  return vision::makeCameraModel((Eigen::Matrix3d() << 400, 0, 240, 0, 400, 240, 0, 0, 1).finished(),
                                 vision::Vector5d::Zero(), {480, 480});
}

struct Rig {
  /// @param ventilator_period_s > 0: a FakeVentilator of that period (cycles from t = 0.3 s) as the ventilator port
  explicit Rig(bool still_robot = false, runtime::RuntimeOptions options = {}, double ventilator_period_s = 0.0) {
    clock = std::make_shared<test::FakeClock>();
    robot = std::make_shared<test::FakeRobot>(model, clock, still_robot);
    camera = std::make_shared<test::FakeCamera>(test::endoscopeFrame(tex, 480, 0, 0), cameraModel(), clock);
    if (ventilator_period_s > 0) ventilator = std::make_shared<test::FakeVentilator>(clock, ventilator_period_s, 0.3);
    runtime::Backends b{robot, camera, clock, nullptr, ventilator};
    rt = std::make_unique<runtime::Runtime>(model, robot::tiltEndoscope(), b, servo::SessionParams{}, options);
    rt->start();
  }
  // RCM initialised, one view stored, the camera showing a view shifted by (dx, dy) px, servoing.
  void startServo(double dx, double dy) {
    rt->runFor(0.02);
    ASSERT_TRUE(rt->initialiseRcm());
    ASSERT_TRUE(rt->capture());
    camera->setImage(test::endoscopeFrame(tex, 480, dx, dy));
    ASSERT_TRUE(rt->execute(0));
  }
  robot::RobotModel model = robot::loadEndoscopeRobot(test::urdfPath(), robot::tiltEndoscope());
  cv::Mat tex = test::texture(900, 11);
  std::shared_ptr<test::FakeClock> clock;
  std::shared_ptr<test::FakeRobot> robot;
  std::shared_ptr<test::FakeCamera> camera;
  std::shared_ptr<test::FakeVentilator> ventilator;
  std::unique_ptr<runtime::Runtime> rt;
};

}  // namespace pivot::test
