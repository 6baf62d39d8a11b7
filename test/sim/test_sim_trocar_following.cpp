// Trocar following in closed loop on the realistic simulator: the RCM controller holds the RCM (zero
// camera twist) while the patient breathes and the true arm differs from the model; the follower moves the
// RCM target from the measured external torques only. Same seeded world with the fixed RCM (the paper)
// and with following: the true RCM deviation and the wall force must fall.
#include <pivot/control/rcm_controller.hpp>
#include <pivot/control/trocar_follower.hpp>
#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>
#include <pivot/sim/simulation.hpp>

#include <gtest/gtest.h>

namespace pivot::sim {
namespace {

struct Outcome {
  double mean_deviation_m = 0, max_deviation_m = 0, mean_force_n = 0;
  int faults = 0;
};

Outcome run(bool follow, std::uint64_t seed) {
  Options o;  // realistic conditions
  o.conditions.seed = seed;
  o.texture_size_px = 128;
  Simulation sim(o);
  sim.placeArm(sim.configurationAboutTrocar(0.06, 0.1, -0.05));
  sim.step(0.05);
  const robot::EndoscopeLinks scope = robot::tiltEndoscope();
  const robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), scope);
  robot::KinematicsData data(model);
  const robot::LinkId link_i = model.linkId(scope.link_i), link_optical = model.linkId(scope.link_optical);
  control::RcmController controller(model, scope);
  servo::JointState state = sim.robot().readJointState();
  // The RCM initialised where the model puts the trocar: the start tip of the model (λ = 1 at q_initial),
  // as the scenarios do; the true port is elsewhere by the calibration errors.
  robot::forwardKinematics(model, data, sim.options().q_initial);
  const Eigen::Vector3d p_trocar_model = data.linkPose(link_optical).translation();
  robot::forwardKinematics(model, data, state.position);
  const double lambda0 = control::lambdaFromTrocar(data.linkPose(link_i).translation(),
                                                   data.linkPose(link_optical).translation(), p_trocar_model);
  EXPECT_TRUE(controller.initialise(state.position, lambda0));
  control::TrocarFollower follower;
  follower.reset(p_trocar_model);
  Outcome outcome;
  int counted = 0;
  const int steps = 2400;  // 12 s at 200 Hz
  for (int k = 0; k < steps; ++k) {
    state = sim.robot().readJointState();
    control::RcmStepInput in;
    in.q = state.position;
    in.mode = control::RcmMode::Velocity;
    in.dt = 0.005;
    in.p_trocar_world = p_trocar_model;
    if (follow && state.external_torque.size() == model.nq()) {
      control::TrocarFollowerInput fin;
      fin.J_i.resize(6, model.nq());
      fin.J_ip1.resize(6, model.nq());
      robot::forwardKinematics(model, data, state.position);
      robot::linkJacobian(model, data, link_i, fin.J_i);
      robot::linkJacobian(model, data, link_optical, fin.J_ip1);
      fin.x_i = data.linkPose(link_i).translation();
      fin.x_ip1 = data.linkPose(link_optical).translation();
      fin.lambda = controller.lambda();
      fin.tau_ext = state.external_torque;
      control::TrocarFollowerOutput fout;
      in.p_trocar_world = follower.step(fin, fout);
    }
    control::RcmStepOutput out;
    if (controller.step(in, out) == control::RcmStatus::Ok) sim.robot().commandJointPositions(out.q_command);
    sim.step(0.005);
    if (k >= 400) {  // after 2 s
      const GroundTruth g = sim.groundTruth();
      outcome.mean_deviation_m += g.rcm_deviation_m;
      outcome.max_deviation_m = std::max(outcome.max_deviation_m, g.rcm_deviation_m);
      outcome.mean_force_n += g.wall_force_n;
      ++counted;
    }
  }
  outcome.mean_deviation_m /= counted;
  outcome.mean_force_n /= counted;
  outcome.faults = sim.limitViolations().faults;
  return outcome;
}

TEST(SimTrocarFollowing, LowersTheTrueRcmDeviationAndTheWallForce) {
  for (std::uint64_t seed : {1u, 2u}) {  // conditions seeds 1 and 2
    const Outcome fixed = run(false, seed), following = run(true, seed);
    std::printf("seed %d: true RCM deviation mean %.3f / max %.3f mm -> %.3f / %.3f mm; wall force %.3f -> %.3f N\n",
                static_cast<int>(seed), fixed.mean_deviation_m * 1e3, fixed.max_deviation_m * 1e3,
                following.mean_deviation_m * 1e3, following.max_deviation_m * 1e3, fixed.mean_force_n,
                following.mean_force_n);
    EXPECT_EQ(fixed.faults, 0);
    EXPECT_EQ(following.faults, 0);
    EXPECT_LT(following.mean_deviation_m, 0.6 * fixed.mean_deviation_m);
    EXPECT_LT(following.mean_force_n, 0.6 * fixed.mean_force_n);
    EXPECT_LT(following.max_deviation_m, fixed.max_deviation_m);
  }
}

}  // namespace
}  // namespace pivot::sim
