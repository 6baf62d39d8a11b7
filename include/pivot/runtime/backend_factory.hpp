#pragma once
/// @file
/// Backends built from a name: "sim", "lbr[:NS]", "ros2-control[:NS]", "ros2:TOPIC", "video:FILE",
/// "v4l2:DEV". A name is SCHEME or SCHEME:ARGUMENT. Each backend library registers its schemes
/// (e.g. sim::registerBackends(factory)); programs use runtime::defaultFactory() (apps), which holds
/// every backend compiled in.
///
/// Usage:
///   runtime::BackendFactory factory;  sim::registerBackends(factory);
///   runtime::BackendRequest request{.robot = "sim", .camera = "", .model = &model};
///   runtime::Backends b = factory.make(request);   // throws BackendError with the reason

#include <pivot/robot/robot_model.hpp>
#include <pivot/runtime/ports.hpp>

#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace pivot::runtime {

/// A backend cannot be built (unknown scheme, bad argument, no robot answering, DOF mismatch, …).
class BackendError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The ports a program runs on. world is null on real hardware; clock is a WallClock unless the robot
/// backend brings its own (a simulator on simulated time).
struct Backends {
  std::shared_ptr<RobotPort> robot;
  std::shared_ptr<CameraPort> camera;
  std::shared_ptr<Clock> clock;
  std::shared_ptr<WorldPort> world;
  std::shared_ptr<VentilatorPort> ventilator;  ///< optional: a ventilator's sync signal (a simulator's)
};

/// What to build, and what the backends may need to know.
struct BackendRequest {
  std::string robot = "sim";   ///< robot backend name
  std::string camera;          ///< camera backend name; empty: the robot backend's own (sim), else an error
  /// Ventilator backend name (optional port); empty: the robot backend's own (sim) or none; "none": none.
  std::string ventilator;
  const robot::RobotModel* model = nullptr;  ///< the controller's robot (DOF, names, limits); required
  std::string urdf_path;       ///< the URDF the model came from (a simulator builds its world from it)
  std::string scope = "tilt";  ///< endoscope variant
  /// Backend options as KEY → VALUE text (e.g. "seed", "conditions", "realtime", "domain"); a backend
  /// ignores keys it does not know.
  std::map<std::string, std::string> options;
};

/// Splits "SCHEME:ARG" → {SCHEME, ARG} (ARG empty without a colon).
std::pair<std::string, std::string> splitBackendName(const std::string& name);

class BackendFactory {
 public:
  /// Fills backends.robot from the argument of the name (after "SCHEME:"); may also fill camera, clock
  /// and world (a simulator provides all four). Throws BackendError.
  using Maker = std::function<void(const std::string& argument, const BackendRequest&, Backends&)>;

  void addRobot(const std::string& scheme, Maker maker, std::string help = {});
  void addCamera(const std::string& scheme, Maker maker, std::string help = {});
  /// Fills backends.ventilator (request.ventilator names it; "none" is built in and leaves it null).
  void addVentilator(const std::string& scheme, Maker maker, std::string help = {});

  /// Builds the robot (and its own camera/clock/world/ventilator), then the camera if request.camera is set,
  /// then the ventilator if request.ventilator is set;
  /// checks DOF and joint names against request.model; a missing clock becomes a WallClock.
  /// @throws BackendError naming the backend and the reason.
  Backends make(const BackendRequest& request) const;

  /// "scheme — help" lines, for --help.
  std::vector<std::string> robotSchemes() const;
  std::vector<std::string> cameraSchemes() const;
  std::vector<std::string> ventilatorSchemes() const;

 private:
  struct Entry {
    Maker maker;
    std::string help;
  };
  std::map<std::string, Entry> robots_, cameras_, ventilators_;
};

}  // namespace pivot::runtime
