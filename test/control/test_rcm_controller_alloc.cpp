// The control step allocates nothing: 1000 steps over every code path (both modes, both projections' solvers,
// RCM priority, null space, limits and refused steps, μ > 0 and the μ = 0 SVD fallback), with the homography task
// error computed in the loop — for the 7-joint LBR and the 6-joint UR5e.
#include <pivot/control/homography_task.hpp>
#include <pivot/control/rcm_controller.hpp>

#include "alloc_counter.hpp"
#include "test_data.hpp"

#include <gtest/gtest.h>

namespace pivot::control {
namespace {

class RcmControllerAllocation : public ::testing::TestWithParam<std::string> {};

TEST_P(RcmControllerAllocation, ThousandStepsAllocateNothing) {
  const std::string urdf = GetParam() == "ur5e" ? test::ur5eUrdfPath() : test::urdfPath();
  const robot::RobotModel model = robot::loadEndoscopeRobot(urdf, robot::tiltEndoscope());
  robot::KinematicsData data(model);
  const robot::JointVector q0 = robot::startConfiguration(model, robot::tiltEndoscope());
  ASSERT_EQ(robot::forwardKinematics(model, data, q0), robot::KinematicsStatus::Ok);
  const Eigen::Vector3d x_i = data.linkPose(model.linkId(robot::tiltEndoscope().link_i)).translation();
  const Eigen::Vector3d x_ip1 = data.linkPose(model.linkId(robot::tiltEndoscope().link_optical)).translation();
  const Eigen::Vector3d trocar = rcmPoint(x_i, x_ip1, 0.7);

  RcmControllerParams plain;  // paper PID
  RcmControllerParams priority;
  priority.rcm_priority = true;
  priority.nullspace_gain = 0.5;
  priority.velocity_limit_fraction = 0.05;  // exercise the velocity limit
  RcmControllerParams undamped;  // μ = 0: the SVD form of the pseudo-inverse
  undamped.damping = 0.0;
  undamped.rcm_priority = true;
  RcmController a(model, robot::tiltEndoscope(), plain);
  RcmController b(model, robot::tiltEndoscope(), priority);
  RcmController c(model, robot::tiltEndoscope(), undamped);
  ASSERT_TRUE(a.initialise(q0, 0.7));
  ASSERT_TRUE(b.initialise(q0, 0.7));
  ASSERT_TRUE(c.initialise(q0, 0.7));

  Eigen::Matrix3d K;
  K << 386.172, 0.0, 164.881, 0.0, 390.572, 135.814, 0.0, 0.0, 1.0;
  Eigen::Matrix3d G = Eigen::Matrix3d::Identity();

  PIVOT_REQUIRE_ALLOCATION_COUNTING();
  const std::size_t before_work = test::allocationCount();
  { Eigen::VectorXd probe(100); probe.setZero(); }  // the counter sees Eigen's allocator
  ASSERT_GT(test::allocationCount(), before_work);

  RcmStepInput in;
  in.p_trocar_world = trocar;
  in.dt = 0.005;
  RcmStepOutput out;
  robot::JointVector qa = q0, qb = q0, qc = q0;
  double sigma_min = 0.0;
  int accepted = 0, refused = 0, limited = 0;
  test::AllocationGuard guard;
  for (int k = 0; k < 1000; ++k) {
    G(0, 2) = 60.0 * std::sin(0.01 * k);  // up to 0.16 rad/s of pivoting: some steps hit the limit
    G(1, 0) = 0.01 * std::cos(0.02 * k);
    Vector6d e_t;
    if (homographyTaskError(G, K, K, e_t) != TaskStatus::Ok) ++refused;
    in.task_camera = e_t;
    in.mode = (k % 3 == 0) ? RcmMode::Velocity : RcmMode::Error;
    in.p_trocar_world = (k % 100 == 50) ? Eigen::Vector3d(trocar + Eigen::Vector3d(0.05, 0, 0)) : trocar;
    in.q = qa;
    if (a.step(in, out) == RcmStatus::Ok) {
      qa = out.q_command;
      ++accepted;
    } else {
      ++refused;
    }
    in.q = qb;
    if (b.step(in, out) == RcmStatus::Ok) {
      qb = out.q_command;
      ++accepted;
      if (out.limits != kLimitNone) ++limited;
    } else {
      ++refused;
    }
    in.q = qc;
    if (k % 10 == 0) {
      if (c.step(in, out) == RcmStatus::Ok) {
        qc = out.q_command;
        ++accepted;
      } else {
        ++refused;
      }
    }
    if (k == 500) a.resetTaskState();
    sigma_min += a.minSingularValue();  // the on-demand diagnostic too
  }
  const std::size_t allocations = guard.count();
  EXPECT_EQ(allocations, 0u);
  EXPECT_GT(accepted, 2000);
  EXPECT_GT(sigma_min, 0.0);
  EXPECT_GT(refused, 0);  // the refusal path ran too
  EXPECT_GT(limited, 0);  // and the limit path
}

INSTANTIATE_TEST_SUITE_P(Arms, RcmControllerAllocation, ::testing::Values("lbr", "ur5e"));

}  // namespace
}  // namespace pivot::control
