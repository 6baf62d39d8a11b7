#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include "kdl_chain.hpp"  // private to the robot layer: the KDL chain behind the model

#include <kdl/chainjnttojacsolver.hpp>

#include "jacobian_check.hpp"
#include "test_data.hpp"

#include <gtest/gtest.h>

namespace pivot::robot {
namespace {

struct Fixture {
  RobotModel model = loadEndoscopeRobot(test::urdfPath(), tiltEndoscope());
  KinematicsData data{model};
  LinkId camera = model.linkId(tiltEndoscope().link_optical);
  LinkId x_i = model.linkId(tiltEndoscope().link_i);

  Eigen::Isometry3d pose(const Eigen::VectorXd& q, LinkId link) {
    EXPECT_EQ(forwardKinematics(model, data, q), KinematicsStatus::Ok);
    return data.linkPose(link);
  }
  Eigen::Matrix<double, 6, Eigen::Dynamic> jacobian(const Eigen::VectorXd& q, LinkId link) {
    Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, model.nq());
    EXPECT_EQ(forwardKinematics(model, data, q), KinematicsStatus::Ok);
    EXPECT_EQ(linkJacobian(model, data, link, J), KinematicsStatus::Ok);
    return J;
  }
};

TEST(Kinematics, AuthorsStartConfigurationReproducesPublishedPoses) {
  Fixture f;
  const Eigen::VectorXd q0 = authorsStartConfiguration();
  const Eigen::Isometry3d camera = f.pose(q0, f.camera);
  const Eigen::Vector3d p_i = f.data.linkPose(f.x_i).translation();
  const Eigen::Vector3d p_ip1 = camera.translation();
  // the authors' recorded start pose (docs/method.md, computed independently): within 0.1 mm.
  EXPECT_LT((p_ip1 - Eigen::Vector3d(0.843198, -0.056840, 0.197582)).norm(), 1e-4);
  EXPECT_LT((p_i - Eigen::Vector3d(0.826310, 0.139219, 0.407045)).norm(), 1e-4);
  EXPECT_NEAR((p_ip1 - p_i).norm(), 0.2874, 1e-9);
  // Optical z axis is parallel to (and points along) the shaft.
  const Eigen::Vector3d shaft = (p_ip1 - p_i).normalized();
  EXPECT_NEAR(camera.linear().col(2).dot(shaft), 1.0, 1e-12);
  EXPECT_LT((camera.linear().col(2) - Eigen::Vector3d(0.05876, -0.68218, -0.72882)).norm(), 1e-4);
  // Proper rotation.
  EXPECT_NEAR(camera.linear().determinant(), 1.0, 1e-12);
}

TEST(Kinematics, FlangeHeightAtZero) {
  const RobotModel model = RobotModel::fromUrdfFile(test::urdfPath(), "world", "lbr_link_ee");
  KinematicsData data(model);
  ASSERT_EQ(forwardKinematics(model, data, Eigen::VectorXd::Zero(7)), KinematicsStatus::Ok);
  const Eigen::Vector3d p = data.linkPose(model.numLinks() - 1).translation();
  EXPECT_NEAR(p.z(), 1.266, 1e-12);
  EXPECT_NEAR(p.x(), 0.0, 1e-12);
  EXPECT_NEAR(p.y(), 0.0, 1e-12);
}

TEST(Kinematics, StraightScopeShaftLength) {
  const RobotModel model = loadEndoscopeRobot(test::urdfPath(), straightEndoscope());
  KinematicsData data(model);
  ASSERT_EQ(forwardKinematics(model, data, authorsStartConfiguration()), KinematicsStatus::Ok);
  const Eigen::Isometry3d& cam = data.linkPose(model.linkId(straightEndoscope().link_optical));
  const Eigen::Vector3d p_i = data.linkPose(model.linkId(straightEndoscope().link_i)).translation();
  EXPECT_NEAR((cam.translation() - p_i).norm(), 0.1753, 1e-9);
  EXPECT_NEAR(cam.linear().col(2).dot((cam.translation() - p_i).normalized()), 1.0, 1e-12);
}

// Fixed seed 20261214: 1000 configurations uniform inside the joint limits.
std::vector<Eigen::VectorXd> randomConfigurations(const RobotModel& model) {
  return test::uniformSamples(model.positionLower(), model.positionUpper(), 1000, 20261214);
}

TEST(Kinematics, JacobiansMatchFiniteDifferences) {
  Fixture f;
  const auto samples = randomConfigurations(f.model);
  for (const LinkId link : {f.x_i, f.camera, f.model.linkId("lbr_link_4"), f.model.linkId("lbr_link_ee")}) {
    SCOPED_TRACE(f.model.linkNames()[static_cast<std::size_t>(link)]);
    EXPECT_TRUE(test::checkPoseJacobian(
        samples, [&](const Eigen::VectorXd& q) { return f.pose(q, link); },
        [&](const Eigen::VectorXd& q) { return f.jacobian(q, link); }, 1e-6));
  }
}

TEST(Kinematics, JacobianAgreesWithKdlSolver) {
  Fixture f;
  KDL::ChainJntToJacSolver solver(kdlChain(f.model));
  for (const auto& q : test::uniformSamples(f.model.positionLower(), f.model.positionUpper(), 50, 7)) {
    KDL::JntArray q_kdl(7);
    q_kdl.data = q;
    KDL::Jacobian J_kdl(7);
    ASSERT_GE(solver.JntToJac(q_kdl, J_kdl), 0);
    EXPECT_LT((J_kdl.data - f.jacobian(q, f.camera)).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Kinematics, BadInputGivesStatusAndLeavesDataUnchanged) {
  Fixture f;
  const Eigen::Isometry3d before = f.pose(authorsStartConfiguration(), f.camera);
  EXPECT_EQ(forwardKinematics(f.model, f.data, Eigen::VectorXd::Zero(6)), KinematicsStatus::WrongJointCount);
  Eigen::VectorXd q_nan = Eigen::VectorXd::Zero(7);
  q_nan[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(forwardKinematics(f.model, f.data, q_nan), KinematicsStatus::NonFiniteInput);
  EXPECT_TRUE(f.data.linkPose(f.camera).isApprox(before, 0.0));

  Eigen::Matrix<double, 6, Eigen::Dynamic> J_wrong(6, 6);
  EXPECT_EQ(linkJacobian(f.model, f.data, f.camera, J_wrong), KinematicsStatus::WrongJacobianSize);
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, 7);
  EXPECT_EQ(linkJacobian(f.model, f.data, f.model.numLinks(), J), KinematicsStatus::InvalidLink);
  EXPECT_EQ(linkJacobian(f.model, f.data, -1, J), KinematicsStatus::InvalidLink);
  EXPECT_STRNE(toString(KinematicsStatus::WrongJointCount), "");
}

}  // namespace
}  // namespace pivot::robot
