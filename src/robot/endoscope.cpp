#include <pivot/robot/endoscope.hpp>

#include <cstdlib>
#include <filesystem>
#include <system_error>

#ifndef PIVOT_SOURCE_MODELS_DIR
#define PIVOT_SOURCE_MODELS_DIR ""
#endif
#ifndef PIVOT_INSTALL_MODELS_DIR
#define PIVOT_INSTALL_MODELS_DIR ""
#endif

namespace pivot::robot {
namespace fs = std::filesystem;

EndoscopeLinks tiltEndoscope() {
  return {"tilt", "world", "storz_tilt_endoscope_link_1", "storz_tilt_endoscope_link_cm_optical"};
}

EndoscopeLinks straightEndoscope() {
  return {"straight", "world", "storz_endoscope_link_1", "storz_endoscope_link_cm_optical"};
}

EndoscopeLinks endoscopeByName(const std::string& name) {
  if (name == "tilt") return tiltEndoscope();
  if (name == "straight") return straightEndoscope();
  throw ModelError("unknown endoscope '" + name + "' (expected 'tilt' or 'straight')");
}

Eigen::VectorXd authorsStartConfiguration() {
  Eigen::VectorXd q0(7);
  q0 << 0.26475579, 0.87986609, -0.04439981, -1.17369424, 0.43113507, -0.60086285, 0.47310088;
  return q0;
}

std::string modelsDirectory() {
  if (const char* env = std::getenv("PIVOT_MODELS_DIR"); env && *env) return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share" / "pivot" / "models";
    if (fs::is_directory(installed, ec)) return installed.string();
  }
  if (fs::is_directory(PIVOT_INSTALL_MODELS_DIR, ec)) return PIVOT_INSTALL_MODELS_DIR;
  return PIVOT_SOURCE_MODELS_DIR;
}

std::string defaultUrdfPath() { return (fs::path(modelsDirectory()) / "lbr_med7_r800_storz.urdf").string(); }

RobotModel loadEndoscopeRobot(const std::string& urdf_path, const EndoscopeLinks& scope) {
  RobotModel model = RobotModel::fromUrdfFile(urdf_path, scope.base_link, scope.link_optical);
  model.linkId(scope.link_i);  // x_i must lie on the chain to the optical frame
  return model;
}

}  // namespace pivot::robot
