#pragma once
// Shared by the DDS backend tests: the controller's robot model and a wall clock for the ports.
#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/robot_model.hpp>
#include <pivot/runtime/ports.hpp>

#include <chrono>
#include <memory>
#include <thread>

namespace pivot::dds::test {

inline const robot::RobotModel& lbrModel() {
  static const robot::RobotModel model =
      robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::endoscopeByName("tilt"));
  return model;
}

/// Steady seconds since construction (the runtime's WallClock, without linking the runtime).
class SteadyClock final : public runtime::Clock {
 public:
  double now() const override {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - origin_).count();
  }
  void sleepUntil(double time_s) override {
    std::this_thread::sleep_until(origin_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                std::chrono::duration<double>(time_s)));
  }
  bool simulated() const override { return false; }

 private:
  std::chrono::steady_clock::time_point origin_ = std::chrono::steady_clock::now();
};

}  // namespace pivot::dds::test
