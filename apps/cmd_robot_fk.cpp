// `pivot fk`: the endoscope camera pose and x_i at given joint positions.
#include "command.hpp"

#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <memory>

namespace pivot::apps {
namespace {

struct FkOptions {
  std::string q_text;
  std::string urdf;
  std::string scope = "tilt";
  bool json = false;
};

int runFk(const FkOptions& options) {
  const robot::EndoscopeLinks scope = robot::endoscopeByName(options.scope);
  const std::string urdf = options.urdf.empty() ? robot::defaultUrdfPath() : options.urdf;
  const robot::RobotModel model = robot::loadEndoscopeRobot(urdf, scope);

  Eigen::VectorXd q;
  if (options.q_text == "start") {
    q = robot::startConfiguration(model, scope);  // the authors' q0 on the LBR, derived for any other arm
  } else {
    const std::vector<double> values = parseDoubleList(options.q_text, "--q");
    q = Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
  }
  if (q.size() != model.nq()) {
    throw CLI::ValidationError("--q", "expected " + std::to_string(model.nq()) + " joint positions, got " +
                                          std::to_string(q.size()));
  }
  for (int j = 0; j < model.nq(); ++j) {
    if (q[j] < model.positionLower()[j] || q[j] > model.positionUpper()[j]) {
      std::cerr << "pivot fk: warning: joint " << model.jointNames()[static_cast<std::size_t>(j)] << " = " << q[j]
                << " rad is outside its limits [" << model.positionLower()[j] << ", " << model.positionUpper()[j]
                << "]\n";
    }
  }

  robot::KinematicsData data(model);
  if (const auto status = robot::forwardKinematics(model, data, q); status != robot::KinematicsStatus::Ok) {
    throw std::runtime_error(robot::toString(status));
  }
  const Eigen::Isometry3d& camera = data.linkPose(model.linkId(scope.link_optical));
  const Eigen::Vector3d p_i = data.linkPose(model.linkId(scope.link_i)).translation();
  const Eigen::Vector3d p_camera = camera.translation();
  const Eigen::Matrix3d R = camera.linear();
  const Eigen::Quaterniond quat(R);
  const double shaft_length = (p_camera - p_i).norm();

  if (options.json) {
    nlohmann::json out;
    out["camera_position"] = {p_camera.x(), p_camera.y(), p_camera.z()};
    out["camera_rotation"] = nlohmann::json::array();
    for (int r = 0; r < 3; ++r) out["camera_rotation"].push_back({R(r, 0), R(r, 1), R(r, 2)});
    out["camera_quaternion_xyzw"] = {quat.x(), quat.y(), quat.z(), quat.w()};
    out["p_i"] = {p_i.x(), p_i.y(), p_i.z()};
    out["shaft_length"] = shaft_length;
    out["scope"] = scope.name;
    out["q"] = std::vector<double>(q.data(), q.data() + q.size());
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::printf("endoscope: %s  (%s → %s)\n", scope.name.c_str(), scope.link_i.c_str(), scope.link_optical.c_str());
  std::printf("q [rad]:");
  for (int j = 0; j < q.size(); ++j) std::printf(" %.8f", q[j]);
  std::printf("\ncamera optical frame x_{i+1} [m]: (%.6f, %.6f, %.6f)\n", p_camera.x(), p_camera.y(), p_camera.z());
  std::printf("camera rotation R_WC:\n");
  for (int r = 0; r < 3; ++r) std::printf("  [% .6f % .6f % .6f]\n", R(r, 0), R(r, 1), R(r, 2));
  std::printf("camera quaternion (x, y, z, w): (%.6f, %.6f, %.6f, %.6f)\n", quat.x(), quat.y(), quat.z(), quat.w());
  std::printf("x_i [m]: (%.6f, %.6f, %.6f)\n", p_i.x(), p_i.y(), p_i.z());
  std::printf("shaft length ||x_{i+1} - x_i|| [m]: %.6f\n", shaft_length);
  return 0;
}

const Command fk_command{
    "fk", "Forward kinematics: the endoscope camera optical frame and x_i at joint positions q",
    [](CLI::App& app) -> RunFunction {
      auto options = std::make_shared<FkOptions>();
      app.add_option("--q", options->q_text,
                     "joint positions q1,...,q7 in rad, or 'start' for the authors' start configuration")
          ->required();
      app.add_option("--robot", options->urdf, "robot description (URDF); default: pivot's LBR Med 7 + Storz scopes");
      app.add_option("--scope", options->scope, "endoscope on the flange")->check(CLI::IsMember({"tilt", "straight"}));
      app.add_flag("--json", options->json, "print JSON (camera_position, camera_rotation, camera_quaternion_xyzw, p_i, shaft_length)");
      return [options] { return runFk(*options); };
    }};

}  // namespace
}  // namespace pivot::apps
