// The runtime's loop on test doubles of its ports (no simulator): pacing, the robot watchdog, the vision
// worker's newest-frame policy, determinism, the recorder, the factory's checks, and the allocation-free
// control path over 10 000 ticks of a servoing session. Closed loops on the simulator: test/apps.
#include <pivot/runtime/runtime.hpp>

#include "alloc_counter.hpp"
#include "runtime_rig.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace pivot {
namespace {

using runtime::RobotLink;
using test::cameraModel;
using test::Rig;
using servo::Reason;
using servo::SessionState;

TEST(Runtime, TicksOncePerRobotPeriodOnTheClock) {
  Rig rig;
  rig.rt->runFor(1.0);
  const runtime::Telemetry t = rig.rt->telemetry();
  EXPECT_EQ(t.ticks, 200u);
  EXPECT_EQ(rig.robot->commands(), 200);  // one command per new joint state
  EXPECT_NEAR(t.mean_period_s, 0.005, 1e-12);
  EXPECT_NEAR(t.time_s, 1.0, 1e-9);
  EXPECT_EQ(t.robot_link, RobotLink::Ok);
}

// The optional ventilator port (docs/method.md §respiratory-compensation): the runtime reads it every tick and
// hands each new cycle to the session, which stamps a captured view with the ventilator's phase at the frame's
// capture; without the port a view has no phase.
TEST(Runtime, HandsTheVentilatorsSyncToTheSession) {
  Rig rig(false, {}, 4.0);
  rig.rt->runFor(1.3);
  EXPECT_EQ(rig.ventilator->calls(), 260);  // once per tick
  ASSERT_TRUE(rig.rt->initialiseRcm());
  ASSERT_TRUE(rig.rt->capture());
  const servo::ViewGraph g = rig.rt->session().graphSnapshot();
  ASSERT_EQ(g.numViews(), 1);
  ASSERT_TRUE(g.view(0).breathing_phase_rad.has_value());
  EXPECT_NEAR(*g.view(0).breathing_phase_rad, servo::ventilatorPhase(0.3, 4.0, g.view(0).capture_time_s), 1e-12);
  EXPECT_GT(*g.view(0).breathing_phase_rad, 0.0);

  Rig none;
  none.rt->runFor(0.1);
  ASSERT_TRUE(none.rt->initialiseRcm());
  ASSERT_TRUE(none.rt->capture());
  EXPECT_FALSE(none.rt->session().graphSnapshot().view(0).breathing_phase_rad.has_value());
}

TEST(Runtime, RobotWatchdogHoldsAfterThreePeriodsAndFaultsRobotLostAtHalfASecond) {
  Rig rig;
  rig.rt->runFor(0.05);
  ASSERT_TRUE(rig.rt->initialiseRcm());
  servo::Vector6d pan = servo::Vector6d::Zero();
  pan[4] = 0.05;
  for (int k = 0; k < 10; ++k) {  // moving when the link drops
    ASSERT_TRUE(rig.rt->twist(pan));
    rig.rt->runFor(0.02);
  }
  ASSERT_TRUE(rig.rt->telemetry().moving);
  const double t_silent = rig.clock->now();
  rig.robot->silenceFrom(t_silent);
  const runtime::JointVector last_before = rig.robot->lastCommand();
  // Keep the operator's key pressed: only the watchdog may stop the motion.
  double hold_at = -1, lost_at = -1;
  while (rig.clock->now() - t_silent < 0.7) {
    rig.rt->twist(pan);
    rig.rt->runFor(0.005);
    const runtime::Telemetry t = rig.rt->telemetry();
    if (hold_at < 0 && t.robot_link == RobotLink::Hold) hold_at = t.time_s - t_silent;
    if (lost_at < 0 && t.robot_link == RobotLink::Lost) lost_at = t.time_s - t_silent;
    if (t.robot_link != RobotLink::Ok) {
      // Zero commanded motion: the command is the last one sent before the state stopped coming.
      ASSERT_FALSE(t.moving);
      ASSERT_EQ(t.qd_command_norm, 0.0);
      ASSERT_TRUE(rig.robot->lastCommand().isApprox(last_before, 0.0) || (rig.robot->lastCommand() - last_before).norm() < 1e-12);
    }
  }
  // The last state arrived at t_silent − 1 period at the latest; hold once more than 3 periods passed.
  EXPECT_GT(hold_at, 0.0);
  EXPECT_LE(hold_at, 3 * 0.005 + 0.005 + 1e-9);
  EXPECT_NEAR(lost_at, 0.5, 0.0051);
  const runtime::Telemetry t = rig.rt->telemetry();
  EXPECT_EQ(t.session.state, SessionState::Fault);
  EXPECT_EQ(t.session.reason, Reason::RobotLost);
  EXPECT_FALSE(rig.rt->clearFault()) << "the robot has not come back";

  // The robot comes back: still no motion until the operator clears the fault.
  rig.robot->silenceFrom(-1.0);
  for (int k = 0; k < 20; ++k) {
    rig.rt->twist(pan);
    rig.rt->runFor(0.005);
    ASSERT_FALSE(rig.rt->telemetry().moving);
  }
  EXPECT_EQ(rig.rt->telemetry().robot_link, RobotLink::Ok);
  EXPECT_EQ(rig.rt->telemetry().session.state, SessionState::Fault);
  EXPECT_TRUE(rig.rt->clearFault());
  ASSERT_TRUE(rig.rt->twist(pan));
  rig.rt->runFor(0.02);
  EXPECT_TRUE(rig.rt->telemetry().moving);
}

TEST(Runtime, RecorderWritesTheTimeSeriesAndEvents) {
  Rig rig;
  rig.startServo(10.0, 0.0);
  rig.rt->runFor(0.5);
  rig.rt->stop();
  rig.rt->runFor(0.1);
  const auto dir = std::filesystem::temp_directory_path() / ("pivot-recorder-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  rig.rt->recorder().writeCsv((dir / "ts.csv").string(), rig.model.jointNames());
  rig.rt->recorder().writeEvents((dir / "events.log").string());
  std::ifstream csv(dir / "ts.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find("q_" + rig.model.jointNames().front()), std::string::npos);
  int rows = 0;
  for (std::string line; std::getline(csv, line);) ++rows;
  EXPECT_EQ(static_cast<std::size_t>(rows), rig.rt->recorder().sampleCount());
  std::ifstream events(dir / "events.log");
  const std::string text((std::istreambuf_iterator<char>(events)), {});
  EXPECT_NE(text.find("session servoing"), std::string::npos);
  EXPECT_NE(text.find("session aborted (cancelled)"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(Runtime, ControlTickAllocatesNothingOver10000TicksOfAServo) {
  PIVOT_REQUIRE_ALLOCATION_COUNTING();
  for (const int depth : {1, 2}) {  // one frame in flight, and a pipeline of two (rings wrap)
    SCOPED_TRACE("vision_pipeline_depth " + std::to_string(depth));
    // A servo that never converges: the camera keeps showing a view 12 px off the stored one and the arm
    // stays put, so every tick runs the full path — joint state, vision result, PID step, command,
    // telemetry, recorder — while the worker analyses frames on its own thread.
    runtime::RuntimeOptions options;
    options.vision_latency_s = 0.2;  // keeps the test short; the worker's cost is not on the control path
    options.vision_pipeline_depth = depth;
    Rig rig(/*still_robot=*/true, options, /*ventilator_period_s=*/4.0);  // the ventilator port on the path too
    rig.startServo(12.0, 0.0);
    rig.rt->runFor(0.5);  // warm-up: first results, telemetry path capacity
    ASSERT_EQ(rig.rt->telemetry().session.state, SessionState::Servoing);
    const std::uint64_t ticks0 = rig.rt->telemetry().ticks;
    const std::size_t before = test::threadAllocationCount();  // the control path runs on this thread
    rig.rt->runFor(50.0);
    const std::size_t after = test::threadAllocationCount();
    const runtime::Telemetry t = rig.rt->telemetry();
    EXPECT_EQ(t.ticks - ticks0, 10000u);
    EXPECT_EQ(t.session.state, SessionState::Servoing) << servo::describe(t.session.reason);
    EXPECT_GT(t.frames_processed, 200u);
    EXPECT_TRUE(t.moving);
    EXPECT_EQ(after - before, 0u) << "heap allocations on the control path";
  }
}

TEST(BackendFactory, RefusesUnknownSchemesAndMismatchedArms) {
  const robot::RobotModel model = robot::loadEndoscopeRobot(test::urdfPath(), robot::tiltEndoscope());
  runtime::BackendFactory factory;
  runtime::BackendRequest request;
  request.model = &model;
  request.robot = "nope:x";
  try {
    factory.make(request);
    FAIL() << "unknown scheme accepted";
  } catch (const runtime::BackendError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown robot backend 'nope:x'"), std::string::npos) << e.what();
  }
  // A six-joint arm behind a seven-joint URDF.
  const robot::RobotModel six = robot::RobotModel::fromUrdfFile(test::urdfPath(), model.baseLink(), "lbr_link_6");
  ASSERT_EQ(six.nq(), 6);
  auto clock = std::make_shared<test::FakeClock>();
  factory.addRobot("fake6", [&](const std::string&, const runtime::BackendRequest&, runtime::Backends& b) {
    b.robot = std::make_shared<test::FakeRobot>(six, clock);
    b.camera = std::make_shared<test::FakeCamera>(cv::Mat(480, 480, CV_8UC3, cv::Scalar::all(0)), cameraModel(), clock);
    b.clock = clock;
  });
  request.robot = "fake6";
  try {
    factory.make(request);
    FAIL() << "DOF mismatch accepted";
  } catch (const runtime::BackendError& e) {
    EXPECT_NE(std::string(e.what()).find("has 6 joints, the URDF's chain has 7"), std::string::npos) << e.what();
  }
  EXPECT_EQ(runtime::splitBackendName("ros2:/endoscope/image_raw"),
            (std::pair<std::string, std::string>{"ros2", "/endoscope/image_raw"}));
}

}  // namespace
}  // namespace pivot
