// Robot backends lbr and ros2-control against a peer arm in the same process (over DDS on loopback):
// state in, command out, refusal and counting of malformed states, the CommandGuard rule.
#include "dds_test_env.hpp"
#include "test_dds_support.hpp"

#include <pivot/dds/peers.hpp>
#include <pivot/dds/robot_backends.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace pivot::dds {
namespace {

using test::lbrModel;
using test::waitFor;

class DdsRobot : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { test::useLoopback(); }
  void SetUp() override {
    domain_ = std::make_shared<Domain>(test::testDomainId());
    clock_ = std::make_shared<test::SteadyClock>();
    ns_ = test::testNamespace("lbr");
  }
  LbrStateSample stateAt(const Eigen::VectorXd& q, double stamp) {
    LbrStateSample s;
    s.stamp_s = stamp;
    for (int j = 0; j < 7; ++j) s.measured_joint_position[j] = q[j];
    return s;
  }
  std::shared_ptr<Domain> domain_;
  std::shared_ptr<test::SteadyClock> clock_;
  std::string ns_;
};

TEST_F(DdsRobot, LbrStateInCommandOut) {
  LbrArmPeer arm(domain_, ns_);
  auto robot = makeLbrRobot(domain_, lbrModel(), clock_, {.ns = ns_, .stale_state_periods = 1e6});
  EXPECT_EQ(robot->name(), "lbr:" + ns_);
  EXPECT_EQ(robot->dof(), 7);
  ASSERT_TRUE(waitFor([&] { return arm.matchedPeers() == 2; }));
  runtime::JointState state;
  EXPECT_FALSE(robot->latestJointState(state));
  EXPECT_FALSE(robot->commandJointPositions(lbrModel().positionLower() * 0.0)) << "no state yet: refused";

  const Eigen::VectorXd q0 = robot::authorsStartConfiguration();
  LbrStateSample sample = stateAt(q0, 1000.0);
  sample.sample_time_s = 0.004;
  sample.external_torque = {1, 2, 3, 4, 5, 6, 7};
  arm.publishState(sample);
  ASSERT_TRUE(robot->waitForFirstState(2.0));
  ASSERT_TRUE(robot->latestJointState(state));
  EXPECT_TRUE(state.valid);
  EXPECT_EQ(state.sequence, 1u);
  EXPECT_TRUE(state.position.isApprox(q0, 0.0)) << state.position.transpose();
  EXPECT_DOUBLE_EQ(state.external_torque[6], 7.0);
  EXPECT_DOUBLE_EQ(robot->period(), 0.004);

  Eigen::VectorXd q1 = q0;
  q1[0] += 0.001;  // 0.25 rad/s over 4 ms: inside every joint's limit
  ASSERT_TRUE(robot->commandJointPositions(q1));
  std::array<double, 7> received{};
  ASSERT_TRUE(waitFor([&] { return arm.takeCommand(received); }));
  for (int j = 0; j < 7; ++j) EXPECT_DOUBLE_EQ(received[j], q1[j]);

  arm.publishState(stateAt(q1, 1000.004));
  ASSERT_TRUE(waitFor([&] { return robot->latestJointState(state) && state.sequence == 2; }));
  EXPECT_NEAR(state.velocity[0], 0.001 / 0.004, 1e-6) << "velocity from consecutive stamps";
  EXPECT_EQ(robot->stats().commands_published, 1u);
  EXPECT_EQ(robot->stats().states_refused, 0u);
}

TEST_F(DdsRobot, LbrRefusesMalformedStatesAndCountsThem) {
  LbrArmPeer arm(domain_, ns_);
  auto robot = makeLbrRobot(domain_, lbrModel(), clock_, {.ns = ns_, .stale_state_periods = 1e6});
  ASSERT_TRUE(waitFor([&] { return arm.matchedPeers() == 2; }));
  const Eigen::VectorXd q0 = robot::authorsStartConfiguration();
  arm.publishState(stateAt(q0, 50.0));
  ASSERT_TRUE(robot->waitForFirstState(2.0));

  LbrStateSample nan = stateAt(q0, 50.005);
  nan.measured_joint_position[3] = std::numeric_limits<double>::quiet_NaN();
  arm.publishState(nan);
  ASSERT_TRUE(waitFor([&] { return robot->stats().refused_non_finite == 1; }));
  LbrStateSample bad_period = stateAt(q0, 50.006);
  bad_period.sample_time_s = 0.0;
  arm.publishState(bad_period);
  ASSERT_TRUE(waitFor([&] { return robot->stats().refused_non_finite == 2; }));
  arm.publishState(stateAt(q0, 49.0));  // time backwards
  ASSERT_TRUE(waitFor([&] { return robot->stats().refused_time_backwards == 1; }));
  EXPECT_NE(robot->stats().last_refusal.find("backwards"), std::string::npos) << robot->stats().last_refusal;

  runtime::JointState state;
  ASSERT_TRUE(robot->latestJointState(state));
  EXPECT_EQ(state.sequence, 1u) << "refused states never replace the last good one";
  EXPECT_TRUE(state.position.allFinite());

  arm.publishState(stateAt(q0, 50.010));
  ASSERT_TRUE(waitFor([&] { return robot->latestJointState(state) && state.sequence == 2; }));
  const RobotBackendStats stats = robot->stats();
  EXPECT_EQ(stats.states_received, 2u);
  EXPECT_EQ(stats.states_refused, 3u);
}

TEST_F(DdsRobot, LbrRestartedArmStartsANewTimeBase) {
  auto robot = makeLbrRobot(domain_, lbrModel(), clock_, {.ns = ns_, .stale_state_periods = 1e6});
  const Eigen::VectorXd q0 = robot::authorsStartConfiguration();
  {
    LbrArmPeer arm(domain_, ns_);
    ASSERT_TRUE(waitFor([&] { return arm.matchedPeers() == 2; }));
    arm.publishState(stateAt(q0, 500.0));
    ASSERT_TRUE(robot->waitForFirstState(2.0));
  }
  LbrArmPeer restarted(domain_, ns_);
  ASSERT_TRUE(waitFor([&] { return restarted.matchedPeers() == 2; }));
  restarted.publishState(stateAt(q0, 1.0));
  runtime::JointState state;
  ASSERT_TRUE(waitFor([&] { return robot->latestJointState(state) && state.sequence == 2; }));
  EXPECT_EQ(robot->stats().refused_time_backwards, 0u);
}

TEST_F(DdsRobot, LbrRefusesAModelWithoutSevenJoints) {
  const std::string urdf = R"(<robot name="two">
    <link name="base"/><link name="a"/><link name="b"/>
    <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
      <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
    <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
      <limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>)";
  const robot::RobotModel two = robot::RobotModel::fromUrdfString(urdf, "base", "b");
  EXPECT_THROW(makeLbrRobot(domain_, two, clock_, {.ns = ns_, .stale_state_periods = 1e6}), std::invalid_argument);
}

TEST_F(DdsRobot, Ros2ControlMatchesJointsByNameAndCommandsInUrdfOrder) {
  const std::string ns = test::testNamespace("arm");
  Ros2ControlPeer arm(domain_, ns);
  auto robot = makeRos2ControlRobot(domain_, lbrModel(), clock_, {.ns = ns, .default_period_s = 0.01, .stale_state_periods = 1e6});
  ASSERT_TRUE(waitFor([&] { return arm.matchedPeers() == 2; }));
  const std::vector<std::string>& urdf_names = lbrModel().jointNames();
  // Reversed order and one joint the URDF does not have (a gripper).
  std::vector<std::string> names(urdf_names.rbegin(), urdf_names.rend());
  names.push_back("gripper_finger");
  std::vector<double> position;
  for (int j = 6; j >= 0; --j) position.push_back(0.1 * j);
  position.push_back(9.0);
  arm.publishJointState(names, position, 10.0);
  ASSERT_TRUE(robot->waitForFirstState(2.0));
  runtime::JointState state;
  ASSERT_TRUE(robot->latestJointState(state));
  for (int j = 0; j < 7; ++j) EXPECT_DOUBLE_EQ(state.position[j], 0.1 * j);
  EXPECT_DOUBLE_EQ(robot->period(), 0.01);

  runtime::JointVector q = state.position;
  q[6] += 0.002;
  ASSERT_TRUE(robot->commandJointPositions(q));
  std::vector<double> command;
  ASSERT_TRUE(waitFor([&] { return arm.takeCommand(command); }));
  ASSERT_EQ(command.size(), 7u);
  for (int j = 0; j < 7; ++j) EXPECT_DOUBLE_EQ(command[j], q[j]);
}

TEST_F(DdsRobot, Ros2ControlRefusesWrongLengthAndMissingJoints) {
  const std::string ns = test::testNamespace("arm");
  Ros2ControlPeer arm(domain_, ns);
  auto robot = makeRos2ControlRobot(domain_, lbrModel(), clock_, {.ns = ns, .stale_state_periods = 1e6});
  ASSERT_TRUE(waitFor([&] { return arm.matchedPeers() == 2; }));
  const std::vector<std::string>& names = lbrModel().jointNames();
  arm.publishJointState(names, std::vector<double>(6, 0.0), 1.0);  // 7 names, 6 positions
  ASSERT_TRUE(waitFor([&] { return robot->stats().refused_wrong_length == 1; }));
  std::vector<std::string> six(names.begin(), names.end() - 1);
  arm.publishJointState(six, std::vector<double>(6, 0.0), 1.1);
  ASSERT_TRUE(waitFor([&] { return robot->stats().refused_joint_names == 1; }));
  EXPECT_NE(robot->stats().last_refusal.find(names.back()), std::string::npos) << robot->stats().last_refusal;
  std::vector<double> with_nan(7, 0.0);
  with_nan[2] = std::numeric_limits<double>::infinity();
  arm.publishJointState(names, with_nan, 1.2);
  ASSERT_TRUE(waitFor([&] { return robot->stats().refused_non_finite == 1; }));
  runtime::JointState state;
  EXPECT_FALSE(robot->latestJointState(state)) << "no good state yet";
  arm.publishJointState(names, std::vector<double>(7, 0.0), 1.3);
  ASSERT_TRUE(robot->waitForFirstState(2.0));
  arm.publishJointState(names, std::vector<double>(7, 0.0), 1.25);
  ASSERT_TRUE(waitFor([&] { return robot->stats().refused_time_backwards == 1; }));
  EXPECT_EQ(robot->stats().states_refused, 4u);
  EXPECT_EQ(robot->stats().states_received, 1u);
}

TEST_F(DdsRobot, LbrRefusesCommandsOnAStaleState) {
  LbrArmPeer arm(domain_, ns_);
  auto robot = makeLbrRobot(domain_, lbrModel(), clock_, {.ns = ns_, .stale_state_periods = 3.0});
  ASSERT_TRUE(waitFor([&] { return arm.matchedPeers() == 2; }));
  const Eigen::VectorXd q0 = robot::authorsStartConfiguration();
  arm.publishState(stateAt(q0, 7.0));  // sample_time 5 ms: stale after 15 ms
  ASSERT_TRUE(robot->waitForFirstState(2.0));
  std::this_thread::sleep_for(std::chrono::milliseconds(40));
  EXPECT_FALSE(robot->commandJointPositions(q0));
  EXPECT_NE(robot->stats().last_command_refusal.find("stale"), std::string::npos);
  EXPECT_EQ(robot->stats().commands_published, 0u);
  std::array<double, 7> received{};
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_FALSE(arm.takeCommand(received)) << "nothing was published";
}

// ---- CommandGuard ----

GuardLimits unitLimits() {
  GuardLimits limits;
  limits.position_lower = JointVector::Constant(3, -1.0);
  limits.position_upper = JointVector::Constant(3, 1.0);
  limits.velocity = JointVector::Constant(3, 2.0);  // 2 rad/s × 5 ms = 0.01 rad per step
  return limits;
}

TEST(CommandGuard, AcceptsScalesAndRefuses) {
  const CommandGuard guard(unitLimits(), 0.9);
  const JointVector q_measured = JointVector::Zero(3);
  JointVector q_out = JointVector::Constant(3, 42.0);
  JointVector small(3);
  small << 0.005, -0.008, 0.0;
  EXPECT_EQ(guard.apply(small, q_measured, 0.005, q_out), GuardResult::kAccepted);
  EXPECT_TRUE(q_out.isApprox(small));

  JointVector big(3);
  big << 0.05, -0.02, 0.0;  // 5× the allowed step on joint 0
  EXPECT_EQ(guard.apply(big, q_measured, 0.005, q_out), GuardResult::kScaled);
  EXPECT_NEAR(q_out[0], 0.9 * 0.01, 1e-12);
  EXPECT_NEAR(q_out[1] / q_out[0], big[1] / big[0], 1e-12) << "same direction";
  EXPECT_TRUE(satisfiesCommandGuard(q_out, q_measured, unitLimits(), 0.005));
  EXPECT_FALSE(satisfiesCommandGuard(big, q_measured, unitLimits(), 0.005));

  q_out.setConstant(42.0);
  JointVector outside(3);
  outside << 1.001, 0.0, 0.0;
  EXPECT_EQ(guard.apply(outside, JointVector::Constant(3, 0.999), 0.005, q_out), GuardResult::kOutsideLimits);
  JointVector nan = small;
  nan[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(guard.apply(nan, q_measured, 0.005, q_out), GuardResult::kNonFinite);
  EXPECT_EQ(guard.apply(JointVector::Zero(2), q_measured, 0.005, q_out), GuardResult::kWrongSize);
  EXPECT_EQ(q_out[0], 42.0) << "refusals leave the output untouched";
}

// The replay of item 2 of the issue: a servo in joint space, deliberately too fast for the arm (seeded
// random targets, seed 11), runs through the lbr backend against an arm that publishes its state every
// 5 ms and tracks what it is commanded. Every command the arm receives is checked against the stack's
// CommandGuard rule with the state the arm held when it arrived; the servo still reaches its targets.
TEST_F(DdsRobot, CommandGuardReplayEveryPublishedCommandPassesTheStacksRule) {
  const robot::RobotModel& model = lbrModel();
  const GuardLimits limits = guardLimits(model);
  const double sample_time = 0.005;
  LbrArmPeer arm(domain_, ns_);
  auto robot = makeLbrRobot(domain_, model, clock_, {.ns = ns_, .stale_state_periods = 1e6});
  ASSERT_TRUE(waitFor([&] { return arm.matchedPeers() == 2; }));

  std::mutex arm_mutex;
  JointVector q_arm = robot::authorsStartConfiguration();
  int violations = 0, checked = 0;
  arm.setCommandCallback([&](const std::array<double, 7>& command) {
    std::lock_guard lock(arm_mutex);
    JointVector q_cmd(7);
    for (int j = 0; j < 7; ++j) q_cmd[j] = command[j];
    ++checked;
    if (!satisfiesCommandGuard(q_cmd, q_arm, limits, sample_time)) {
      ++violations;
      return;  // the stack would refuse it (and stop)
    }
    q_arm = q_cmd;  // position mode: the arm is where it was commanded at the next sample
  });

  std::mt19937 rng(11);
  std::vector<JointVector> targets;
  for (int k = 0; k < 3; ++k) {
    JointVector t(7);
    for (int j = 0; j < 7; ++j) {
      std::uniform_real_distribution<double> in(0.8 * model.positionLower()[j], 0.8 * model.positionUpper()[j]);
      t[j] = 0.5 * robot::authorsStartConfiguration()[j] + 0.5 * in(rng);
    }
    targets.push_back(t);
  }

  std::atomic<bool> running{true};
  std::thread arm_thread([&] {
    double stamp = 2000.0;
    while (running) {
      LbrStateSample s;
      {
        std::lock_guard lock(arm_mutex);
        s = stateAt(q_arm, stamp);
      }
      s.sample_time_s = sample_time;
      arm.publishState(s);
      stamp += sample_time;
      std::this_thread::sleep_for(std::chrono::microseconds(5000));
    }
  });

  // The servo: a proportional joint-space step with a gain far above what the arm allows.
  std::size_t target = 0;
  std::uint64_t last_sequence = 0;
  int steps = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  runtime::JointState state;
  while (target < targets.size() && std::chrono::steady_clock::now() < deadline) {
    if (!robot->latestJointState(state) || state.sequence == last_sequence) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      continue;
    }
    last_sequence = state.sequence;
    const JointVector error = targets[target] - state.position;
    if (error.cwiseAbs().maxCoeff() < 1e-4) {
      ++target;
      continue;
    }
    const JointVector q_cmd = state.position + 0.8 * error;  // 0.8 per 5 ms: ≫ v_max on far targets
    EXPECT_TRUE(robot->commandJointPositions(q_cmd));
    ++steps;
  }
  running = false;
  arm_thread.join();

  EXPECT_EQ(target, targets.size()) << "the servo reached every target";
  EXPECT_GT(steps, 100);
  const RobotBackendStats stats = robot->stats();
  EXPECT_GT(stats.commands_scaled, 50u) << "the replay did exercise the velocity bound";
  std::lock_guard lock(arm_mutex);
  EXPECT_GT(checked, 100);
  EXPECT_EQ(violations, 0) << "of " << checked << " commands";
}

}  // namespace
}  // namespace pivot::dds
