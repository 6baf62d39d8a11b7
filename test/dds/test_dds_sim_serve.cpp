// `pivot sim-serve` in a child process, reached only through DDS (loopback): it is an lbr robot that
// publishes its state at the FRI period and obeys commands, a ros2 camera with camera_info, and it
// publishes ground truth. Killing it stops the states (what the runtime's robot watchdog acts on).
#include "dds_test_env.hpp"
#include "test_dds_support.hpp"

#include <pivot/dds/camera_backend.hpp>
#include <pivot/dds/peers.hpp>
#include <pivot/dds/ventilator_backend.hpp>
#include <pivot/dds/robot_backends.hpp>
#include <pivot/dds/sim_process.hpp>

#include <gtest/gtest.h>

namespace pivot::dds {
namespace {

using test::waitFor;

class DdsSimServe : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { test::useLoopback(); }
  void SetUp() override {
    domain_id_ = test::testDomainId();
    ns_ = test::testNamespace("lbr");
    topic_ = "/" + test::testNamespace("scope") + "/image_raw";
    sim_ = std::make_unique<SimServeProcess>(SimServeOptions{.pivot_executable = PIVOT_EXECUTABLE,
                                                             .domain = domain_id_,
                                                             .robot_ns = ns_,
                                                             .camera_topic = topic_,
                                                             .extra_arguments = {"--size", "240"}});
    domain_ = std::make_shared<Domain>(domain_id_);
    clock_ = std::make_shared<test::SteadyClock>();
  }
  int domain_id_ = 0;
  std::string ns_, topic_;
  std::unique_ptr<SimServeProcess> sim_;
  std::shared_ptr<Domain> domain_;
  std::shared_ptr<test::SteadyClock> clock_;
};

TEST_F(DdsSimServe, IsAnLbrRobotAndARos2CameraOverDds) {
  GroundTruthSubscriber truth(domain_);
  auto ventilator = makeRos2Ventilator(domain_, kVentilatorTopic, clock_);
  // Tolerant of a loaded test machine: this test is about the topics, the stale-state rule has its own.
  auto robot = makeLbrRobot(domain_, test::lbrModel(), clock_, {.ns = ns_, .stale_state_periods = 40.0});
  auto camera = makeRos2Camera(domain_, topic_, clock_);
  ASSERT_TRUE(robot->waitForFirstState(60.0)) << "no LBRState from pivot sim-serve";
  EXPECT_DOUBLE_EQ(robot->period(), 0.005) << "sample_time is the FRI period";

  // Obeys commands: move joint 1 by 0.05 rad, one guarded command per state.
  runtime::JointState state;
  ASSERT_TRUE(robot->latestJointState(state));
  runtime::JointVector target = state.position;
  target[0] += 0.05;
  std::uint64_t sequence = state.sequence;
  bool reached = false;
  for (int k = 0; k < 4000 && !reached; ++k) {  // ≤ 20 s of states
    ASSERT_TRUE(robot->waitForNewState(sequence, 2.0)) << "states stopped";
    robot->latestJointState(state);
    sequence = state.sequence;
    reached = (state.position - target).cwiseAbs().maxCoeff() < 1e-4;
    EXPECT_TRUE(robot->commandJointPositions(target));
  }
  EXPECT_TRUE(reached) << "measured " << state.position.transpose() << "\ntarget   " << target.transpose();
  EXPECT_EQ(robot->stats().states_refused, 0u);

  ASSERT_TRUE(camera->waitForFirstFrame(60.0)) << "no image from pivot sim-serve";
  runtime::Frame frame;
  ASSERT_TRUE(camera->latestFrame(frame));
  EXPECT_EQ(frame.image.cols, 240);
  EXPECT_EQ(frame.image.rows, 240);
  const vision::CameraModel model = camera->cameraModel();
  EXPECT_TRUE(model.valid());
  EXPECT_EQ(model.width, 240);
  EXPECT_GT(cv::mean(frame.image)[2], 5.0) << "the tissue is lit";
  EXPECT_EQ(camera->stats().frames_refused, 0u);

  ASSERT_TRUE(waitFor([&] { return truth.received() > 0; }, 10.0));
  GroundTruthSample sample;
  ASSERT_TRUE(truth.latest(sample));
  ASSERT_EQ(sample.q.size(), 7u);
  EXPECT_NEAR(sample.q[0], target[0], 1e-3) << "ground truth follows the arm";
  EXPECT_LT(sample.rcm_deviation_m, 0.05);

  // The patient's ventilator (realistic: 12 /min), once per breath: the onset within the last period.
  ASSERT_TRUE(waitFor([&] { return ventilator->stats().cycles_received > 0; }, 12.0)) << "no ventilator cycle";
  servo::VentilatorSync sync;
  ASSERT_TRUE(ventilator->latestSync(sync));
  EXPECT_DOUBLE_EQ(sync.period_s, 5.0);
  EXPECT_GE(clock_->now() - sync.cycle_start_s, 0.0);
  EXPECT_LT(clock_->now() - sync.cycle_start_s, sync.period_s + 1.0);
  EXPECT_EQ(ventilator->stats().cycles_refused, 0u);
}

TEST_F(DdsSimServe, KilledSimulatorStopsTheStates) {
  auto robot = makeLbrRobot(domain_, test::lbrModel(), clock_, {.ns = ns_});
  ASSERT_TRUE(robot->waitForFirstState(60.0));
  runtime::JointState state;
  ASSERT_TRUE(robot->latestJointState(state));
  ASSERT_TRUE(robot->waitForNewState(state.sequence, 2.0)) << "states keep coming while it runs";
  sim_->kill();
  EXPECT_FALSE(sim_->running());
  robot->latestJointState(state);
  const std::uint64_t last = state.sequence;
  EXPECT_FALSE(robot->waitForNewState(last, 0.6)) << "no state after the kill";
  EXPECT_GT(robot->stats().last_state_age_s, 0.5);
  EXPECT_FALSE(robot->commandJointPositions(state.position)) << "no command goes out on a stale state";
  EXPECT_NE(robot->stats().last_command_refusal.find("stale"), std::string::npos)
      << robot->stats().last_command_refusal;
}

}  // namespace
}  // namespace pivot::dds
