#pragma once
// Test doubles of the runtime's ports: a simulated clock, an arm that integrates its commands (or stays
// put), and a camera that shows one synthetic frame per period. Deterministic; no simulator.
#include <pivot/robot/endoscope.hpp>
#include <pivot/runtime/backend_factory.hpp>

#include <opencv2/core.hpp>

#include <cmath>
#include <limits>

namespace pivot::test {

class FakeClock final : public runtime::Clock {
 public:
  double now() const override { return t_; }
  void sleepUntil(double t) override { t_ = std::max(t_, t); }
  bool simulated() const override { return true; }

 private:
  double t_ = 0.0;
};

/// An arm whose measured q is its last command (a perfect position servo) or, with @p still, never moves.
class FakeRobot final : public runtime::RobotPort {
 public:
  FakeRobot(const robot::RobotModel& model, std::shared_ptr<FakeClock> clock, bool still = false)
      : model_(model), clock_(std::move(clock)), still_(still) {
    limits_.position_lower = model.positionLower();
    limits_.position_upper = model.positionUpper();
    limits_.velocity = model.velocityLimit();
    q_ = robot::JointVector::Zero(model.nq());  // a chain without the scope (factory tests) starts at zero
    if (model.findLink(robot::tiltEndoscope().link_optical)) q_ = robot::startConfiguration(model, robot::tiltEndoscope());
  }
  std::string name() const override { return "fake"; }
  int dof() const override { return model_.nq(); }
  const std::vector<std::string>& jointNames() const override { return model_.jointNames(); }
  const runtime::JointLimits& limits() const override { return limits_; }
  double period() const override { return 0.005; }
  bool latestJointState(runtime::JointState& s) override {
    if (silent_since_ >= 0 && clock_->now() >= silent_since_) {  // the link is down: the last state stays
      s = last_;
      return last_.valid;
    }
    last_.time_s = clock_->now();
    last_.position = q_;
    last_.velocity.setZero(q_.size());
    last_.sequence = ++sequence_;
    last_.valid = true;
    s = last_;
    return true;
  }
  bool commandJointPositions(const runtime::JointVector& q) override {
    ++commands_;
    last_command_ = q;
    if (!still_) q_ = q;
    return true;
  }
  /// From time @p t on, no new joint state arrives (negative: the link is up).
  void silenceFrom(double t) { silent_since_ = t; }
  int commands() const { return commands_; }
  const runtime::JointVector& lastCommand() const { return last_command_; }
  const runtime::JointVector& q() const { return q_; }

 private:
  const robot::RobotModel& model_;
  std::shared_ptr<FakeClock> clock_;
  bool still_;
  runtime::JointLimits limits_;
  runtime::JointVector q_, last_command_;
  runtime::JointState last_;
  std::uint64_t sequence_ = 0;
  double silent_since_ = -1.0;
  int commands_ = 0;
};

/// A camera at @p rate_hz showing @p image (shared, never reallocated).
class FakeCamera final : public runtime::CameraPort {
 public:
  FakeCamera(cv::Mat image, vision::CameraModel model, std::shared_ptr<FakeClock> clock, double rate_hz = 30.0)
      : image_(std::move(image)), model_(std::move(model)), clock_(std::move(clock)), rate_(rate_hz) {}
  std::string name() const override { return "fake-camera"; }
  bool latestFrame(runtime::Frame& f) override {
    const auto k = static_cast<std::uint64_t>(std::floor(clock_->now() * rate_ + 1e-9));
    f.image = image_;
    f.time_s = static_cast<double>(k) / rate_;
    f.sequence = k + 1;
    return true;
  }
  vision::CameraModel cameraModel() const override { return model_; }
  double frameRate() const override { return rate_; }
  void setImage(cv::Mat image) { image_ = std::move(image); }

 private:
  cv::Mat image_;
  vision::CameraModel model_;
  std::shared_ptr<FakeClock> clock_;
  double rate_;
};

/// A ventilator at a fixed rate whose cycles start at t = onset0 + n · period on the fake clock.
class FakeVentilator final : public runtime::VentilatorPort {
 public:
  FakeVentilator(std::shared_ptr<FakeClock> clock, double period_s, double onset0_s)
      : clock_(std::move(clock)), period_(period_s), onset0_(onset0_s) {}
  std::string name() const override { return "fake-ventilator"; }
  bool latestSync(servo::VentilatorSync& sync) override {
    const double n = std::floor((clock_->now() - onset0_) / period_);
    sync = {onset0_ + n * period_, period_, static_cast<std::uint64_t>(n + 1000), true};
    ++calls_;
    return true;
  }
  int calls() const { return calls_; }

 private:
  std::shared_ptr<FakeClock> clock_;
  double period_, onset0_;
  int calls_ = 0;
};

}  // namespace pivot::test
