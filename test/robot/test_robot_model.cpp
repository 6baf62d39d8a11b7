#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include "test_data.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace pivot::robot {
namespace {

constexpr double kDeg = M_PI / 180.0;

RobotModel tiltRobot() { return loadEndoscopeRobot(test::urdfPath(), tiltEndoscope()); }

TEST(RobotModel, JointNamesAndPublishedLimits) {
  const RobotModel model = tiltRobot();
  ASSERT_EQ(model.nq(), 7);
  const double pos_deg[7] = {170, 120, 170, 120, 170, 120, 175};
  const double vel_deg[7] = {98, 98, 100, 130, 140, 180, 180};
  for (int j = 0; j < 7; ++j) {
    EXPECT_EQ(model.jointNames()[static_cast<std::size_t>(j)], "lbr_A" + std::to_string(j + 1));
    EXPECT_NEAR(model.positionUpper()[j], pos_deg[j] * kDeg, 1e-12);
    EXPECT_NEAR(model.positionLower()[j], -pos_deg[j] * kDeg, 1e-12);
    EXPECT_NEAR(model.velocityLimit()[j], vel_deg[j] * kDeg, 1e-12);
  }
  EXPECT_EQ(model.baseLink(), "world");
  EXPECT_EQ(model.tipLink(), "storz_tilt_endoscope_link_cm_optical");
}

std::string writeTemp(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / name;
  std::ofstream(path) << text;
  return path.string();
}

void expectModelError(const std::function<void()>& build, const std::string& fragment) {
  try {
    build();
    ADD_FAILURE() << "expected ModelError containing '" << fragment << "'";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(RobotModel, MissingFileIsReported) {
  expectModelError([] { RobotModel::fromUrdfFile("/nonexistent/robot.urdf", "world", "x"); }, "cannot open");
}

TEST(RobotModel, MalformedXmlIsReported) {
  const std::string path = writeTemp("pivot_malformed.urdf", "<robot name='r'><link name='a'></robot");
  expectModelError([&] { RobotModel::fromUrdfFile(path, "a", "a"); }, "not a valid URDF");
  expectModelError([] { RobotModel::fromUrdfString("", "a", "a"); }, "empty");
}

TEST(RobotModel, UnknownLinkIsReported) {
  expectModelError([] { RobotModel::fromUrdfFile(test::urdfPath(), "world", "no_such_link"); },
                   "unknown tip link 'no_such_link'");
  expectModelError([] { RobotModel::fromUrdfFile(test::urdfPath(), "no_base", "lbr_link_ee"); },
                   "unknown base link");
  const RobotModel model = tiltRobot();
  expectModelError([&] { model.linkId("storz_endoscope_link_1"); }, "not on the chain");
  EXPECT_FALSE(model.findLink("storz_endoscope_link_1").has_value());
}

TEST(RobotModel, DisconnectedChainIsReported) {
  // The straight scope's optical frame does not descend from the tilt scope's link_1.
  expectModelError(
      [] { RobotModel::fromUrdfFile(test::urdfPath(), "storz_tilt_endoscope_link_1", "storz_endoscope_link_cm_optical"); },
      "no chain connects");
  // Base below tip reversed.
  expectModelError([] { RobotModel::fromUrdfFile(test::urdfPath(), "lbr_link_ee", "world"); }, "no chain connects");
}

TEST(RobotModel, UnknownEndoscopeNameIsReported) {
  expectModelError([] { endoscopeByName("fisheye"); }, "unknown endoscope");
}

TEST(RobotModel, NonUnitAxesAreNormalised) {
  const std::string urdf = R"(<robot name="r">
    <link name="a"/><link name="b"/>
    <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
      <origin xyz="0 0 0.1"/><axis xyz="0 0 0.01"/><limit lower="-1" upper="1" velocity="2" effort="1"/></joint>
  </robot>)";
  const RobotModel model = RobotModel::fromUrdfString(urdf, "a", "b");
  KinematicsData data(model);
  Eigen::VectorXd q(1);
  q << 0.5;
  ASSERT_EQ(forwardKinematics(model, data, q), KinematicsStatus::Ok);
  const Eigen::Matrix3d R = data.linkPose(1).linear();
  EXPECT_NEAR(R(0, 0), std::cos(0.5), 1e-12);
  EXPECT_NEAR(R(1, 0), std::sin(0.5), 1e-12);
}

TEST(RobotModel, RevoluteJointWithoutLimitIsReported) {
  const std::string urdf = R"(<robot name="r">
    <link name="a"/><link name="b"/>
    <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
  </robot>)";
  // urdfdom itself refuses revolute joints without <limit>; either way the error is clear.
  EXPECT_THROW(RobotModel::fromUrdfString(urdf, "a", "b"), ModelError);
}

}  // namespace
}  // namespace pivot::robot
