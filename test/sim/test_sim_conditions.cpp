// The conditions of the simulated world without rendering: loading and overriding them, the true arm's
// kinematic errors, the FRI response (dead time, second-order servo), the encoders, the CommandGuard,
// breathing, the compliant wall and the external torque it causes.
#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>
#include <pivot/sim/simulation.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <numeric>

namespace pivot::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

/// Conditions with every effect off except the ones a test switches on.
Options exactWorld() {
  Options o;
  o.texture_size_px = 128;
  o.conditions = loadConditions("ideal");
  return o;
}

Options realisticWorld(std::uint64_t seed = 1) {
  Options o;
  o.texture_size_px = 128;
  o.conditions.seed = seed;
  return o;
}

// ---------------------------------------------------------------- files and overrides

TEST(SimConditions, NamedConditionsLoadAndRealisticIsTheDefault) {
  const std::vector<std::string> names = conditionNames();
  for (const char* name : {"ideal", "realistic", "harsh"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), name), names.end()) << name;
  }
  const Conditions realistic = loadConditions("realistic");
  EXPECT_EQ(toYaml(realistic), toYaml(Options{}.conditions)) << "realistic.yaml must be the code defaults";
  const Conditions ideal = loadConditions("ideal");
  EXPECT_EQ(ideal.name, "ideal");
  EXPECT_EQ(ideal.arm.dead_time_s, 0.0);
  EXPECT_EQ(ideal.image.jpeg_quality, 0);
  EXPECT_FALSE(ideal.arm.command_guard);
  const Conditions harsh = loadConditions("harsh");
  EXPECT_GT(harsh.arm.dead_time_s, realistic.arm.dead_time_s);
  EXPECT_GT(harsh.patient.port_amplitude_m, realistic.patient.port_amplitude_m);
}

TEST(SimConditions, OverridesAndYamlRoundTrip) {
  Conditions c = loadConditions("realistic");
  applyConditionOverride(c, "arm.dead_time_s=0.02");
  applyConditionOverride(c, "image.jpeg_quality=50");
  applyConditionOverride(c, "arm.command_guard=false");
  applyConditionOverride(c, "seed=9");
  EXPECT_EQ(c.arm.dead_time_s, 0.02);
  EXPECT_EQ(c.image.jpeg_quality, 50);
  EXPECT_FALSE(c.arm.command_guard);
  EXPECT_EQ(c.seed, 9u);
  Conditions back;
  applyConditionsYaml(back, toYaml(c));
  EXPECT_EQ(toYaml(back), toYaml(c));
}

TEST(SimConditions, BadInputIsRefusedWithTheReasonAndChangesNothing) {
  Conditions c = loadConditions("realistic");
  const std::string before = toYaml(c);
  auto refused = [&](auto&& f, const std::string& words) {
    try {
      f();
      ADD_FAILURE() << "accepted, expected: " << words;
    } catch (const ConditionsError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
    EXPECT_EQ(toYaml(c), before);
  };
  refused([&] { applyConditionOverride(c, "arm.dead_time=0.02"); }, "unknown field 'arm.dead_time'");
  refused([&] { applyConditionOverride(c, "arm.dead_time_s=fast"); }, "not a number");
  refused([&] { applyConditionOverride(c, "arm.dead_time_s=-1"); }, "outside");
  refused([&] { applyConditionOverride(c, "arm.dead_time_s"); }, "field=value");
  refused([&] { applyConditionOverride(c, "image.jpeg_quality=50.5"); }, "integer");
  // A file with one bad field applies none of its fields.
  refused([&] { applyConditionsYaml(c, "arm:\n  dead_time_s: 0.05\n  bogus: 1\n"); }, "unknown field 'arm.bogus'");
  refused([&] { applyConditionsYaml(c, "arm: [1, 2"); }, "not valid YAML");
  refused([&] { c = loadConditions("no_such_condition"); }, "known: harsh, ideal, realistic");
}

// ---------------------------------------------------------------- the true arm

TEST(SimConditions, IdealConditionsReproduceTheExactWorld) {
  // Joint states of the exact world, recorded from the simulator before conditions existed (first-order
  // lag τ = 5 ms, saturation at the URDF speed limits): a command of +0.002 rad on A4, 5 ms later and
  // 100 ms later.
  Simulation sim(exactWorld());
  const servo::JointState start = sim.robot().readJointState();
  Eigen::VectorXd q = start.position;
  q[3] += 0.002;
  ASSERT_TRUE(sim.robot().commandJointPositions(q));
  sim.step(0.005);
  const servo::JointState s = sim.robot().readJointState();
  EXPECT_NEAR(s.position[3] - start.position[3], 0.002 * (1.0 - std::exp(-1.0)), 1e-15);
  EXPECT_EQ(s.external_torque.size(), 0);
  EXPECT_EQ(s.sequence, 5u);  // a state per physics step
  sim.step(0.1);
  EXPECT_NEAR(sim.robot().readJointState().position[3], q[3], 1e-11);
  const GroundTruth truth = sim.groundTruth();
  EXPECT_EQ(truth.wall_force_n, 0.0);
  EXPECT_EQ(truth.joint_offset_rad.norm(), 0.0);
  EXPECT_LT((truth.p_trocar_world - truth.p_port_rest_world).norm(), 1e-15);
  // No kinematic error: the world's camera is the model's FK (to MJCF text precision).
  const robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope());
  robot::KinematicsData data(model);
  robot::forwardKinematics(model, data, sim.robot().readJointState().position);
  EXPECT_LT((data.linkPose(model.linkId(robot::tiltEndoscope().link_optical)).translation() -
             truth.T_world_camera.translation()).norm(), 1e-7);
}

TEST(SimConditions, KinematicErrorsAreSeededDrawsOfTheirSigma) {
  // 12 seeds (1…12): the drawn joint offsets and hand-eye errors have the configured σ, the same seed
  // gives the same arm, and the true camera differs from the model's FK by about the hand-eye error.
  const robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope());
  robot::KinematicsData data(model);
  const ArmConditions arm;
  double sum_offset2 = 0, sum_t2 = 0, sum_r2 = 0, sum_fk = 0;
  int n_offset = 0, n_he = 0;
  for (std::uint64_t seed = 1; seed <= 12; ++seed) {
    Options o = realisticWorld(seed);
    o.endoscope_size_px = 96;  // optics precomputation is irrelevant here
    o.conditions.patient = loadConditions("ideal").patient;  // a still patient: truth = geometry only
    Simulation sim(o);
    const GroundTruth g = sim.groundTruth();
    for (Eigen::Index j = 0; j < g.joint_offset_rad.size(); ++j) sum_offset2 += std::pow(g.joint_offset_rad[j], 2);
    n_offset += static_cast<int>(g.joint_offset_rad.size());
    sum_t2 += g.hand_eye_error.translation().squaredNorm();
    sum_r2 += std::pow(Eigen::AngleAxisd(g.hand_eye_error.linear()).angle(), 2);
    n_he += 3;
    robot::forwardKinematics(model, data, g.q);
    sum_fk += (data.linkPose(model.linkId(robot::tiltEndoscope().link_optical)).translation() -
               g.T_world_camera.translation()).norm();
    if (seed == 3) {
      Simulation again(o);
      EXPECT_EQ(again.groundTruth().joint_offset_rad, g.joint_offset_rad);
      EXPECT_TRUE(again.groundTruth().T_world_camera.isApprox(g.T_world_camera, 1e-15));
      EXPECT_EQ(again.mjcf(), sim.mjcf());
    }
  }
  const double sigma_offset = std::sqrt(sum_offset2 / n_offset);
  EXPECT_NEAR(sigma_offset / arm.joint_offset_sigma_rad, 1.0, 0.2);
  EXPECT_NEAR(std::sqrt(sum_t2 / n_he) / arm.hand_eye_translation_sigma_m, 1.0, 0.3);
  EXPECT_NEAR(std::sqrt(sum_r2 / n_he) / arm.hand_eye_rotation_sigma_rad, 1.0, 0.3);
  // The camera sits ~0.3 m beyond the mount: the mount's rotation error dominates (~0.3° × 0.3 m ≈ 1.5 mm).
  const double mean_fk = sum_fk / 12;
  EXPECT_GT(mean_fk, 0.5e-3);
  EXPECT_LT(mean_fk, 6e-3);
}

TEST(SimConditions, DeadTimeFromCommandToMotion) {
  Options o = exactWorld();
  o.conditions.arm.dead_time_s = 0.010;
  o.conditions.arm.servo_natural_frequency_hz = 15.0;
  Simulation sim(o);
  sim.step(0.0123);
  const Eigen::VectorXd q0 = sim.groundTruth().q;
  Eigen::VectorXd q = q0;
  q[0] += 0.005;
  const double t_command = sim.time();
  ASSERT_TRUE(sim.robot().commandJointPositions(q));
  double t_motion = -1;
  for (int k = 0; k < 100 && t_motion < 0; ++k) {
    sim.step(0.001);
    if (std::abs(sim.groundTruth().q[0] - q0[0]) > 1e-12) t_motion = sim.time();
  }
  // Motion starts in the physics step at the end of the dead time.
  EXPECT_NEAR(t_motion - t_command, 0.010, 1e-9);
}

TEST(SimConditions, SecondOrderServoStepResponse) {
  // Exact world except the servo: ω = 2π·15 Hz, ζ = 0.9, no dead time. A 0.01 rad step on A2 against
  // the analytic underdamped step response 1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t).
  Options o = exactWorld();
  o.conditions.arm.servo_natural_frequency_hz = 15.0;
  o.conditions.arm.servo_damping_ratio = 0.9;
  Simulation sim(o);
  const Eigen::VectorXd q0 = sim.groundTruth().q;
  Eigen::VectorXd q = q0;
  const double step = 0.01;
  q[1] += step;
  ASSERT_TRUE(sim.robot().commandJointPositions(q));
  const double w = 2 * M_PI * 15.0, zeta = 0.9, wd = w * std::sqrt(1 - zeta * zeta);
  double overshoot = 0.0, worst = 0.0;
  for (int k = 1; k <= 300; ++k) {
    sim.step(0.001);
    const double t = sim.time();
    const double expected =
        1 - std::exp(-zeta * w * t) * (std::cos(wd * t) + zeta / std::sqrt(1 - zeta * zeta) * std::sin(wd * t));
    const double actual = (sim.groundTruth().q[1] - q0[1]) / step;
    worst = std::max(worst, std::abs(actual - expected));
    overshoot = std::max(overshoot, actual - 1.0);
  }
  EXPECT_LT(worst, 0.04);          // semi-implicit Euler at 1 kHz against the continuous response
  EXPECT_LT(overshoot, 0.01);      // ζ = 0.9: 0.15 % in theory
  EXPECT_NEAR((sim.groundTruth().q[1] - q0[1]) / step, 1.0, 1e-3);
}

TEST(SimConditions, EncoderQuantisationAndNoise) {
  Options o = exactWorld();
  o.conditions.arm.measurement_period_s = 0.005;
  o.conditions.arm.encoder_resolution_rad = 1e-5;
  Simulation quantised(o);
  quantised.step(0.05);
  const servo::JointState s = quantised.robot().readJointState();
  EXPECT_EQ(s.sequence, 11u);  // t = 0 and every 5 ms
  EXPECT_NEAR(s.time_s, 0.05, 1e-12);
  for (Eigen::Index j = 0; j < s.position.size(); ++j) {
    EXPECT_NEAR(s.position[j] / 1e-5, std::round(s.position[j] / 1e-5), 1e-6);
    EXPECT_LE(std::abs(s.position[j] - quantised.groundTruth().q[j]), 0.5e-5 + 1e-12);
  }
  // Noise: σ of the measured minus the true position over 200 samples × 7 joints (seed 1).
  o.conditions.arm.encoder_resolution_rad = 0.0;
  o.conditions.arm.encoder_noise_sigma_rad = 5e-6;
  Simulation noisy(o);
  double sum2 = 0;
  int n = 0;
  for (int k = 0; k < 200; ++k) {
    noisy.step(0.005);
    const servo::JointState m = noisy.robot().readJointState();
    sum2 += (m.position - noisy.groundTruth().q).squaredNorm();
    n += static_cast<int>(m.position.size());
  }
  EXPECT_NEAR(std::sqrt(sum2 / n) / 5e-6, 1.0, 0.1);
}

TEST(SimConditions, CommandGuardFaultsTheArm) {
  Options o = exactWorld();
  o.conditions.arm.command_guard = true;
  {
    Simulation sim(o);
    const Eigen::VectorXd q0 = sim.robot().readJointState().position;
    Eigen::VectorXd q = q0;
    q[1] = 2.2;  // A2 limit ±120° = 2.094 rad
    EXPECT_FALSE(sim.robot().commandJointPositions(q));
    EXPECT_FALSE(sim.robot().readJointState().valid);
    const GroundTruth g = sim.groundTruth();
    EXPECT_TRUE(g.arm_fault);
    EXPECT_NE(g.arm_fault_reason.find("position"), std::string::npos) << g.arm_fault_reason;
    EXPECT_FALSE(sim.robot().commandJointPositions(q0)) << "the connection is down";
    EXPECT_EQ(sim.limitViolations().faults, 1);
    sim.step(0.1);
    EXPECT_LT((sim.groundTruth().q - q0).norm(), 1e-12);
    sim.clearArmFault();
    EXPECT_TRUE(sim.robot().readJointState().valid);
    EXPECT_TRUE(sim.robot().commandJointPositions(q0));
  }
  {
    Simulation sim(o);
    Eigen::VectorXd q = sim.robot().readJointState().position;
    sim.step(0.005);
    q[0] += 0.02;  // 4 rad/s over one 5 ms period; the limit is 1.71 rad/s
    EXPECT_FALSE(sim.robot().commandJointPositions(q));
    EXPECT_NE(sim.groundTruth().arm_fault_reason.find("velocity"), std::string::npos);
    EXPECT_EQ(sim.limitViolations().velocity, 1);
  }
}

// ---------------------------------------------------------------- the patient

TEST(SimConditions, BreathingMovesThePortAndTheOrgans) {
  Options o = exactWorld();
  o.conditions.patient = PatientConditions{};  // 12 breaths/min, 2 mm port and organs
  Simulation sim(o);
  const Eigen::Vector3d rest = sim.groundTruth().p_port_rest_world;
  double z_min = 1, z_max = -1, organ_min = 1, organ_max = -1, t_first_peak = -1;
  for (int k = 0; k <= 1000; ++k) {  // 10 s = two breaths
    const GroundTruth g = sim.groundTruth();
    const double z = g.p_trocar_world.z() - rest.z();
    if (t_first_peak < 0 && z > 0.002 - 1e-9) t_first_peak = g.time_s;
    z_min = std::min(z_min, z);
    z_max = std::max(z_max, z);
    organ_min = std::min(organ_min, g.organ_offset_m);
    organ_max = std::max(organ_max, g.organ_offset_m);
    EXPECT_LT((g.p_trocar_world - rest).head<2>().norm(), 1e-12);  // vertical
    EXPECT_LT((g.T_world_phantom.translation() - g.p_trocar_world).norm(), 1e-12);  // the wall carries the port
    sim.step(0.01);
  }
  EXPECT_NEAR((z_max - z_min) / 2, 0.002, 1e-6);
  EXPECT_NEAR((organ_max - organ_min) / 2, 0.002, 1e-6);
  EXPECT_NEAR(t_first_peak, 1.25, 0.011);  // a quarter of the 5 s breath
}

TEST(SimConditions, VentilatorSyncGivesTheBreathingPhaseWithinItsJitter) {
  // The organs breathe as sin(2π f t + φ0): the ventilator's phase from its sync must be that argument (mod 2π),
  // off only by the onset's timing error, which has the configured σ; never reported before it happened.
  PatientConditions p;  // 12 /min, jitter σ 5 ms
  p.breathing_phase_rad = 1.1;
  const double f = p.breathing_rate_per_min / 60.0;
  double sum_sq = 0;
  int n = 0;
  std::uint64_t last_sequence = 0;
  for (double t = 0.0; t < 600.0; t += 0.013) {  // 120 breaths
    const servo::VentilatorSync s = ventilatorSyncAt(p, 3, t);
    ASSERT_TRUE(s.valid);
    EXPECT_DOUBLE_EQ(s.period_s, 5.0);
    EXPECT_LE(s.cycle_start_s, t) << "an onset is reported only once it has happened";
    EXPECT_LT(t - s.cycle_start_s, s.period_s + 0.05);
    const double theta = 2.0 * std::numbers::pi * f * t + p.breathing_phase_rad;
    const double truth = theta - 2.0 * std::numbers::pi * std::floor(theta / (2.0 * std::numbers::pi));
    double d = servo::ventilatorPhase(s.cycle_start_s, s.period_s, t) - truth;
    d -= 2.0 * std::numbers::pi * std::round(d / (2.0 * std::numbers::pi));
    EXPECT_LT(std::abs(d) / (2.0 * std::numbers::pi * f), 0.03);  // 6 σ
    if (s.sequence != last_sequence) {  // one sample per cycle for the jitter's σ
      sum_sq += d * d / std::pow(2.0 * std::numbers::pi * f, 2);
      ++n;
      last_sequence = s.sequence;
    }
  }
  EXPECT_GE(n, 119);
  EXPECT_NEAR(std::sqrt(sum_sq / n), 0.005, 0.0015);
  // Deterministic per seed; another seed draws other timing errors; no jitter is the exact phase.
  EXPECT_EQ(ventilatorSyncAt(p, 3, 42.0).cycle_start_s, ventilatorSyncAt(p, 3, 42.0).cycle_start_s);
  EXPECT_NE(ventilatorSyncAt(p, 3, 42.0).cycle_start_s, ventilatorSyncAt(p, 4, 42.0).cycle_start_s);
  p.ventilator_sync_jitter_s = 0;
  const servo::VentilatorSync exact = ventilatorSyncAt(p, 3, 42.0);
  EXPECT_NEAR(servo::ventilatorPhase(exact.cycle_start_s, exact.period_s, 42.0),
              std::fmod(2.0 * std::numbers::pi * f * 42.0 + p.breathing_phase_rad, 2.0 * std::numbers::pi), 1e-9);
  p.breathing_rate_per_min = 0;
  EXPECT_FALSE(ventilatorSyncAt(p, 3, 42.0).valid);
}

TEST(SimConditions, TheTissueFrameMovesWithTheOrgansNotWithThePort) {
  // The port breathes 3 mm, the organs 1 mm: views are measured against the organs the camera sees.
  Options o = exactWorld();
  o.conditions.patient.port_amplitude_m = 0.003;
  o.conditions.patient.organ_amplitude_m = 0.001;
  o.conditions.patient.breathing_phase_rad = std::numbers::pi / 2;  // full inspiration at t = 0
  Simulation sim(o);
  const GroundTruth g = sim.groundTruth();
  const Eigen::Vector3d rest = g.p_port_rest_world;
  EXPECT_NEAR(g.T_world_phantom.translation().z() - rest.z(), 0.003, 1e-9);
  EXPECT_NEAR(g.T_world_tissue.translation().z() - rest.z(), 0.001, 1e-9);
  EXPECT_NEAR(g.organ_offset_m, 0.001, 1e-9);
  EXPECT_LT((g.T_world_tissue.translation() - rest).head<2>().norm(), 1e-12);
  EXPECT_TRUE(g.T_world_tissue.linear().isApprox(g.T_world_phantom.linear(), 1e-12));
}

TEST(SimConditions, WallForceIsStiffnessTimesDeviationAndTorqueIsJacobianTransposeForce) {
  // Exact kinematics, a still patient, the default wall (500 N/m) and a measured external torque
  // without noise: the scope inserted 5 cm, then moved 1.5 mm sideways at the port.
  Options o = exactWorld();
  o.conditions.patient.wall_stiffness_n_per_m = 500.0;
  o.conditions.arm.measurement_period_s = 0.005;
  o.conditions.arm.measure_external_torque = true;
  Simulation sim(o);
  const Eigen::VectorXd q_in = sim.configurationAboutTrocar(0.05, 0.1, -0.05);
  ASSERT_TRUE(sim.robot().commandJointPositions(q_in));
  sim.step(2.0);
  EXPECT_LT(sim.groundTruth().wall_force_n, 1e-3);
  const GroundTruth inserted = sim.groundTruth();
  Eigen::Isometry3d T = inserted.T_world_camera;
  T.translation() += 0.0015 * T.linear().col(0);  // shaft parallel, 1.5 mm to the side
  ASSERT_TRUE(sim.robot().commandJointPositions(sim.solveCameraPose(T, inserted.q)));
  sim.step(2.0);
  const GroundTruth g = sim.groundTruth();
  EXPECT_NEAR(g.rcm_deviation_m, 0.0015, 2e-5);
  EXPECT_NEAR(g.wall_force_n, 500.0 * g.rcm_deviation_m, 1e-9);
  EXPECT_LT(g.wall_force_world.dot(g.T_world_camera.linear().col(2)), 1e-9);  // lateral
  EXPECT_GT(g.wall_force_world.dot(-T.linear().col(0)), 0.0);                // back towards the port
  // τ_ext = J_cᵀ F with the robot layer's Jacobian at the contact point.
  const robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope());
  robot::KinematicsData data(model);
  robot::forwardKinematics(model, data, g.q);
  const robot::LinkId link = model.linkId(robot::tiltEndoscope().link_optical);
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, model.nq());
  robot::linkJacobian(model, data, link, J);
  const Eigen::Vector3d r = g.p_rcm_world - data.linkPose(link).translation();
  Eigen::Matrix3d r_cross;
  r_cross << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
  const Eigen::MatrixXd J_contact = J.topRows<3>() - r_cross * J.bottomRows<3>();
  const Eigen::VectorXd expected = J_contact.transpose() * g.wall_force_world;
  const servo::JointState s = sim.robot().readJointState();
  ASSERT_EQ(s.external_torque.size(), model.nq());
  EXPECT_LT((Eigen::VectorXd(s.external_torque) - expected).norm(), 1e-6 * expected.norm() + 1e-9)
      << s.external_torque.transpose() << "\nexpected " << expected.transpose();
  EXPECT_GT(expected.norm(), 0.05);
}

TEST(SimConditions, PivotingAboutTheTrocarStartsWithTheTrueScopeInThePort) {
  // configurationAboutTrocar is the model's inverse kinematics about the model's trocar: at (0, 0, 0, 0)
  // it is the start configuration, where the true tip is the true port (aimed at the true port instead,
  // the model's tip would land there and the true one 1.5 mm away).
  Simulation sim(realisticWorld(1));
  const double deviation_at_start = sim.groundTruth().rcm_deviation_m;
  EXPECT_LT(deviation_at_start, 1e-9);
  sim.placeArm(sim.configurationAboutTrocar(0.0));
  EXPECT_LT(sim.groundTruth().rcm_deviation_m, 1e-6);
}

TEST(SimConditions, RealisticArmDeviatesFromTheModelAtTheTrocar) {
  // The controller's model puts the RCM at its FK tip; the true port is the true tip at the start:
  // realistic conditions give a true RCM deviation when the scope pivots about the model's point.
  Simulation sim(realisticWorld(5));
  // A jump to a far configuration faults the arm (CommandGuard); set-up places it instead.
  const Eigen::VectorXd q_far = sim.configurationAboutTrocar(0.06, 0.2, -0.1);
  EXPECT_FALSE(sim.robot().commandJointPositions(q_far));
  EXPECT_TRUE(sim.groundTruth().arm_fault);
  sim.clearArmFault();
  sim.placeArm(q_far);
  sim.step(3.0);
  const GroundTruth g = sim.groundTruth();
  EXPECT_GT(g.rcm_deviation_m, 1e-5);
  EXPECT_LT(g.rcm_deviation_m, 5e-3);
  EXPECT_NEAR(g.wall_force_n, 500.0 * g.rcm_deviation_m, 1e-9);
  const servo::JointState s = sim.robot().readJointState();
  EXPECT_TRUE(s.valid);
  EXPECT_EQ(s.external_torque.size(), 7);
}

}  // namespace
}  // namespace pivot::sim
