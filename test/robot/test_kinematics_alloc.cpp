#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include "alloc_counter.hpp"
#include "test_data.hpp"

#include <gtest/gtest.h>

namespace pivot::robot {
namespace {

TEST(KinematicsAllocation, FkAndTwoJacobiansAllocateNothingAfterSetUp) {
  const RobotModel model = loadEndoscopeRobot(test::urdfPath(), tiltEndoscope());
  KinematicsData data(model);
  const LinkId camera = model.linkId(tiltEndoscope().link_optical);
  const LinkId x_i = model.linkId(tiltEndoscope().link_i);
  Eigen::Matrix<double, 6, 7> J_i, J_ip1;
  Eigen::VectorXd q = authorsStartConfiguration();

  PIVOT_REQUIRE_ALLOCATION_COUNTING();
  const std::size_t before_work = test::allocationCount();
  { Eigen::VectorXd probe(100); probe.setZero(); }  // the counter sees Eigen's allocator
  ASSERT_GT(test::allocationCount(), before_work);

  double sink = 0.0;
  test::AllocationGuard guard;
  for (int k = 0; k < 1000; ++k) {
    q[0] += 1e-4;
    ASSERT_EQ(forwardKinematics(model, data, q), KinematicsStatus::Ok);
    ASSERT_EQ(linkJacobian(model, data, x_i, J_i), KinematicsStatus::Ok);
    ASSERT_EQ(linkJacobian(model, data, camera, J_ip1), KinematicsStatus::Ok);
    sink += data.linkPose(camera).translation().x() + J_i(0, 0) + J_ip1(5, 6);
  }
  EXPECT_EQ(guard.count(), 0u);
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace pivot::robot
