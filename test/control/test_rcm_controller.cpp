// The RCM task controller: the reference step, PID details, λ feedback, limits, null space, refused steps.
#include <pivot/control/rcm_controller.hpp>

#include "test_data.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <fstream>
#include <sstream>

namespace pivot::control {
namespace {

class RcmControllerTest : public ::testing::Test {
 protected:
  RcmControllerTest()
      : model_(robot::loadEndoscopeRobot(test::urdfPath(), robot::tiltEndoscope())),
        data_(model_),
        q0_(robot::authorsStartConfiguration()) {}

  struct Frames {
    Eigen::Vector3d x_i, x_ip1;
    Eigen::Isometry3d camera;
  };
  Frames frames(const robot::JointVector& q) {
    EXPECT_EQ(robot::forwardKinematics(model_, data_, q), robot::KinematicsStatus::Ok);
    const auto& scope = robot::tiltEndoscope();
    return {data_.linkPose(model_.linkId(scope.link_i)).translation(),
            data_.linkPose(model_.linkId(scope.link_optical)).translation(),
            data_.linkPose(model_.linkId(scope.link_optical))};
  }

  /// The reference setting: paper Kp, Ki = Kd = 0, μ = 5e-4, null space off.
  static RcmControllerParams referenceParams() {
    RcmControllerParams p;
    p.Ki.setZero();
    p.Kd.setZero();
    p.damping = 5e-4;
    p.nullspace_gain = 0.0;
    return p;
  }

  RcmStepInput input(const robot::JointVector& q, const Vector6d& task, const Eigen::Vector3d& trocar, double dt,
                     RcmMode mode = RcmMode::Error) {
    RcmStepInput in;
    in.q = q;
    in.task_camera = task;
    in.p_trocar_world = trocar;
    in.dt = dt;
    in.mode = mode;
    return in;
  }

  static Vector6d vz(double value) {
    Vector6d e = Vector6d::Zero();
    e[2] = value;
    return e;
  }

  robot::RobotModel model_;
  robot::KinematicsData data_;
  robot::JointVector q0_;
};

TEST_F(RcmControllerTest, DefaultParametersAreThePapersAndValid) {
  const RcmControllerParams p;
  EXPECT_EQ(p.validate(), "");
  EXPECT_EQ(p.Kp, (Vector7d() << 1.2, 1.5, 1.5, 1.8, 1e2, 1e2, 1e2).finished());
  EXPECT_EQ(p.Ki, (Vector7d() << 3e-3, 2.5e-3, 2.5e-3, 1.5e-3, 0, 0, 0).finished());
  EXPECT_EQ(p.Kd, (Vector7d() << 6e-2, 5e-2, 5e-2, 3e-2, 0, 0, 0).finished());
  EXPECT_EQ(p.damping, 5e-4);
  EXPECT_EQ(p.projection, Projection::Pb);
  EXPECT_EQ(p.max_predicted_rcm_error, 0.01);
  EXPECT_FALSE(p.rcm_priority);
}

TEST_F(RcmControllerTest, InvalidParametersAreRejectedWithAMessage) {
  RcmControllerParams p;
  p.Kp[2] = -1.0;
  EXPECT_NE(p.validate().find("Kp"), std::string::npos);
  p = {};
  p.damping = std::nan("");
  EXPECT_NE(p.validate().find("damping"), std::string::npos);
  p = {};
  p.velocity_limit_fraction = 1.5;
  EXPECT_NE(p.validate().find("velocity_limit_fraction"), std::string::npos);
  p = {};
  p.max_predicted_rcm_error = 0.0;
  EXPECT_NE(p.validate().find("max_predicted_rcm_error"), std::string::npos);
  EXPECT_THROW(RcmController(model_, robot::tiltEndoscope(), p), std::invalid_argument);
  robot::EndoscopeLinks wrong = robot::tiltEndoscope();
  wrong.link_i = "no_such_link";
  EXPECT_THROW(RcmController(model_, wrong), std::invalid_argument);

  RcmController controller(model_, robot::tiltEndoscope());
  p = {};
  p.max_dt = -1.0;
  EXPECT_NE(controller.setParams(p), "");
  EXPECT_EQ(controller.params().max_dt, RcmControllerParams{}.max_dt);
}

// The test vector (docs/method.md, the authors' law computed independently): at q0, λ = 1,
// x_trocar = x_{i+1}(q0), paper Kp, Ki = Kd = 0, μ = 5e-4, dt = 0.01 s, selected task error v_z = 0.1.
TEST_F(RcmControllerTest, ReferenceStepAtTheStartConfiguration) {
  RcmController controller(model_, robot::tiltEndoscope(), referenceParams());
  ASSERT_TRUE(controller.initialise(q0_, 1.0));
  const Frames f0 = frames(q0_);
  RcmStepOutput out;
  ASSERT_EQ(controller.step(input(q0_, vz(0.1), f0.x_ip1, 0.01), out), RcmStatus::Ok) << toString(out.status);

  Vector7d expected_dq;
  expected_dq << -0.001513, 0.000787, 0.000544, -0.000978, -0.003080, -0.001305, 0.002668;
  EXPECT_LT((out.dq - expected_dq).cwiseAbs().maxCoeff(), 1e-5) << out.dq.transpose();
  EXPECT_NEAR(out.lambda_next - out.lambda, -0.0041753, 1e-6);
  EXPECT_NEAR(out.lambda, 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(out.velocity_scale, 1.0);
  EXPECT_EQ(out.limits, kLimitNone);
  EXPECT_LT(out.rcm_error, 1e-12);
  EXPECT_LT(out.rcm_error_predicted, 1e-5);  // reference: 1.4e-6 m
  EXPECT_EQ(out.q_command, q0_ + out.dq);
  EXPECT_EQ(out.dq, 0.01 * out.qd);
  // The camera advances Kp·e·dt = 1.2 mm along its optical axis (reference: 1.199 mm).
  const Frames f1 = frames(out.q_command);
  const Eigen::Vector3d moved_camera = f0.camera.linear().transpose() * (f1.x_ip1 - f0.x_ip1);
  EXPECT_NEAR(moved_camera.z(), 1.199e-3, 2e-6);
  EXPECT_NEAR(controller.lambda(), out.lambda_next, 0.0);

  // Rotation about the optical axis: 1.801e-3 rad, Δλ ≈ 0 (docs/method.md).
  ASSERT_TRUE(controller.initialise(q0_, 1.0));
  Vector6d wz = Vector6d::Zero();
  wz[5] = 0.1;
  ASSERT_EQ(controller.step(input(q0_, wz, f0.x_ip1, 0.01), out), RcmStatus::Ok);
  const Frames f2 = frames(out.q_command);
  const Eigen::AngleAxisd rotation(f0.camera.linear().transpose() * f2.camera.linear());
  EXPECT_NEAR(rotation.angle() * rotation.axis().z(), 1.801e-3, 2e-6);
  EXPECT_NEAR(out.lambda_next - out.lambda, 0.0, 1e-7);
}

TEST_F(RcmControllerTest, VelocityModeTreatsTheTwistAsTheTaskVelocity) {
  RcmController controller(model_, robot::tiltEndoscope(), RcmControllerParams{});  // paper Ki, Kd on
  ASSERT_TRUE(controller.initialise(q0_, 1.0));
  const Eigen::Vector3d trocar = frames(q0_).x_ip1;
  RcmStepOutput velocity_out;
  // v_z = 0.12 m/s desired = Kp(1.2) · e_vz(0.1) of the reference step: the same Δq, without Kp.
  ASSERT_EQ(controller.step(input(q0_, vz(0.12), trocar, 0.01, RcmMode::Velocity), velocity_out), RcmStatus::Ok);
  Vector7d expected_dq;
  expected_dq << -0.001513, 0.000787, 0.000544, -0.000978, -0.003080, -0.001305, 0.002668;
  EXPECT_LT((velocity_out.dq - expected_dq).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_EQ(controller.integral(), Vector7d::Zero());  // teleoperation is not integrated (docs/method.md)
  EXPECT_FALSE(controller.hasPreviousError());
}

TEST_F(RcmControllerTest, IntegralIsScaledByDtClampedAndDerivativeHasNoFirstStepKick) {
  RcmControllerParams p = referenceParams();
  p.Kd = RcmControllerParams{}.Kd;
  p.derivative_filter_time_constant = 0.0;  // the raw backward difference first
  p.integral_limit = Vector7d::Constant(0.0012);
  RcmController with_kd(model_, robot::tiltEndoscope(), p);
  RcmController without_kd(model_, robot::tiltEndoscope(), referenceParams());
  ASSERT_TRUE(with_kd.initialise(q0_, 1.0));
  ASSERT_TRUE(without_kd.initialise(q0_, 1.0));
  const Eigen::Vector3d trocar = frames(q0_).x_ip1;
  RcmStepOutput a, b;
  // First step: no previous error, so the derivative contributes nothing.
  ASSERT_EQ(with_kd.step(input(q0_, vz(0.1), trocar, 0.005), a), RcmStatus::Ok);
  ASSERT_EQ(without_kd.step(input(q0_, vz(0.1), trocar, 0.005), b), RcmStatus::Ok);
  EXPECT_LT((a.qd - b.qd).norm(), 1e-15);
  EXPECT_NEAR(with_kd.integral()[0], 0.1 * 0.005, 1e-15);
  // Same error again: still no derivative. Then a changed error over a measured dt of 0.004 s.
  ASSERT_EQ(with_kd.step(input(q0_, vz(0.1), trocar, 0.005), a), RcmStatus::Ok);
  ASSERT_EQ(without_kd.step(input(q0_, vz(0.1), trocar, 0.005), b), RcmStatus::Ok);
  EXPECT_LT((a.qd - b.qd).norm(), 1e-15);
  EXPECT_NEAR(with_kd.integral()[0], 0.001, 1e-15);
  ASSERT_EQ(with_kd.step(input(q0_, vz(0.11), trocar, 0.004), a), RcmStatus::Ok);
  ASSERT_EQ(without_kd.step(input(q0_, vz(0.11), trocar, 0.004), b), RcmStatus::Ok);
  // Kd · Δe/dt = 0.06 · 0.01/0.004 = 0.15 extra task velocity along v_z: more than Kp · 0.11 = 0.132.
  EXPECT_GT(a.qd.norm(), 2.0 * b.qd.norm());
  EXPECT_NEAR(with_kd.integral()[0], 0.0012, 1e-15);  // 0.001 + 0.11 · 0.004 = 0.00144, clamped to 0.0012
  EXPECT_NEAR(with_kd.integral()[4], 0.0, 1e-15);     // no RCM error, no RCM integral
  EXPECT_NEAR(with_kd.derivative()[0], 0.01 / 0.004, 1e-9);

  // The low-pass on e^d: d_k = a d_{k−1} + (1 − a) Δe/dt, a = τ/(τ + dt).
  p.derivative_filter_time_constant = 0.03;
  RcmController filtered(model_, robot::tiltEndoscope(), p);
  ASSERT_TRUE(filtered.initialise(q0_, 1.0));
  ASSERT_EQ(filtered.step(input(q0_, vz(0.1), trocar, 0.005), a), RcmStatus::Ok);
  EXPECT_EQ(filtered.derivative(), Vector7d::Zero());
  ASSERT_EQ(filtered.step(input(q0_, vz(0.11), trocar, 0.004), a), RcmStatus::Ok);
  EXPECT_NEAR(filtered.derivative()[0], (0.004 / 0.034) * 0.01 / 0.004, 1e-12);
  ASSERT_EQ(filtered.step(input(q0_, vz(0.11), trocar, 0.005), a), RcmStatus::Ok);
  EXPECT_NEAR(filtered.derivative()[0], (0.03 / 0.035) * (0.004 / 0.034) * 0.01 / 0.004, 1e-12);
  filtered.resetTaskState();
  EXPECT_EQ(filtered.derivative(), Vector7d::Zero());
}

TEST_F(RcmControllerTest, ResetTaskStateClearsIntegralAndDerivativeMemoryButKeepsLambda) {
  RcmController controller(model_, robot::tiltEndoscope());
  ASSERT_TRUE(controller.initialise(q0_, 1.0));
  const Eigen::Vector3d trocar = frames(q0_).x_ip1;
  RcmStepOutput out;
  ASSERT_EQ(controller.step(input(q0_, vz(0.1), trocar, 0.005), out), RcmStatus::Ok);
  EXPECT_TRUE(controller.hasPreviousError());
  EXPECT_NE(controller.integral(), Vector7d::Zero());
  const double lambda = controller.lambda();
  controller.resetTaskState();
  EXPECT_FALSE(controller.hasPreviousError());
  EXPECT_EQ(controller.integral(), Vector7d::Zero());
  EXPECT_EQ(controller.lambda(), lambda);
}

TEST_F(RcmControllerTest, LambdaFeedbackUsesTheTrocarAndIsClampedToTheUnitInterval) {
  RcmController controller(model_, robot::tiltEndoscope(), referenceParams());
  ASSERT_TRUE(controller.initialise(q0_, 1.0));  // λ0 = 1, but the trocar says 0.4
  const Frames f = frames(q0_);
  const Eigen::Vector3d shaft = f.x_ip1 - f.x_i;
  const Eigen::Vector3d offset = shaft.unitOrthogonal() * 0.001;  // 1 mm off the shaft
  RcmStepOutput out;
  ASSERT_EQ(controller.step(input(q0_, Vector6d::Zero(), rcmPoint(f.x_i, f.x_ip1, 0.4) + offset, 0.005), out),
            RcmStatus::Ok);
  EXPECT_NEAR(out.lambda, 0.4, 1e-12);
  EXPECT_NEAR(out.rcm_error, 0.001, 1e-12);
  EXPECT_LT(out.rcm_error_predicted, 0.6e-3);  // Kp_RCM dt = 0.5: half of the error corrected in one step
  // Trocar beyond the tip: λ clamped to 1, flagged.
  ASSERT_EQ(controller.step(input(q0_, Vector6d::Zero(), rcmPoint(f.x_i, f.x_ip1, 1.01), 0.005), out),
            RcmStatus::Ok);
  EXPECT_EQ(out.lambda, 1.0);
  EXPECT_TRUE(out.limits & kLimitLambda);
  EXPECT_LE(out.lambda_next, 1.0);

  // Without feedback λ is the integrated state (Aghakhani et al.): λ0 stays whatever the trocar says.
  RcmControllerParams open_loop = referenceParams();
  open_loop.lambda_feedback = false;
  RcmController integrated(model_, robot::tiltEndoscope(), open_loop);
  ASSERT_TRUE(integrated.initialise(q0_, 0.7));
  ASSERT_EQ(integrated.step(input(q0_, Vector6d::Zero(), rcmPoint(f.x_i, f.x_ip1, 0.7), 0.005), out),
            RcmStatus::Ok);
  EXPECT_EQ(out.lambda, 0.7);
  EXPECT_NEAR(integrated.lambda(), 0.7, 1e-9);
}

TEST_F(RcmControllerTest, VelocityLimitsScaleTheWholeMotionUniformly) {
  RcmControllerParams fast = referenceParams();
  fast.max_task_velocity = 100.0;
  fast.max_predicted_rcm_error = 1.0;
  RcmControllerParams unlimited = fast;
  unlimited.velocity_limit_fraction = 1.0;
  fast.velocity_limit_fraction = 0.1;  // 10 % of the URDF velocity limits
  RcmController limited(model_, robot::tiltEndoscope(), fast);
  ASSERT_TRUE(limited.initialise(q0_, 1.0));
  const Eigen::Vector3d trocar = frames(q0_).x_ip1;
  Vector6d twist;
  twist << 0, 0, 0.05, 0.4, -0.3, 0.5;
  RcmStepOutput out;
  ASSERT_EQ(limited.step(input(q0_, twist, trocar, 0.005, RcmMode::Velocity), out), RcmStatus::Ok);
  EXPECT_TRUE(out.limits & kLimitVelocity);
  EXPECT_LT(out.velocity_scale, 1.0);
  const Vector7d ratio = out.qd.cwiseAbs().cwiseQuotient(0.1 * model_.velocityLimit());
  EXPECT_NEAR(ratio.maxCoeff(), 1.0, 1e-12);  // the fastest joint sits exactly at its limit

  RcmController free_running(model_, robot::tiltEndoscope(), unlimited);
  ASSERT_TRUE(free_running.initialise(q0_, 1.0));
  RcmStepOutput reference;
  ASSERT_EQ(free_running.step(input(q0_, twist, trocar, 0.005, RcmMode::Velocity), reference), RcmStatus::Ok);
  ASSERT_DOUBLE_EQ(reference.velocity_scale, 1.0);
  EXPECT_LT((out.qd - out.velocity_scale * reference.qd).norm(), 1e-12);  // same direction
  EXPECT_NEAR(out.lambda_dot, out.velocity_scale * reference.lambda_dot, 1e-12);
}

TEST_F(RcmControllerTest, PositionLimitsKeepEveryJointInsideTheMargin) {
  RcmControllerParams p = referenceParams();
  p.joint_position_margin = 0.05;
  RcmController controller(model_, robot::tiltEndoscope(), p);
  const Eigen::Vector3d trocar = frames(q0_).x_ip1;
  Vector6d twist;
  twist << 0, 0, 0.0, 0.3, 0.2, -0.4;
  // Find the joint the unlimited step moves, and park it just short of the margin in that direction.
  ASSERT_TRUE(controller.initialise(q0_, 1.0));
  RcmStepOutput out;
  ASSERT_EQ(controller.step(input(q0_, twist, trocar, 0.005, RcmMode::Velocity), out), RcmStatus::Ok);
  Eigen::Index j = 0;
  out.qd.cwiseAbs().maxCoeff(&j);
  const double direction = out.qd[j] > 0 ? 1.0 : -1.0;
  const double bound = direction > 0 ? model_.positionUpper()[j] - 0.05 : model_.positionLower()[j] + 0.05;
  robot::JointVector q = q0_;
  q[j] = bound - direction * 0.25 * std::abs(out.dq[j]);  // a quarter of one step left
  const Eigen::Vector3d trocar_q = frames(q).x_ip1;
  ASSERT_TRUE(controller.initialise(q, 1.0));
  ASSERT_EQ(controller.step(input(q, twist, trocar_q, 0.005, RcmMode::Velocity), out), RcmStatus::Ok);
  EXPECT_TRUE(out.limits & kLimitPosition);
  EXPECT_LT(out.velocity_scale, 1.0);
  EXPECT_NEAR(out.q_command[j], bound, 1e-12);  // the step ends exactly at the margin
  // Past the margin and pushing outward: the arm stops rather than go further.
  q[j] = bound + direction * 0.01;
  ASSERT_TRUE(controller.initialise(q, 1.0));
  ASSERT_EQ(controller.step(input(q, twist, frames(q).x_ip1, 0.005, RcmMode::Velocity), out), RcmStatus::Ok);
  EXPECT_EQ(out.velocity_scale, 0.0);
  EXPECT_EQ(out.q_command, q);
}

TEST_F(RcmControllerTest, RefusedStepsChangeNoControllerState) {
  RcmController controller(model_, robot::tiltEndoscope());  // paper PID: integral and derivative active
  RcmController twin(model_, robot::tiltEndoscope());        // never sees the refused steps
  ASSERT_TRUE(controller.initialise(q0_, 1.0));
  ASSERT_TRUE(twin.initialise(q0_, 1.0));
  const Frames f = frames(q0_);
  const Eigen::Vector3d trocar = rcmPoint(f.x_i, f.x_ip1, 0.8);
  Vector6d e;
  e << 0.01, -0.02, 0.05, 0.02, -0.01, 0.03;
  RcmStepOutput out, twin_out;
  robot::JointVector q = q0_;
  for (int k = 0; k < 5; ++k) {  // some history: λ, integral, previous error and derivative all non-trivial
    const Vector6d e_k = e * (1.0 - 0.1 * k);
    ASSERT_EQ(controller.step(input(q, e_k, trocar, 0.005), out), RcmStatus::Ok);
    ASSERT_EQ(twin.step(input(q, e_k, trocar, 0.005), twin_out), RcmStatus::Ok);
    q = out.q_command;
  }
  const double lambda = controller.lambda();
  const Vector7d integral = controller.integral(), previous = controller.previousError();
  const Vector7d derivative = controller.derivative();
  ASSERT_NE(derivative, Vector7d::Zero());
  ASSERT_TRUE(controller.hasPreviousError());
  ASSERT_NE(integral, Vector7d::Zero());

  const Eigen::Vector3d far_trocar = trocar + (f.x_ip1 - f.x_i).unitOrthogonal() * 0.05;  // 5 cm off the shaft
  Vector6d huge = e;
  huge[3] = 5.0;
  robot::JointVector q_nan = q;
  q_nan[3] = std::nan("");
  const struct {
    RcmStepInput in;
    RcmStatus expected;
  } refusals[] = {
      {input(q, e, far_trocar, 0.005), RcmStatus::RcmErrorTooLarge},
      {input(q, huge, trocar, 0.005), RcmStatus::TaskErrorTooLarge},
      {input(q, huge, trocar, 0.005, RcmMode::Velocity), RcmStatus::TaskErrorTooLarge},
      {input(q_nan, e, trocar, 0.005), RcmStatus::NonFiniteInput},
      {input(q, e * std::nan(""), trocar, 0.005), RcmStatus::NonFiniteInput},
      {input(q, e, trocar, 0.0), RcmStatus::InvalidTimeStep},
      {input(q, e, trocar, 0.5), RcmStatus::InvalidTimeStep},
      {input(q, e, far_trocar, 0.005, RcmMode::Velocity), RcmStatus::RcmErrorTooLarge},
  };
  for (const auto& refusal : refusals) {
    EXPECT_EQ(controller.step(refusal.in, out), refusal.expected) << toString(refusal.expected);
    EXPECT_EQ(out.status, refusal.expected);
    EXPECT_EQ(out.dq, Vector7d::Zero());
    if (refusal.in.q.allFinite()) {
      EXPECT_EQ(out.q_command, refusal.in.q);
    }
    EXPECT_EQ(controller.lambda(), lambda);
    EXPECT_EQ(controller.integral(), integral);
    EXPECT_EQ(controller.previousError(), previous);
    EXPECT_EQ(controller.derivative(), derivative);
    EXPECT_TRUE(controller.hasPreviousError());
  }
  // The next accepted step is exactly the one the controller would have made without the refusals.
  ASSERT_EQ(controller.step(input(q, e, trocar, 0.005), out), RcmStatus::Ok);
  ASSERT_EQ(twin.step(input(q, e, trocar, 0.005), twin_out), RcmStatus::Ok);
  EXPECT_EQ(out.qd, twin_out.qd);
  EXPECT_EQ(out.lambda_next, twin_out.lambda_next);

  RcmController uninitialised(model_, robot::tiltEndoscope());
  EXPECT_EQ(uninitialised.step(input(q, e, trocar, 0.005), out), RcmStatus::NotInitialised);
  EXPECT_EQ(out.q_command, q);
}

TEST_F(RcmControllerTest, NullSpaceObjectiveMovesTheJointsToRestWithoutMovingTheCamera) {
  // Target = the current view (e = 0), so only the null-space objective acts. Phase 1 pulls the arm along its
  // self-motion away from q0 (rest = q0 + an offset); phase 2 brings it back to rest = q0.
  const Frames start = frames(q0_);
  const Eigen::Vector3d trocar = rcmPoint(start.x_i, start.x_ip1, 0.6);
  RcmControllerParams p = referenceParams();
  p.nullspace_gain = 2.0;
  p.q_rest = robot::JointVector(q0_ + (Vector7d() << 0.4, 0.0, -0.4, 0.0, 0.3, 0.0, 0.0).finished());
  RcmController away(model_, robot::tiltEndoscope(), p);
  ASSERT_TRUE(away.initialise(q0_, 0.6));
  robot::JointVector q = q0_;
  RcmStepOutput out;
  for (int k = 0; k < 200; ++k) {
    ASSERT_EQ(away.step(input(q, Vector6d::Zero(), trocar, 0.005), out), RcmStatus::Ok);
    q = out.q_command;
  }
  const Frames moved_away = frames(q);
  const double initial_distance = (q - q0_).norm();
  ASSERT_GT(initial_distance, 0.05);

  RcmController off(model_, robot::tiltEndoscope(), referenceParams());
  ASSERT_TRUE(off.initialise(q, 0.6));
  ASSERT_EQ(off.step(input(q, Vector6d::Zero(), trocar, 0.005), out), RcmStatus::Ok);
  EXPECT_LT(out.qd.norm(), 1e-4);  // objective off, zero task error: only the RCM correction of the drift

  p.q_rest = q0_;
  RcmController back(model_, robot::tiltEndoscope(), p);
  ASSERT_TRUE(back.initialise(q, 0.6));
  EXPECT_EQ(back.restConfiguration(), q0_);
  for (int k = 0; k < 2000; ++k) {  // 10 s at 200 Hz
    ASSERT_EQ(back.step(input(q, Vector6d::Zero(), trocar, 0.005), out), RcmStatus::Ok);
    q = out.q_command;
    ASSERT_LT(out.rcm_error, 1e-4);
  }
  const Frames end = frames(q);
  // The camera stays put to first order (the e = 0 input is not re-measured here, so second-order drift is
  // not corrected as it would be in the loop).
  const Eigen::AngleAxisd rotation(moved_away.camera.linear().transpose() * end.camera.linear());
  const double moved = (end.x_ip1 - moved_away.x_ip1).norm();
  std::cout << "[ null space ] |q - q_rest| " << initial_distance << " -> " << (q - q0_).norm()
            << " rad; camera moved " << moved * 1e3 << " mm, " << rotation.angle() * 180 / M_PI << " deg\n";
  EXPECT_LT((q - q0_).norm(), 0.1 * initial_distance);
  EXPECT_LT(moved, 2e-3);
  EXPECT_LT(rotation.angle(), 0.02);
}

TEST_F(RcmControllerTest, RcmPriorityKeepsTheRcmExactlyAndStillMovesTheTask) {
  RcmControllerParams p = referenceParams();
  p.rcm_priority = true;
  RcmController controller(model_, robot::tiltEndoscope(), p);
  ASSERT_TRUE(controller.initialise(q0_, 1.0));
  const Frames f0 = frames(q0_);
  RcmStepOutput out;
  ASSERT_EQ(controller.step(input(q0_, vz(0.1), f0.x_ip1, 0.01), out), RcmStatus::Ok);
  EXPECT_LT(out.rcm_error_predicted, 1e-5);
  const Frames f1 = frames(out.q_command);
  EXPECT_NEAR((f0.camera.linear().transpose() * (f1.x_ip1 - f0.x_ip1)).z(), 1.2e-3, 1e-5);
  // An RCM error is corrected first: with a 2 mm offset, the predicted error is (1 − Kp dt) of it.
  const Eigen::Vector3d offset = (f0.x_ip1 - f0.x_i).unitOrthogonal() * 0.002;
  ASSERT_TRUE(controller.initialise(q0_, 1.0));
  ASSERT_EQ(controller.step(input(q0_, vz(0.1), rcmPoint(f0.x_i, f0.x_ip1, 0.5) + offset, 0.005), out),
            RcmStatus::Ok);
  EXPECT_NEAR(out.rcm_error_predicted, 0.001, 2e-5);
}

// ---------------------------------------------------------------- any serial arm: n = 6 (UR5e), n < 6 refused

class RcmControllerUr5e : public ::testing::Test {
 protected:
  RcmControllerUr5e()
      : model_(robot::loadEndoscopeRobot(test::ur5eUrdfPath(), robot::tiltEndoscope())),
        data_(model_),
        q0_(robot::startConfiguration(model_, robot::tiltEndoscope())) {
    EXPECT_EQ(robot::forwardKinematics(model_, data_, q0_), robot::KinematicsStatus::Ok);
    x_i_ = data_.linkPose(model_.linkId(robot::tiltEndoscope().link_i)).translation();
    x_ip1_ = data_.linkPose(model_.linkId(robot::tiltEndoscope().link_optical)).translation();
  }
  RcmStepInput input(const robot::JointVector& q, const Vector6d& task, RcmMode mode) const {
    RcmStepInput in;
    in.q = q;
    in.task_camera = task;
    in.p_trocar_world = rcmPoint(x_i_, x_ip1_, 0.6);
    in.dt = 0.005;
    in.mode = mode;
    return in;
  }
  robot::RobotModel model_;
  robot::KinematicsData data_;
  robot::JointVector q0_;
  Eigen::Vector3d x_i_, x_ip1_;
};

TEST_F(RcmControllerUr5e, StepsTheSixJointArm) {
  RcmController controller(model_, robot::tiltEndoscope());
  EXPECT_EQ(controller.numJoints(), 6);
  ASSERT_TRUE(controller.initialise(q0_, 0.6));
  Vector6d twist;
  twist << 0.0, 0.0, 0.01, 0.05, -0.05, 0.1;
  RcmStepOutput out;
  ASSERT_EQ(controller.step(input(q0_, twist, RcmMode::Velocity), out), RcmStatus::Ok) << toString(out.status);
  ASSERT_EQ(out.qd.size(), 6);
  ASSERT_EQ(out.q_command.size(), 6);
  EXPECT_GT(out.qd.norm(), 1e-3);
  EXPECT_LT(out.rcm_error_predicted, 1e-5);
  EXPECT_GT(controller.minSingularValue(), 1e-3);  // a square, regular J_cp at the start configuration
  // The composite system is square: the task rows are met exactly (up to the damping).
  const Eigen::Isometry3d before = data_.linkPose(model_.linkId(robot::tiltEndoscope().link_optical));
  ASSERT_EQ(robot::forwardKinematics(model_, data_, out.q_command), robot::KinematicsStatus::Ok);
  const Eigen::Isometry3d& after = data_.linkPose(model_.linkId(robot::tiltEndoscope().link_optical));
  const Eigen::AngleAxisd rotation(before.linear().transpose() * after.linear());
  const Eigen::Vector3d omega = rotation.angle() * rotation.axis() / 0.005;
  EXPECT_NEAR(omega.z(), 0.1, 1e-3);
  EXPECT_NEAR((before.linear().transpose() * (after.translation() - before.translation())).z() / 0.005, 0.01, 1e-4);

  // A joint vector of another arm is refused, with nothing commanded.
  const robot::JointVector seven = robot::JointVector::Zero(7);
  EXPECT_EQ(controller.step(input(seven, twist, RcmMode::Velocity), out), RcmStatus::WrongJointCount);
  EXPECT_EQ(out.dq, robot::JointVector::Zero(7));
  EXPECT_EQ(out.velocity_scale, 0.0);
  EXPECT_FALSE(controller.initialise(seven, 0.6));
  RcmControllerParams wrong_rest;
  wrong_rest.q_rest = seven;
  EXPECT_NE(controller.setParams(wrong_rest).find("q_rest must have 6 entries"), std::string::npos);
  EXPECT_THROW(RcmController(model_, robot::tiltEndoscope(), wrong_rest), std::invalid_argument);
}

// n = 6: J_cp is square, there is no null space, and the rest-configuration objective does nothing — exactly.
TEST_F(RcmControllerUr5e, NullSpaceObjectiveDoesNothingForSixJoints) {
  for (const bool priority : {false, true}) {
    RcmControllerParams off;
    off.rcm_priority = priority;
    RcmControllerParams on = off;
    on.nullspace_gain = 5.0;
    on.q_rest = robot::JointVector(q0_ + robot::JointVector::Constant(6, 0.5));  // far from q0
    RcmController without(model_, robot::tiltEndoscope(), off);
    RcmController with(model_, robot::tiltEndoscope(), on);
    ASSERT_TRUE(without.initialise(q0_, 0.6));
    ASSERT_TRUE(with.initialise(q0_, 0.6));
    robot::JointVector q_without = q0_, q_with = q0_;
    Vector6d e;
    e << 0.01, -0.02, 0.05, 0.02, -0.01, 0.03;
    for (int k = 0; k < 50; ++k) {
      RcmStepOutput a, b;
      ASSERT_EQ(without.step(input(q_without, e, RcmMode::Error), a), RcmStatus::Ok);
      ASSERT_EQ(with.step(input(q_with, e, RcmMode::Error), b), RcmStatus::Ok);
      ASSERT_EQ(a.qd, b.qd) << "step " << k << (priority ? " (RCM priority)" : "");
      q_without = a.q_command;
      q_with = b.q_command;
    }
  }
}

TEST(RcmControllerArms, FewerThanSixJointsAreRefused) {
  // The UR5e with its last joint fixed: 5 actuated joints cannot serve 4 task rows and 3 RCM rows.
  std::ifstream file(test::ur5eUrdfPath());
  std::stringstream text;
  text << file.rdbuf();
  std::string urdf = text.str();
  const std::string joint6 = "<joint name=\"ur5e_joint_6\" type=\"revolute\">";
  ASSERT_NE(urdf.find(joint6), std::string::npos);
  urdf.replace(urdf.find(joint6), joint6.size(), "<joint name=\"ur5e_joint_6\" type=\"fixed\">");
  const robot::RobotModel five = robot::RobotModel::fromUrdfString(urdf, "world", robot::tiltEndoscope().link_optical);
  ASSERT_EQ(five.nq(), 5);
  try {
    RcmController controller(five, robot::tiltEndoscope());
    ADD_FAILURE() << "a 5-joint arm was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("has 5"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pivot::control
