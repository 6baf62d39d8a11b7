#pragma once
/// @file
/// The endoscopes of the robot description and where pivot finds its model files.

#include <pivot/robot/robot_model.hpp>

#include <string>

namespace pivot::robot {

/// The links of one endoscope on the URDF: x_i (link_i) and the camera optical frame x_{i+1}
/// (link_optical), paper eq. (lambda). The shaft length L = ||x_{i+1} − x_i|| follows from the URDF.
struct EndoscopeLinks {
  std::string name;          ///< "tilt" or "straight"
  std::string base_link;     ///< root of the chain ("world")
  std::string link_i;        ///< x_i: on the shaft axis, L behind the optical centre
  std::string link_optical;  ///< x_{i+1}: camera optical frame (OpenCV: x right, y down, z forward)
};

/// The paper's Storz Endocameleon tilt scope (default).
EndoscopeLinks tiltEndoscope();
/// The Storz straight scope.
EndoscopeLinks straightEndoscope();
/// "tilt" or "straight". @throws ModelError for any other name.
EndoscopeLinks endoscopeByName(const std::string& name);

/// The authors' start configuration q0 (rad) of the LBR Med 7, "best re pos" of their server node
/// (docs/method.md §start): the tilt scope's tip sits at the trocar here.
Eigen::VectorXd authorsStartConfiguration();

/// World height (m) of the tilt scope's optical centre x_{i+1} at authorsStartConfiguration() on the LBR Med 7
/// (`pivot fk --q start`; test_robot checks it against the LBR's forward kinematics): the trocar height of pivot's
/// scene, which startConfiguration() gives every other arm.
inline constexpr double kStartTipHeight = 0.197582;

/// The configuration an arm starts from, with the scope's tip x_{i+1} at the trocar (λ = 1):
/// - the LBR Med 7 (joints lbr_A1 … lbr_A7): authorsStartConfiguration(), unchanged;
/// - any other arm: derived by inverse kinematics on @p model. The optical frame is placed with
///   - the shaft (x_i → x_{i+1}, the optical axis) pointing straight down (world −z),
///   - the tip at the world height kStartTipHeight and at a horizontal reach r from the base along world +x,
///   - a roll ψ about the shaft (ψ = 0: image up = world +x);
///   over the candidates r ∈ {0.30, 0.35, …, 0.80} m and ψ ∈ {0, 90°, 180°, 270°}, each solved by damped
///   Newton steps from 24 fixed seeds (the middle of the limits and 23 drawn with std::mt19937_64(1)), revolute
///   angles wrapped by 2π towards 0 where the limits allow. A solution counts when the pose is met to 1e-10,
///   every joint is at least min(0.5 rad, 10 % of its range) inside its limits and the arm is clear of the
///   patient (every link origin before x_i that is within 0.25 m horizontally of the tip lies at least 0.1 m
///   above it: elbow up, nothing in the phantom); of those, the one whose camera
///   Jacobian (6 × n, world [v; ω]) has the largest smallest singular value — the furthest from a singularity,
///   where the RCM controller can pivot in every direction — is returned. Deterministic.
/// @return n joint positions (rad)
/// @throws ModelError when no candidate is reachable with that margin (the message says so).
Eigen::VectorXd startConfiguration(const RobotModel& model, const EndoscopeLinks& scope);

/// The folder holding pivot's models: $PIVOT_MODELS_DIR if set, else share/pivot/models next to the
/// executable (a relocated installation), else the configured installation's share/pivot/models, else the
/// source tree's models/ (a developer's build run in place).
std::string modelsDirectory();
/// modelsDirectory() + "/lbr_med7_r800_storz.urdf": the default robot description (the authors' arm).
std::string defaultUrdfPath();

/// The chain world → optical frame of @p scope from @p urdf_path.
RobotModel loadEndoscopeRobot(const std::string& urdf_path, const EndoscopeLinks& scope);

}  // namespace pivot::robot
