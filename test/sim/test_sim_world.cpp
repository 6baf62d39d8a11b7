// The simulated world without rendering, in the exact world (ideal conditions): camera pose against the
// robot layer's FK, the FRI-like arm, limit violations, phantom repositioning about the trocar, scripted
// instruments, the texture seed. The conditions' effects: test_sim_conditions.cpp.
#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>
#include <pivot/sim/backend.hpp>
#include <pivot/sim/simulation.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace pivot::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

Options fastOptions() {
  Options o;
  o.texture_size_px = 128;  // the texture is irrelevant here; keep construction quick
  o.conditions = loadConditions("ideal");
  return o;
}

double rotationAngle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

TEST(SimWorld, CameraPoseEqualsRobotForwardKinematics) {
  for (const std::string scope : {"tilt", "straight"}) {
    Options o = fastOptions();
    o.scope = scope;
    Simulation sim(o);
    const robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::endoscopeByName(scope));
    robot::KinematicsData data(model);
    std::mt19937_64 random(42);  // seed 42: random configurations inside 80 % of the limits
    std::uniform_real_distribution<double> unit(-0.8, 0.8);
    for (int trial = 0; trial < 6; ++trial) {
      Eigen::VectorXd q = o.q_initial.size() ? o.q_initial : robot::authorsStartConfiguration();
      if (trial > 0) {
        for (int j = 0; j < model.nq(); ++j) q[j] = unit(random) * model.positionUpper()[j];
      }
      ASSERT_TRUE(sim.robot().commandJointPositions(q));
      sim.step(4.0);  // long enough at the velocity limits for any joint
      const servo::JointState state = sim.robot().readJointState();
      ASSERT_TRUE(state.valid);
      ASSERT_LT((state.position - q).norm(), 1e-9) << "the arm did not arrive";
      ASSERT_EQ(robot::forwardKinematics(model, data, state.position), robot::KinematicsStatus::Ok);
      const Eigen::Isometry3d& fk = data.linkPose(model.linkId(robot::endoscopeByName(scope).link_optical));
      const GroundTruth truth = sim.groundTruth();
      EXPECT_LT((truth.T_world_camera.translation() - fk.translation()).norm(), 1e-4) << scope << " trial " << trial;
      EXPECT_LT(rotationAngle(truth.T_world_camera.linear(), fk.linear()), 0.01 * kDeg) << scope << " trial " << trial;
    }
  }
}

TEST(SimWorld, TrocarIsTheTipAtTheStartAndRcmFollowsTheShaft) {
  Simulation sim(fastOptions());
  const GroundTruth start = sim.groundTruth();
  EXPECT_LT((start.p_trocar_world - start.T_world_camera.translation()).norm(), 1e-9);
  EXPECT_NEAR(start.insertion_m, 0.0, 1e-9);
  // Inserting along the axis keeps the RCM on the trocar.
  ASSERT_TRUE(sim.robot().commandJointPositions(sim.configurationAboutTrocar(0.06, 0.1, -0.05)));
  sim.step(2.0);
  const GroundTruth inserted = sim.groundTruth();
  EXPECT_NEAR(inserted.insertion_m, 0.06, 1e-5);
  EXPECT_LT(inserted.rcm_deviation_m, 1e-5);
  EXPECT_LT((inserted.p_trocar_world - start.p_trocar_world).norm(), 1e-12);
}

TEST(SimWorld, ArmTracksCommandsWithFirstOrderLag) {
  Options o = fastOptions();
  o.joint_time_constant_s = 0.005;
  Simulation sim(o);
  Eigen::VectorXd q = sim.robot().readJointState().position;
  const Eigen::VectorXd q0 = q;
  q[3] += 0.002;  // 0.4 rad/s over 5 ms: within every limit
  ASSERT_TRUE(sim.robot().commandJointPositions(q));
  sim.step(0.005);  // one time constant: about 63 %
  const double moved = sim.robot().readJointState().position[3] - q0[3];
  EXPECT_NEAR(moved / 0.002, 1.0 - std::exp(-1.0), 0.03);
  sim.step(0.1);
  EXPECT_NEAR(sim.robot().readJointState().position[3], q[3], 1e-9);
  EXPECT_EQ(sim.limitViolations().velocity, 0);
  EXPECT_EQ(sim.limitViolations().position, 0);
}

TEST(SimWorld, VelocityJumpIsCountedAndSaturated) {
  Options o = fastOptions();
  o.joint_time_constant_s = 0.0;
  Simulation sim(o);
  const Eigen::VectorXd q0 = sim.robot().readJointState().position;
  Eigen::VectorXd q = q0;
  q[0] += 0.1;  // 0.1 rad in one 5 ms FRI period = 20 rad/s, limit 1.71 rad/s
  EXPECT_TRUE(sim.robot().commandJointPositions(q));
  EXPECT_EQ(sim.limitViolations().velocity, 1);
  EXPECT_GT(sim.limitViolations().max_velocity_ratio, 10.0);
  sim.step(0.001);
  const double qd_max = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope()).velocityLimit()[0];
  EXPECT_NEAR(sim.robot().readJointState().position[0] - q0[0], qd_max * 0.001, 1e-12);
  // A step within the limit, 5 ms later, is not counted.
  sim.step(0.004);
  Eigen::VectorXd small = q;
  small[1] += 0.005;
  EXPECT_TRUE(sim.robot().commandJointPositions(small));
  EXPECT_EQ(sim.limitViolations().velocity, 1);
  sim.resetLimitViolations();
  EXPECT_EQ(sim.limitViolations().velocity, 0);
}

TEST(SimWorld, PositionLimitCommandIsRefusedAndTheArmHolds) {
  Simulation sim(fastOptions());
  const Eigen::VectorXd q0 = sim.robot().readJointState().position;
  Eigen::VectorXd q = q0;
  q[1] = 2.2;  // A2 limit ±120° = 2.094 rad
  EXPECT_FALSE(sim.robot().commandJointPositions(q));
  EXPECT_EQ(sim.limitViolations().position, 1);
  Eigen::VectorXd bad = q0;
  bad[2] = std::nan("");
  EXPECT_FALSE(sim.robot().commandJointPositions(bad));
  EXPECT_FALSE(sim.robot().commandJointPositions(Eigen::VectorXd::Zero(3)));
  EXPECT_EQ(sim.limitViolations().rejected, 3);
  sim.step(0.1);
  EXPECT_LT((sim.robot().readJointState().position - q0).norm(), 1e-12);
}

TEST(SimWorld, PhantomTurnsAndTiltsAboutTheTrocar) {
  Simulation sim(fastOptions());
  const GroundTruth rest = sim.groundTruth();
  // The instrument ports move with the phantom; the trocar and the phantom origin do not.
  sim.setInstrumentPose(0, {0.0, 0.0, 0.0});
  const Eigen::Vector3d port_rest = sim.groundTruth().T_world_instrument_tip[0].translation();
  sim.movePhantomTo({15 * kDeg, 0.0}, 2.0);
  sim.step(1.0);
  const double halfway = sim.phantomPose().rotation_rad;
  EXPECT_GT(halfway, 1 * kDeg);
  EXPECT_LT(halfway, 14 * kDeg);
  sim.step(1.5);
  EXPECT_NEAR(sim.phantomPose().rotation_rad, 15 * kDeg, 1e-12);
  sim.setPhantomPose({-10 * kDeg, 5 * kDeg});
  const GroundTruth moved = sim.groundTruth();
  EXPECT_LT((moved.p_trocar_world - rest.p_trocar_world).norm(), 1e-12);
  EXPECT_LT((moved.T_world_phantom.translation() - rest.p_trocar_world).norm(), 1e-12);
  EXPECT_NEAR(rotationAngle(moved.T_world_phantom.linear(), rest.T_world_phantom.linear()), std::hypot(10, 5) * kDeg,
              0.2 * kDeg);
  const Eigen::Vector3d port_moved = moved.T_world_instrument_tip[0].translation();
  EXPECT_GT((port_moved - port_rest).norm(), 0.01);
  // Distance of a phantom point to the trocar is preserved (a rigid motion about it).
  EXPECT_NEAR((port_moved - rest.p_trocar_world).norm(), (port_rest - rest.p_trocar_world).norm(), 1e-12);
}

TEST(SimWorld, InstrumentsFollowScriptedPaths) {
  Simulation sim(fastOptions());
  sim.setInstrumentPose(1, {0.0, 0.0, 0.0});
  const Eigen::Isometry3d port = sim.groundTruth().T_world_instrument_tip[1];
  sim.setInstrumentPath(1, {{1.0, {0.0, 0.0, 0.10}}, {2.0, {0.2, -0.1, 0.12}}});
  sim.advanceTo(0.5);
  EXPECT_NEAR(sim.instrumentPose(1).insertion_m, 0.05, 1e-9);  // from the pose at t = 0 to the first waypoint
  sim.advanceTo(1.0);
  const Eigen::Isometry3d tip = sim.groundTruth().T_world_instrument_tip[1];
  EXPECT_NEAR((tip.translation() - port.translation()).norm(), 0.10, 1e-9);
  EXPECT_NEAR((tip.translation() - port.translation()).normalized().dot(tip.linear().col(2)), 1.0, 1e-9);
  sim.advanceTo(1.5);
  const InstrumentPose mid = sim.instrumentPose(1);
  EXPECT_NEAR(mid.yaw_rad, 0.1, 1e-9);
  EXPECT_NEAR(mid.pitch_rad, -0.05, 1e-9);
  EXPECT_NEAR(mid.insertion_m, 0.11, 1e-9);
  sim.advanceTo(5.0);
  EXPECT_EQ(sim.instrumentPose(1), (InstrumentPose{0.2, -0.1, 0.12}));
  // Still pivoting at the port.
  const Eigen::Isometry3d end = sim.groundTruth().T_world_instrument_tip[1];
  const Eigen::Vector3d back = end.translation() - 0.12 * end.linear().col(2);
  EXPECT_LT((back - port.translation()).norm(), 1e-9);
  EXPECT_THROW(sim.setInstrumentPose(2, {}), std::out_of_range);
}

TEST(SimWorld, TimeAdvancesInPhysicsSteps) {
  Simulation sim(fastOptions());
  sim.step(0.0105);
  EXPECT_NEAR(sim.time(), 0.010, 1e-12);
  sim.clock().sleepUntil(0.5);
  EXPECT_NEAR(sim.clock().now(), 0.5, 1e-12);
  sim.advanceTo(0.2);  // never backwards
  EXPECT_NEAR(sim.time(), 0.5, 1e-12);
}

TEST(SimWorld, TextureIsDeterministicInItsSeed) {
  const cv::Mat a = generateTissueTexture(256, 3), b = generateTissueTexture(256, 3), c = generateTissueTexture(256, 4);
  ASSERT_EQ(a.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, c, cv::NORM_L1) / a.total(), 10.0);
}

TEST(SimWorld, WorldIsBuiltFromTheUrdfWithOnlyTheSelectedScope) {
  Simulation tilt(fastOptions());
  EXPECT_NE(tilt.mjcf().find("storz_tilt_endoscope_link_cm_optical"), std::string::npos);
  EXPECT_EQ(tilt.mjcf().find("\"storz_endoscope_link_1\""), std::string::npos);
  EXPECT_NE(tilt.mjcf().find("name=\"lbr_A4\" type=\"hinge\" axis=\"0 -1 0\""), std::string::npos);
}

// The simulator's backends include the patient's ventilator (docs/method.md §respiratory-compensation): its
// sync is the conditions' (sim::ventilatorSyncAt) on the backends' clock, for both time bases' factory path.
TEST(SimWorld, BackendsCarryTheVentilatorOfTheConditions) {
  BackendOptions o;
  o.sim = fastOptions();
  o.sim.conditions.patient.breathing_phase_rad = 0.4;
  o.sim.conditions.seed = 9;
  runtime::Backends b = makeBackends(o);
  ASSERT_TRUE(b.ventilator);
  b.clock->sleepUntil(7.3);
  servo::VentilatorSync sync;
  ASSERT_TRUE(b.ventilator->latestSync(sync));
  const servo::VentilatorSync expected = ventilatorSyncAt(o.sim.conditions.patient, 9, b.clock->now());
  EXPECT_EQ(sync.cycle_start_s, expected.cycle_start_s);
  EXPECT_EQ(sync.period_s, 5.0);
  EXPECT_LE(sync.cycle_start_s, b.clock->now());
}

}  // namespace
}  // namespace pivot::sim
