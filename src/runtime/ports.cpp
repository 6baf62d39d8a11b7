#include <pivot/runtime/backend_factory.hpp>
#include <pivot/runtime/ports.hpp>

#include <chrono>
#include <sstream>
#include <thread>

namespace pivot::runtime {

double wallTime() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double WallClock::now() const { return wallTime(); }

void WallClock::sleepUntil(double time_s) {
  const auto due = std::chrono::steady_clock::time_point(
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(time_s)));
  std::this_thread::sleep_until(due);
}

std::pair<std::string, std::string> splitBackendName(const std::string& name) {
  const auto colon = name.find(':');
  if (colon == std::string::npos) return {name, {}};
  return {name.substr(0, colon), name.substr(colon + 1)};
}

void BackendFactory::addRobot(const std::string& scheme, Maker maker, std::string help) {
  robots_[scheme] = {std::move(maker), std::move(help)};
}

void BackendFactory::addCamera(const std::string& scheme, Maker maker, std::string help) {
  cameras_[scheme] = {std::move(maker), std::move(help)};
}

void BackendFactory::addVentilator(const std::string& scheme, Maker maker, std::string help) {
  ventilators_[scheme] = {std::move(maker), std::move(help)};
}

namespace {

std::string known(const auto& entries) {
  std::string text;
  for (const auto& [scheme, entry] : entries) text += (text.empty() ? "" : ", ") + scheme;
  return text.empty() ? "none compiled in" : text;
}
}  // namespace

Backends BackendFactory::make(const BackendRequest& request) const {
  if (request.model == nullptr) throw BackendError("backend request without a robot model");
  Backends b;
  const auto [robot_scheme, robot_arg] = splitBackendName(request.robot);
  const auto robot = robots_.find(robot_scheme);
  if (robot == robots_.end()) {
    throw BackendError("unknown robot backend '" + request.robot + "' (known: " + known(robots_) + ")");
  }
  // Every name is checked before anything is built (a robot backend may wait seconds for its first state).
  const auto [ventilator_scheme, ventilator_arg] = splitBackendName(request.ventilator);
  const auto ventilator = ventilators_.find(ventilator_scheme);
  const bool want_ventilator = !request.ventilator.empty() && request.ventilator != "none";
  if (want_ventilator && ventilator == ventilators_.end()) {
    throw BackendError("unknown ventilator backend '" + request.ventilator + "' (known: none" +
                       (ventilators_.empty() ? std::string() : ", " + known(ventilators_)) + ")");
  }
  robot->second.maker(robot_arg, request, b);
  if (!b.robot) throw BackendError("robot backend '" + request.robot + "' gave no robot");
  if (!request.camera.empty()) {
    const auto [camera_scheme, camera_arg] = splitBackendName(request.camera);
    const auto camera = cameras_.find(camera_scheme);
    if (camera == cameras_.end()) {
      throw BackendError("unknown camera backend '" + request.camera + "' (known: " + known(cameras_) + ")");
    }
    b.camera.reset();
    camera->second.maker(camera_arg, request, b);
    if (!b.camera) throw BackendError("camera backend '" + request.camera + "' gave no camera");
  }
  if (!b.camera) {
    throw BackendError("robot backend '" + request.robot + "' has no camera of its own: name one (--camera)");
  }
  if (!b.clock) b.clock = std::make_shared<WallClock>();
  if (!request.ventilator.empty()) {  // named: replaces the robot backend's own ("none": no ventilator)
    b.ventilator.reset();
    if (want_ventilator) ventilator->second.maker(ventilator_arg, request, b);
    if (want_ventilator && !b.ventilator) {
      throw BackendError("ventilator backend '" + request.ventilator + "' gave no ventilator");
    }
  }

  const robot::RobotModel& model = *request.model;
  if (b.robot->dof() != model.nq()) {
    std::ostringstream s;
    s << "robot '" << b.robot->name() << "' has " << b.robot->dof() << " joints, the URDF's chain has " << model.nq();
    throw BackendError(s.str());
  }
  if (b.robot->jointNames() != model.jointNames()) {
    std::string names;
    for (const auto& n : b.robot->jointNames()) names += (names.empty() ? "" : ", ") + n;
    throw BackendError("robot '" + b.robot->name() + "' joint names [" + names + "] do not match the URDF's");
  }
  if (!(b.robot->period() > 0.0)) throw BackendError("robot '" + b.robot->name() + "' reports no period");
  return b;
}

namespace {
std::vector<std::string> schemeLines(const auto& entries) {
  std::vector<std::string> out;
  for (const auto& [scheme, entry] : entries) out.push_back(scheme + (entry.help.empty() ? "" : " — " + entry.help));
  return out;
}
}  // namespace

std::vector<std::string> BackendFactory::robotSchemes() const { return schemeLines(robots_); }

std::vector<std::string> BackendFactory::cameraSchemes() const { return schemeLines(cameras_); }

std::vector<std::string> BackendFactory::ventilatorSchemes() const {
  std::vector<std::string> out{"none — no ventilator signal (the servo's breathing compensation stays off)"};
  for (std::string& line : schemeLines(ventilators_)) out.push_back(std::move(line));
  return out;
}

}  // namespace pivot::runtime
