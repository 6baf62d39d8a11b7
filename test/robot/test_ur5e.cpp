// The UR5e description (models/ur5e_storz.urdf): its forward kinematics is Universal Robots' DH product, it carries
// exactly the LBR's scopes, and startConfiguration() gives it a start pose with the shaft vertical at the trocar.
// Also: chains longer than kMaxJoints are refused.
#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include "jacobian_check.hpp"
#include "test_data.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <sstream>

namespace pivot::robot {
namespace {

// Universal Robots' published standard DH parameters of the UR5e.
constexpr double kA[6] = {0.0, -0.425, -0.3922, 0.0, 0.0, 0.0};
constexpr double kD[6] = {0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996};
constexpr double kAlpha[6] = {M_PI / 2, 0.0, 0.0, M_PI / 2, -M_PI / 2, 0.0};

/// Standard DH: T = Π Rot_z(θ_k) Trans_z(d_k) Trans_x(a_k) Rot_x(α_k), base → flange.
Eigen::Isometry3d dhForwardKinematics(const Eigen::VectorXd& q) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int k = 0; k < 6; ++k) {
    T = T * Eigen::AngleAxisd(q[k], Eigen::Vector3d::UnitZ()) * Eigen::Translation3d(0, 0, kD[k]) *
        Eigen::Translation3d(kA[k], 0, 0) * Eigen::AngleAxisd(kAlpha[k], Eigen::Vector3d::UnitX());
  }
  return T;
}

TEST(Ur5e, ForwardKinematicsIsTheDhProduct) {
  const RobotModel model = RobotModel::fromUrdfFile(test::ur5eUrdfPath(), "world", "ur5e_flange");
  ASSERT_EQ(model.nq(), 6);
  KinematicsData data(model);
  double worst_position = 0.0, worst_rotation = 0.0;
  // Fixed seed 6061: 1000 configurations uniform inside the joint limits (±2π).
  for (const Eigen::VectorXd& q : test::uniformSamples(model.positionLower(), model.positionUpper(), 1000, 6061)) {
    ASSERT_EQ(forwardKinematics(model, data, q), KinematicsStatus::Ok);
    const Eigen::Isometry3d T = data.linkPose(model.numLinks() - 1);
    const Eigen::Isometry3d T_dh = dhForwardKinematics(q);
    worst_position = std::max(worst_position, (T.translation() - T_dh.translation()).norm());
    worst_rotation = std::max(worst_rotation, (T.linear() - T_dh.linear()).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst_position, 1e-12);
  EXPECT_LT(worst_rotation, 1e-12);
  // The published zero pose: flange at x = a2 + a3 = −0.8172, y = −(d4 + d6) = −0.2329, z = d1 − d5 = 0.0628.
  ASSERT_EQ(forwardKinematics(model, data, Eigen::VectorXd::Zero(6)), KinematicsStatus::Ok);
  EXPECT_LT((data.linkPose(model.numLinks() - 1).translation() - Eigen::Vector3d(-0.8172, -0.2329, 0.0628)).norm(),
            1e-12);
}

TEST(Ur5e, LimitsAreTwoPiAndPiPerSecond) {
  const RobotModel model = loadEndoscopeRobot(test::ur5eUrdfPath(), tiltEndoscope());
  ASSERT_EQ(model.nq(), 6);
  for (int j = 0; j < 6; ++j) {
    EXPECT_DOUBLE_EQ(model.positionLower()[j], -2 * M_PI);
    EXPECT_DOUBLE_EQ(model.positionUpper()[j], 2 * M_PI);
    EXPECT_DOUBLE_EQ(model.velocityLimit()[j], M_PI);
  }
}

/// flange → @p link at the (fixed) scope joints.
Eigen::Isometry3d flangeTo(const std::string& urdf, const std::string& flange, const std::string& link) {
  const RobotModel chain = RobotModel::fromUrdfFile(urdf, flange, link);
  EXPECT_EQ(chain.nq(), 0);
  KinematicsData data(chain);
  EXPECT_EQ(forwardKinematics(chain, data, Eigen::VectorXd(0)), KinematicsStatus::Ok);
  return data.linkPose(chain.numLinks() - 1);
}

// One scope geometry: the copies in the two URDFs cannot drift apart.
TEST(Ur5e, CarriesExactlyTheLbrScopes) {
  for (const EndoscopeLinks& scope : {tiltEndoscope(), straightEndoscope()}) {
    for (const std::string& link : {scope.link_i, scope.link_optical}) {
      SCOPED_TRACE(link);
      const Eigen::Isometry3d lbr = flangeTo(test::urdfPath(), "lbr_link_ee", link);
      const Eigen::Isometry3d ur = flangeTo(test::ur5eUrdfPath(), "ur5e_flange", link);
      EXPECT_LT((lbr.translation() - ur.translation()).norm(), 1e-15);
      EXPECT_LT((lbr.linear() - ur.linear()).cwiseAbs().maxCoeff(), 1e-15);
    }
  }
}

TEST(Ur5e, LinkJacobiansMatchFiniteDifferences) {
  const RobotModel model = loadEndoscopeRobot(test::ur5eUrdfPath(), tiltEndoscope());
  KinematicsData data(model);
  const auto samples = test::uniformSamples(model.positionLower(), model.positionUpper(), 1000, 6062);  // fixed seed
  for (const std::string& name : {tiltEndoscope().link_i, tiltEndoscope().link_optical, std::string("ur5e_link_4")}) {
    SCOPED_TRACE(name);
    const LinkId link = model.linkId(name);
    EXPECT_TRUE(test::checkPoseJacobian(
        samples,
        [&](const Eigen::VectorXd& q) {
          EXPECT_EQ(forwardKinematics(model, data, q), KinematicsStatus::Ok);
          return data.linkPose(link);
        },
        [&](const Eigen::VectorXd& q) {
          Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, 6);
          EXPECT_EQ(forwardKinematics(model, data, q), KinematicsStatus::Ok);
          EXPECT_EQ(linkJacobian(model, data, link, J), KinematicsStatus::Ok);
          return J;
        },
        1e-6));
  }
}

TEST(StartConfiguration, IsTheAuthorsForTheLbr) {
  const RobotModel model = loadEndoscopeRobot(test::urdfPath(), tiltEndoscope());
  EXPECT_EQ(startConfiguration(model, tiltEndoscope()), authorsStartConfiguration());
  // kStartTipHeight is the LBR's tip height there.
  KinematicsData data(model);
  ASSERT_EQ(forwardKinematics(model, data, authorsStartConfiguration()), KinematicsStatus::Ok);
  EXPECT_NEAR(data.linkPose(model.linkId(tiltEndoscope().link_optical)).translation().z(), kStartTipHeight, 1e-6);
}

TEST(StartConfiguration, Ur5eShaftIsVerticalAtTheTrocarHeightInsideTheLimits) {
  for (const EndoscopeLinks& scope : {tiltEndoscope(), straightEndoscope()}) {
    SCOPED_TRACE(scope.name);
    const RobotModel model = loadEndoscopeRobot(test::ur5eUrdfPath(), scope);
    const Eigen::VectorXd q = startConfiguration(model, scope);
    ASSERT_EQ(q.size(), 6);
    for (int j = 0; j < 6; ++j) {
      EXPECT_GE(q[j], model.positionLower()[j] + 0.5);
      EXPECT_LE(q[j], model.positionUpper()[j] - 0.5);
    }
    KinematicsData data(model);
    ASSERT_EQ(forwardKinematics(model, data, q), KinematicsStatus::Ok);
    const Eigen::Vector3d x_i = data.linkPose(model.linkId(scope.link_i)).translation();
    const Eigen::Isometry3d camera = data.linkPose(model.linkId(scope.link_optical));
    const Eigen::Vector3d shaft = (camera.translation() - x_i).normalized();
    EXPECT_LT((shaft - Eigen::Vector3d(0, 0, -1)).norm(), 1e-6);
    EXPECT_NEAR(camera.translation().z(), kStartTipHeight, 1e-9);
    EXPECT_NEAR(camera.translation().y(), 0.0, 1e-9);
    EXPECT_GE(camera.translation().x(), 0.3 - 1e-9);
    EXPECT_LE(camera.translation().x(), 0.8 + 1e-9);
    std::cout << "[ UR5e start, " << scope.name << " scope ] q = " << q.transpose() << " rad; tip at "
              << camera.translation().transpose() << " m\n";
    // Deterministic.
    EXPECT_EQ(startConfiguration(model, scope), q);
  }
}

TEST(RobotModel, ChainsLongerThanMaxJointsAreRefused) {
  const auto chain = [](int joints) {
    std::ostringstream urdf;
    urdf << "<robot name='snake'><link name='l0'/>";
    for (int k = 1; k <= joints; ++k) {
      urdf << "<link name='l" << k << "'/><joint name='j" << k << "' type='revolute'><parent link='l" << k - 1
           << "'/><child link='l" << k << "'/><origin xyz='0 0 0.1'/><axis xyz='0 1 0'/>"
           << "<limit lower='-1' upper='1' velocity='1' effort='1'/></joint>";
    }
    urdf << "</robot>";
    return urdf.str();
  };
  EXPECT_EQ(RobotModel::fromUrdfString(chain(kMaxJoints), "l0", "l" + std::to_string(kMaxJoints)).nq(), kMaxJoints);
  try {
    RobotModel::fromUrdfString(chain(kMaxJoints + 1), "l0", "l" + std::to_string(kMaxJoints + 1), "snake.urdf");
    ADD_FAILURE() << "a chain of " << kMaxJoints + 1 << " joints was accepted";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("13 actuated joints; pivot supports at most 12"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace pivot::robot
