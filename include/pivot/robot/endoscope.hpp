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

/// The authors' start configuration q0 (rad), "best re pos" of h_rcm_vs_server_node.cpp
/// (reference-implementation.md section 1.13): the tilt scope's tip sits at the trocar here.
Eigen::VectorXd authorsStartConfiguration();

/// The folder holding pivot's models: $PIVOT_MODELS_DIR if set, else share/pivot/models next to the
/// executable (a relocated installation), else the configured installation's share/pivot/models, else the
/// source tree's models/ (a developer's build run in place).
std::string modelsDirectory();
/// modelsDirectory() + "/lbr_med7_r800_storz.urdf": the one robot description.
std::string defaultUrdfPath();

/// The chain world → optical frame of @p scope from @p urdf_path.
RobotModel loadEndoscopeRobot(const std::string& urdf_path, const EndoscopeLinks& scope);

}  // namespace pivot::robot
