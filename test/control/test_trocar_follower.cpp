// Trocar following (docs/method.md, "Trocar following"): the torque map it inverts against finite
// differences, the force estimate, dead band, admittance, limits, and a closed loop against a moving port.
#include <pivot/control/trocar_follower.hpp>
#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include "jacobian_check.hpp"
#include "test_data.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace pivot::control {
namespace {

constexpr std::uint64_t kSeed = 20261216;  // fixed seed of every sampled test in this file

class TrocarFollowerTest : public ::testing::Test {
 public:
  TrocarFollowerTest()
      : model_(robot::loadEndoscopeRobot(test::urdfPath(), robot::tiltEndoscope())),
        data_(model_),
        link_i_(model_.linkId(robot::tiltEndoscope().link_i)),
        link_optical_(model_.linkId(robot::tiltEndoscope().link_optical)) {}

  /// Kinematics at q into a follower input (λ given).
  TrocarFollowerInput input(const Eigen::VectorXd& q, double lambda) {
    EXPECT_EQ(robot::forwardKinematics(model_, data_, q), robot::KinematicsStatus::Ok);
    TrocarFollowerInput in;
    in.J_i.resize(6, model_.nq());
    in.J_ip1.resize(6, model_.nq());
    robot::linkJacobian(model_, data_, link_i_, in.J_i);
    robot::linkJacobian(model_, data_, link_optical_, in.J_ip1);
    in.tau_ext = robot::JointVector::Zero(model_.nq());
    in.x_i = data_.linkPose(link_i_).translation();
    in.x_ip1 = data_.linkPose(link_optical_).translation();
    in.lambda = lambda;
    return in;
  }
  static ContactJacobian contactJacobian(const TrocarFollowerInput& in) {
    return rcmJacobian(in.J_i, in.J_ip1, in.x_i, in.x_ip1, in.lambda).leftCols(in.J_i.cols());
  }
  static Eigen::Vector3d lateral(const TrocarFollowerInput& in, const Eigen::Vector3d& v) {
    const Eigen::Vector3d a = (in.x_ip1 - in.x_i).normalized();
    return v - a * a.dot(v);
  }

  robot::RobotModel model_;
  robot::KinematicsData data_;
  robot::LinkId link_i_, link_optical_;
};

TEST_F(TrocarFollowerTest, TorqueMapIsTheGradientOfTheForcesWork) {
  // Virtual work: τ = J_cᵀ F is ∂(F · x_RCM(q, λ))/∂q for a constant F. 500 samples of q over the limits,
  // λ = 0.8, F = (0.3, −0.5, 0.2) N.
  const Eigen::Vector3d F(0.3, -0.5, 0.2);
  const double lambda = 0.8;
  const auto samples = test::uniformSamples(model_.positionLower(), model_.positionUpper(), 500, kSeed);
  const auto work = [&](const Eigen::VectorXd& q) {
    const TrocarFollowerInput in = input(q, lambda);
    return Eigen::VectorXd::Constant(1, F.dot(rcmPoint(in.x_i, in.x_ip1, lambda)));
  };
  const auto torque = [&](const Eigen::VectorXd& q) {
    const TrocarFollowerInput in = input(q, lambda);
    return Eigen::MatrixXd((contactJacobian(in).transpose() * F).transpose());
  };
  EXPECT_TRUE(test::checkJacobian(samples, work, torque, 1e-7));
}

TEST_F(TrocarFollowerTest, LeastSquaresRecoversTheForceFromTheTorques) {
  std::mt19937_64 rng(kSeed);  // 200 random configurations and forces
  std::normal_distribution<double> n(0.0, 1.0);
  const auto samples = test::uniformSamples(0.8 * model_.positionLower(), 0.8 * model_.positionUpper(), 200, kSeed);
  double worst = 0.0;
  for (const auto& q : samples) {
    const TrocarFollowerInput in = input(q, 0.9);
    const Eigen::Vector3d F(n(rng), n(rng), n(rng));
    const robot::JointVector tau = contactJacobian(in).transpose() * F;
    worst = std::max(worst, (forceFromExternalTorque(contactJacobian(in), tau, 1e-10) - F).norm());
  }
  EXPECT_LT(worst, 1e-5);
}

TEST_F(TrocarFollowerTest, DeadBandAdmittanceAndLimits) {
  const TrocarFollowerInput base = input(robot::authorsStartConfiguration(), 0.9);
  const Eigen::Vector3d p0 = rcmPoint(base.x_i, base.x_ip1, 0.9);
  TrocarFollowerParams params;
  params.filter_time_constant_s = 0.0;  // this test looks at one step
  params.dead_band_n = 0.15;            // the default's value, set here for the checks below
  TrocarFollower follower(params);
  follower.reset(p0);
  const Eigen::Vector3d direction = lateral(base, Eigen::Vector3d(1, 0.5, 0)).normalized();
  auto stepWith = [&](double newtons, TrocarFollowerOutput& out) {
    TrocarFollowerInput in = base;
    in.tau_ext = contactJacobian(in).transpose() * (newtons * direction);
    return follower.step(in, out);
  };
  TrocarFollowerOutput out;
  // Inside the dead band: the target holds.
  EXPECT_EQ(stepWith(0.1, out), p0);
  EXPECT_EQ(out.status, TrocarFollowerStatus::InDeadBand);
  EXPECT_NEAR(out.lateral_force_world.norm(), 0.1, 1e-6);
  // Beyond it: ṗ = K_a (|F| − d) F̂, along the force (towards the port).
  stepWith(1.0, out);
  EXPECT_EQ(out.status, TrocarFollowerStatus::Ok);
  EXPECT_LT((out.velocity_world - params.admittance_m_per_n_s * (1.0 - params.dead_band_n) * direction).norm(), 1e-8);
  EXPECT_LT((out.p_target_world - (p0 + 0.005 * out.velocity_world)).norm(), 1e-12);
  // Speed limit.
  stepWith(100.0, out);
  EXPECT_NEAR(out.velocity_world.norm(), params.max_speed_m_per_s, 1e-12);
  // An axial force (along the shaft) moves nothing.
  {
    TrocarFollower axial(params);
    axial.reset(p0);
    TrocarFollowerInput in = base;
    in.tau_ext = contactJacobian(in).transpose() * (5.0 * (base.x_ip1 - base.x_i).normalized());
    axial.step(in, out);
    EXPECT_EQ(out.status, TrocarFollowerStatus::InDeadBand);
  }
  // Without a dead band: ṗ = K_a F from the smallest force on, and an axial force still moves nothing.
  {
    TrocarFollower linear(TrocarFollowerParams{.dead_band_n = 0.0, .filter_time_constant_s = 0.0});
    linear.reset(p0);
    TrocarFollowerInput in = base;
    in.tau_ext = contactJacobian(in).transpose() * (0.02 * direction);
    linear.step(in, out);
    EXPECT_EQ(out.status, TrocarFollowerStatus::Ok);
    EXPECT_LT((out.velocity_world - linear.params().admittance_m_per_n_s * 0.02 * direction).norm(), 1e-9);
    in.tau_ext = contactJacobian(in).transpose() * (5.0 * (base.x_ip1 - base.x_i).normalized());
    linear.step(in, out);
    // A millionth of what a lateral 5 N would give (the least squares' ε leaks that much).
    EXPECT_LT(out.velocity_world.norm(), 1e-6 * linear.params().admittance_m_per_n_s * 5.0);
  }
  // Offset limit: a persistent force walks the target at most max_offset_m.
  for (int k = 0; k < 2000; ++k) stepWith(100.0, out);
  EXPECT_EQ(out.status, TrocarFollowerStatus::AtOffsetLimit);
  EXPECT_NEAR((follower.target() - p0).norm(), params.max_offset_m, 1e-12);
  // Invalid input holds.
  const Eigen::Vector3d held = follower.target();
  TrocarFollowerInput bad = base;
  bad.tau_ext[2] = std::nan("");
  EXPECT_EQ(follower.step(bad, out), held);
  EXPECT_EQ(out.status, TrocarFollowerStatus::InvalidInput);
  bad = base;
  bad.dt = 0.0;
  follower.step(bad, out);
  EXPECT_EQ(out.status, TrocarFollowerStatus::InvalidInput);
  EXPECT_THROW(TrocarFollower(TrocarFollowerParams{.dead_band_n = -1.0}), std::invalid_argument);
}

TEST_F(TrocarFollowerTest, ClosedLoopWithAMovingPortLowersDeviationAndForce) {
  // The port breathes (2 mm at 12 /min) and sits 1.5 mm off the initial RCM (a calibration error); the
  // wall (500 N/m) pushes the shaft; an ideal RCM tracker puts the shaft's RCM point at the target; the
  // arm measures τ_ext = J_cᵀ F plus noise (σ 0.05 N·m, seed kSeed). 20 s at 200 Hz, fixed vs following.
  const TrocarFollowerInput base = input(robot::authorsStartConfiguration(), 0.9);
  const Eigen::Vector3d p0 = rcmPoint(base.x_i, base.x_ip1, 0.9);
  const Eigen::Vector3d offset = lateral(base, Eigen::Vector3d(0.0015, 0.0, 0.0005));
  const Eigen::Vector3d breathing = lateral(base, Eigen::Vector3d(0, 0, 0.002));
  auto run = [&](bool follow, double& rms_deviation, double& mean_force) {
    std::mt19937_64 rng(kSeed);
    std::normal_distribution<double> noise(0.0, 0.05);
    TrocarFollower follower;
    follower.reset(p0);
    Eigen::Vector3d target = p0;
    double sum2 = 0, force = 0;
    const int steps = 4000;
    for (int k = 0; k < steps; ++k) {
      const double t = k * 0.005;
      const Eigen::Vector3d port = p0 + offset + std::sin(2 * M_PI * 0.2 * t) * breathing;
      const Eigen::Vector3d deviation = lateral(base, port - target);
      const Eigen::Vector3d F = 500.0 * deviation;  // the wall on the shaft, towards the port
      TrocarFollowerInput in = base;
      in.tau_ext = contactJacobian(in).transpose() * F;
      for (Eigen::Index j = 0; j < in.tau_ext.size(); ++j) in.tau_ext[j] += noise(rng);
      TrocarFollowerOutput out;
      if (follow) target = follower.step(in, out);
      if (t >= 5.0) {  // after the start-up
        sum2 += deviation.squaredNorm();
        force += F.norm();
      }
    }
    const int counted = steps - 1000;
    rms_deviation = std::sqrt(sum2 / counted);
    mean_force = force / counted;
  };
  double fixed_rms = 0, fixed_force = 0, follow_rms = 0, follow_force = 0;
  run(false, fixed_rms, fixed_force);
  run(true, follow_rms, follow_force);
  std::printf("RMS deviation %.3f -> %.3f mm, mean wall force %.3f -> %.3f N\n", fixed_rms * 1e3, follow_rms * 1e3,
              fixed_force, follow_force);
  EXPECT_LT(follow_rms, 0.5 * fixed_rms);
  EXPECT_LT(follow_force, 0.5 * fixed_force);
}

}  // namespace
}  // namespace pivot::control
