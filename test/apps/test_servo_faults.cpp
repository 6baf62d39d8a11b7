// Fault injection in closed loop, on the runtime with the simulator behind it: black frames, a frozen
// frame, homography failures, a NaN joint state, a cancel, and the robot's joint state ceasing to arrive,
// each mid-servo. The faults are injected by wrapping the simulator's ports, as a broken cable or camera
// would present them. After each the commanded velocity is exactly zero within one control period of the
// moment the design says, the arm stops, and the session ends in the designed state with the designed
// reason. Seed: sim noise seed 3.
#include <pivot/robot/endoscope.hpp>
#include <pivot/runtime/runtime.hpp>
#include <pivot/sim/backend.hpp>

#include <gtest/gtest.h>

#include <functional>
#include <limits>

namespace pivot {
namespace {

using servo::Reason;
using servo::SessionState;
constexpr double kPeriod = 0.005;

sim::Options simOptions() {
  sim::Options o;
  o.noise_seed = 3;
  return o;
}

// The simulator's camera with an injection point.
class CorruptibleCamera final : public runtime::CameraPort {
 public:
  explicit CorruptibleCamera(std::shared_ptr<runtime::CameraPort> inner) : inner_(std::move(inner)) {}
  std::string name() const override { return inner_->name(); }
  bool latestFrame(runtime::Frame& f) override {
    if (!inner_->latestFrame(f)) return false;
    if (corrupt) corrupt(f);
    return true;
  }
  vision::CameraModel cameraModel() const override { return inner_->cameraModel(); }
  double frameRate() const override { return inner_->frameRate(); }
  std::function<void(runtime::Frame&)> corrupt;

 private:
  std::shared_ptr<runtime::CameraPort> inner_;
};

// The simulator's arm with an injection point on its joint state.
class CorruptibleRobot final : public runtime::RobotPort {
 public:
  explicit CorruptibleRobot(std::shared_ptr<runtime::RobotPort> inner) : inner_(std::move(inner)) {}
  std::string name() const override { return inner_->name(); }
  int dof() const override { return inner_->dof(); }
  const std::vector<std::string>& jointNames() const override { return inner_->jointNames(); }
  const runtime::JointLimits& limits() const override { return inner_->limits(); }
  double period() const override { return inner_->period(); }
  bool latestJointState(runtime::JointState& s) override {
    if (silent) {  // the link is down: nothing new arrives
      s = last_;
      return last_.valid;
    }
    if (!inner_->latestJointState(s)) return false;
    if (corrupt) corrupt(s);
    last_ = s;
    return true;
  }
  bool commandJointPositions(const runtime::JointVector& q) override {
    last_command = q;
    return inner_->commandJointPositions(q);
  }
  std::function<void(runtime::JointState&)> corrupt;
  bool silent = false;
  runtime::JointVector last_command;

 private:
  std::shared_ptr<runtime::RobotPort> inner_;
  runtime::JointState last_;
};

struct ClosedLoop : ::testing::Test {
  robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope());
  runtime::Backends sim_ports = sim::makeBackends({.sim = simOptions()});
  std::shared_ptr<CorruptibleCamera> camera = std::make_shared<CorruptibleCamera>(sim_ports.camera);
  std::shared_ptr<CorruptibleRobot> robot = std::make_shared<CorruptibleRobot>(sim_ports.robot);
  std::unique_ptr<runtime::Runtime> rt;
  runtime::Telemetry last;

  void tick() {
    rt->runFor(kPeriod);
    rt->telemetry(last);
  }
  void drive(const servo::Vector6d& twist, double seconds) {
    for (double t = 0; t < seconds; t += kPeriod) {
      rt->twist(twist);
      tick();
    }
    rt->twist(servo::Vector6d::Zero());
    for (int k = 0; k < 20; ++k) tick();
  }
  runtime::WorldTruth truth() { return sim_ports.world->truth(); }

  // Insert, store a view, look away, start servoing back, and servo for 0.3 s.
  void SetUp() override {
    runtime::RuntimeOptions options;
    options.vision_latency_s = 0.0;  // every frame's result at the next tick
    rt = std::make_unique<runtime::Runtime>(model, robot::tiltEndoscope(),
                                            runtime::Backends{robot, camera, sim_ports.clock, sim_ports.world},
                                            servo::SessionParams{}, options);
    rt->start();
    tick();
    ASSERT_TRUE(rt->initialiseRcm());
    servo::Vector6d in = servo::Vector6d::Zero();
    in[2] = 0.02;
    drive(in, 3.5);
    for (int k = 0; k < 14; ++k) tick();
    const servo::Response captured = rt->capture();
    ASSERT_TRUE(captured) << servo::describe(captured.reason);
    servo::Vector6d away = servo::Vector6d::Zero();
    away[4] = 0.1;  // ω_y: 11.5° in 2 s
    drive(away, 2.0);
    ASSERT_TRUE(rt->execute(0));
    for (int k = 0; k < 60; ++k) tick();  // 0.3 s into a servo that takes about 1.5 s
    ASSERT_EQ(last.session.state, SessionState::Servoing);
    ASSERT_TRUE(last.moving) << "the servo should be moving before the fault";
  }

  // Runs until the session leaves servoing (or @p max_s); returns the time it took.
  double runUntilStopped(double max_s) {
    const double t0 = rt->clock().now();
    while (last.session.state == SessionState::Servoing && rt->clock().now() - t0 < max_s) tick();
    return rt->clock().now() - t0;
  }

  // Zero commanded velocity, and the arm at rest once its response has settled (realistic world: 10 ms
  // dead time and a 15 Hz second-order joint servo coast to the last command within ~150 ms).
  void expectArmStill() {
    EXPECT_FALSE(last.moving);
    EXPECT_EQ(last.qd_command_norm, 0.0);
    for (int k = 0; k < 60; ++k) tick();
    const Eigen::VectorXd q0 = truth().q;
    for (int k = 0; k < 10; ++k) tick();
    EXPECT_LT((truth().q - q0).cwiseAbs().maxCoeff(), 1e-6) << "the arm kept moving";
    const runtime::LimitViolationCounts v = sim_ports.world->limitViolations();
    EXPECT_EQ(v.position + v.velocity, 0);
  }

  // Ticks until @p seconds after the fault; expects zero velocity from one control period after @p hold_s.
  void expectHoldAfter(double hold_s, double seconds) {
    const double t0 = rt->clock().now();
    while (rt->clock().now() - t0 < seconds) {
      tick();
      if (rt->clock().now() - t0 > hold_s + 2 * kPeriod + 1.0 / 30.0) {
        ASSERT_FALSE(last.moving) << "still moving " << rt->clock().now() - t0 << " s after the fault";
        ASSERT_EQ(last.qd_command_norm, 0.0);
      }
    }
  }
};

TEST_F(ClosedLoop, BlackFramesHoldThenAbortAsHomographyLost) {
  camera->corrupt = [](runtime::Frame& f) {
    f.image = f.image.clone();
    f.image.setTo(cv::Scalar::all(0));
  };
  expectHoldAfter(rt->session().params().hold_after_s, 1.0);
  EXPECT_EQ(last.session.state, SessionState::Servoing);  // holding, not yet aborted
  runUntilStopped(5.0);
  EXPECT_EQ(last.session.state, SessionState::Aborted);
  EXPECT_EQ(last.session.reason, Reason::HomographyLost);
  expectArmStill();
}

TEST_F(ClosedLoop, FrozenFrameHoldsThenAbortsAsFramesLost) {
  runtime::Frame frozen;
  ASSERT_TRUE(camera->latestFrame(frozen));
  camera->corrupt = [frozen](runtime::Frame& f) { f = frozen; };  // the same frame, sequence included
  expectHoldAfter(rt->session().params().hold_after_s, 1.0);
  runUntilStopped(5.0);
  EXPECT_EQ(last.session.state, SessionState::Aborted);
  EXPECT_EQ(last.session.reason, Reason::FramesLost);
  expectArmStill();
}

TEST_F(ClosedLoop, HomographyFailuresHoldThenAbort) {
  // Frames keep coming, but show something unrelated to the stored view: features, no valid homography.
  cv::RNG rng(5);
  camera->corrupt = [&rng](runtime::Frame& f) {
    cv::Mat noise(f.image.size(), f.image.type());
    rng.fill(noise, cv::RNG::UNIFORM, 0, 255);
    cv::Mat out = f.image.clone();
    noise.copyTo(out, f.image > 0);  // keep the dark border: the field of view is still found
    f.image = out;
  };
  expectHoldAfter(rt->session().params().hold_after_s, 1.0);
  runUntilStopped(5.0);
  EXPECT_EQ(last.session.state, SessionState::Aborted);
  EXPECT_EQ(last.session.reason, Reason::HomographyLost);
  expectArmStill();
}

TEST_F(ClosedLoop, NanJointStateFaultsAtOnce) {
  robot->corrupt = [](runtime::JointState& js) { js.position[3] = std::numeric_limits<double>::quiet_NaN(); };
  tick();
  EXPECT_EQ(last.session.state, SessionState::Fault);
  EXPECT_EQ(last.session.reason, Reason::InvalidJointState);
  EXPECT_TRUE(last.q_command.allFinite());
  EXPECT_TRUE(robot->last_command.allFinite());
  robot->corrupt = nullptr;
  expectArmStill();
  EXPECT_EQ(rt->execute(0).reason, Reason::FaultActive);
}

TEST_F(ClosedLoop, CancelStopsWithinOneControlPeriod) {
  rt->stop();
  tick();
  EXPECT_EQ(last.session.state, SessionState::Aborted);
  EXPECT_EQ(last.session.reason, Reason::Cancelled);
  expectArmStill();
}

TEST_F(ClosedLoop, LostJointStateHoldsAfterThreePeriodsThenFaultsRobotLost) {
  const runtime::JointVector command_before = robot->last_command;
  robot->silent = true;  // the cable is pulled mid-servo
  const double t0 = rt->clock().now();
  double hold_at = -1.0, lost_at = -1.0;
  runtime::JointVector held;
  while (rt->clock().now() - t0 < 0.6) {
    tick();
    const double t = rt->clock().now() - t0;
    if (hold_at < 0 && last.robot_link == runtime::RobotLink::Hold) {
      hold_at = t;
      held = robot->last_command;
    }
    if (lost_at < 0 && last.robot_link == runtime::RobotLink::Lost) lost_at = t;
    if (hold_at >= 0) {  // zero commanded motion: the same set-point every period
      ASSERT_FALSE(last.moving);
      ASSERT_EQ((robot->last_command - held).cwiseAbs().maxCoeff(), 0.0) << "the held command changed at " << t << " s";
    }
  }
  EXPECT_GT(hold_at, 3 * kPeriod - 1e-9);
  EXPECT_LE(hold_at, 4 * kPeriod + 1e-9);
  EXPECT_NEAR(lost_at, 0.5, kPeriod + 1e-9);
  EXPECT_EQ(last.session.state, SessionState::Fault);
  EXPECT_EQ(last.session.reason, Reason::RobotLost);
  // The arm is at rest (it settled on the held set-point during the 0.5 s).
  const Eigen::VectorXd q_true = truth().q;
  for (int k = 0; k < 10; ++k) tick();
  EXPECT_LT((truth().q - q_true).cwiseAbs().maxCoeff(), 1e-6) << "the arm kept moving";
  (void)command_before;
  // The link returns: no motion until the operator clears the fault.
  robot->silent = false;
  for (int k = 0; k < 40; ++k) {
    tick();
    ASSERT_FALSE(last.moving);
  }
  EXPECT_EQ(last.session.state, SessionState::Fault);
  EXPECT_TRUE(rt->clearFault());
}

}  // namespace
}  // namespace pivot

namespace pivot {
namespace {

// The floor of the MPD: two frames of the same static view that differ only in sensor noise. The final
// convergence threshold (1.5 px) must sit above it, or convergence would be a matter of luck.
TEST(ServoAccuracy, MpdBetweenFramesOfAStaticViewIsBelowTheFinalThreshold) {
  sim::Simulation sim(simOptions());
  // Place the scope 7 cm beyond the trocar (the scenarios' overview depth) and let it settle.
  sim.robot().commandJointPositions(sim.configurationAboutTrocar(0.07));
  sim.step(0.2);
  const vision::CameraModel camera = sim::toVisionCameraModel(sim.endoscopeCameraModel());
  vision::Preprocessor pre(camera);
  vision::HomographyEstimator estimator;
  std::vector<double> mpd;
  servo::Frame first;
  ASSERT_TRUE(sim.endoscopeCamera().latestFrame(first));
  vision::ProcessedFrame a;
  ASSERT_EQ(pre.process(first.image, a), vision::PreprocessStatus::Ok);
  const vision::ViewFeatures target = estimator.describe(a.image);
  std::uint64_t previous = first.sequence;
  for (int k = 0; k < 10; ++k) {
    sim.step(1.0 / 30.0 + 0.002);
    servo::Frame frame;
    ASSERT_TRUE(sim.endoscopeCamera().latestFrame(frame));
    ASSERT_NE(frame.sequence, previous);
    previous = frame.sequence;
    vision::ProcessedFrame b;
    ASSERT_EQ(pre.process(frame.image, b), vision::PreprocessStatus::Ok);
    const vision::HomographyResult h = estimator.estimate(target, estimator.describe(b.image));
    ASSERT_TRUE(h.ok());
    mpd.push_back(h.mpd_px);
  }
  double mean = 0;
  for (double v : mpd) mean += v / static_cast<double>(mpd.size());
  std::fprintf(stderr, "MPD floor (static view, sensor noise only): mean %.3f px over %zu frames\n", mean, mpd.size());
  EXPECT_LT(mean, servo::SessionParams{}.mpd_final_px);
}

}  // namespace
}  // namespace pivot
