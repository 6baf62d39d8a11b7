// Fault injection in closed loop (simulator + servo session): black frames, a frozen frame, homography
// failures, a NaN joint state and a cancel, each mid-servo. After each the commanded velocity is exactly
// zero within one control period of the moment the design says, the arm stops, and the session ends in
// the designed state with the designed reason. Seed: sim noise seed 3.
#include <pivot/robot/endoscope.hpp>
#include <pivot/servo/session.hpp>
#include <pivot/sim/simulation.hpp>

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

struct ClosedLoop : ::testing::Test {
  sim::Simulation sim{simOptions()};
  robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope());
  servo::ServoSession session{model, robot::tiltEndoscope(), sim::toVisionCameraModel(sim.endoscopeCameraModel())};
  std::uint64_t last_sequence = 0;
  servo::ControlCommand last;
  // Injection points: replace the frame or the joint state before the session sees them.
  std::function<void(servo::Frame&)> corrupt_frame;
  std::function<void(servo::JointState&)> corrupt_state;

  void tick(bool vision = true) {
    sim.advanceTo(sim.time() + kPeriod);
    servo::JointState js = sim.robot().readJointState();
    if (corrupt_state) corrupt_state(js);
    if (vision) {
      servo::Frame frame;
      if (sim.endoscopeCamera().latestFrame(frame) && frame.sequence != last_sequence) {
        last_sequence = frame.sequence;
        if (corrupt_frame) corrupt_frame(frame);
        session.processFrame(frame);
      }
    }
    last = session.controlStep(js);
    sim.robot().commandJointPositions(last.q_command);
  }
  void drive(const servo::Vector6d& twist, double seconds) {
    for (double t = 0; t < seconds; t += kPeriod) {
      session.setManualTwist(twist, sim.time());
      tick(false);
    }
    session.setManualTwist(servo::Vector6d::Zero(), sim.time());
    for (int k = 0; k < 20; ++k) tick(false);
  }

  // Insert, store a view, look away, start servoing back, and servo for 0.3 s.
  void SetUp() override {
    tick(false);
    ASSERT_TRUE(session.initialiseRcm(sim.robot().readJointState()));
    servo::Vector6d in = servo::Vector6d::Zero();
    in[2] = 0.02;
    drive(in, 3.5);
    for (int k = 0; k < 14; ++k) tick(false);
    servo::Frame frame;
    ASSERT_TRUE(sim.endoscopeCamera().latestFrame(frame));
    const servo::Response captured = session.capture(frame, sim.robot().readJointState());
    ASSERT_TRUE(captured) << servo::describe(captured.reason);
    servo::Vector6d away = servo::Vector6d::Zero();
    away[4] = 0.1;  // ω_y: 11.5° in 2 s
    drive(away, 2.0);
    ASSERT_TRUE(session.execute(0));
    for (int k = 0; k < 60; ++k) tick();  // 0.3 s into a servo that takes about 1.5 s
    ASSERT_EQ(session.feedback().state, SessionState::Servoing);
    ASSERT_TRUE(last.moving) << "the servo should be moving before the fault";
  }

  // Runs until the session leaves servoing (or @p max_s); returns the time it took.
  double runUntilStopped(double max_s) {
    const double t0 = sim.time();
    while (session.feedback().state == SessionState::Servoing && sim.time() - t0 < max_s) tick();
    return sim.time() - t0;
  }

  // Zero commanded velocity, and the arm at rest once its tracking lag (τ = 5 ms) has decayed.
  void expectArmStill() {
    EXPECT_FALSE(last.moving);
    EXPECT_TRUE(last.qd_command.isZero(0.0));
    for (int k = 0; k < 8; ++k) tick();
    const Eigen::VectorXd q0 = sim.groundTruth().q;
    for (int k = 0; k < 10; ++k) tick();
    EXPECT_LT((sim.groundTruth().q - q0).cwiseAbs().maxCoeff(), 1e-6) << "the arm kept moving";
    EXPECT_EQ(sim.limitViolations().position + sim.limitViolations().velocity, 0);
  }

  // Ticks until @p seconds after the fault; expects zero velocity from one control period after @p hold_s.
  void expectHoldAfter(double hold_s, double seconds) {
    const double t0 = sim.time();
    while (sim.time() - t0 < seconds) {
      tick();
      if (sim.time() - t0 > hold_s + 2 * kPeriod + 1.0 / 30.0) {
        ASSERT_FALSE(last.moving) << "still moving " << sim.time() - t0 << " s after the fault";
        ASSERT_TRUE(last.qd_command.isZero(0.0));
      }
    }
  }
};

TEST_F(ClosedLoop, BlackFramesHoldThenAbortAsHomographyLost) {
  corrupt_frame = [](servo::Frame& f) { f.image.setTo(cv::Scalar::all(0)); };
  expectHoldAfter(session.params().hold_after_s, 1.0);
  EXPECT_EQ(session.feedback().state, SessionState::Servoing);  // holding, not yet aborted
  runUntilStopped(5.0);
  EXPECT_EQ(session.feedback().state, SessionState::Aborted);
  EXPECT_EQ(session.feedback().reason, Reason::HomographyLost);
  expectArmStill();
}

TEST_F(ClosedLoop, FrozenFrameHoldsThenAbortsAsFramesLost) {
  servo::Frame frozen;
  ASSERT_TRUE(sim.endoscopeCamera().latestFrame(frozen));
  corrupt_frame = [frozen](servo::Frame& f) { f = frozen; };  // the same frame, sequence included
  expectHoldAfter(session.params().hold_after_s, 1.0);
  runUntilStopped(5.0);
  EXPECT_EQ(session.feedback().state, SessionState::Aborted);
  EXPECT_EQ(session.feedback().reason, Reason::FramesLost);
  expectArmStill();
}

TEST_F(ClosedLoop, HomographyFailuresHoldThenAbort) {
  // Frames keep coming, but show something unrelated to the stored view: features, no valid homography.
  cv::RNG rng(5);
  corrupt_frame = [&rng](servo::Frame& f) {
    cv::Mat noise(f.image.size(), f.image.type());
    rng.fill(noise, cv::RNG::UNIFORM, 0, 255);
    noise.copyTo(f.image, f.image > 0);  // keep the dark border: the field of view is still found
  };
  expectHoldAfter(session.params().hold_after_s, 1.0);
  runUntilStopped(5.0);
  EXPECT_EQ(session.feedback().state, SessionState::Aborted);
  EXPECT_EQ(session.feedback().reason, Reason::HomographyLost);
  expectArmStill();
}

TEST_F(ClosedLoop, NanJointStateFaultsAtOnce) {
  corrupt_state = [](servo::JointState& js) { js.position[3] = std::numeric_limits<double>::quiet_NaN(); };
  tick();
  EXPECT_EQ(session.feedback().state, SessionState::Fault);
  EXPECT_EQ(session.feedback().reason, Reason::InvalidJointState);
  EXPECT_TRUE(last.q_command.allFinite());
  expectArmStill();
  EXPECT_EQ(session.execute(0).reason, Reason::FaultActive);
}

TEST_F(ClosedLoop, CancelStopsWithinOneControlPeriod) {
  session.cancel();
  tick();
  EXPECT_EQ(session.feedback().state, SessionState::Aborted);
  EXPECT_EQ(session.feedback().reason, Reason::Cancelled);
  expectArmStill();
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
