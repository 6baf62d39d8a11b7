#include <pivot/dds/backends.hpp>
#include <pivot/dds/camera_backend.hpp>
#include <pivot/dds/peers.hpp>
#include <pivot/dds/robot_backends.hpp>
#include <pivot/dds/ventilator_backend.hpp>

#include <array>
#include <cstdlib>
#include <chrono>
#include <cmath>
#include <map>
#include <sstream>
#include <thread>
#include <mutex>

namespace pivot::dds {
namespace {

using runtime::BackendError;
using runtime::BackendRequest;
using runtime::Backends;

double numberOption(const BackendRequest& request, const std::string& key, double fallback) {
  const auto it = request.options.find(key);
  if (it == request.options.end() || it->second.empty()) return fallback;
  char* end = nullptr;
  const double value = std::strtod(it->second.c_str(), &end);
  if (*end != '\0' || !std::isfinite(value)) {
    throw BackendError("option " + key + "='" + it->second + "' is not a number");
  }
  return value;
}

std::shared_ptr<const runtime::Clock> clockOf(Backends& b) {
  if (!b.clock) b.clock = std::make_shared<runtime::WallClock>();
  return b.clock;
}

void waitForRobot(DdsRobot& robot, double wait_s, int domain, const std::string& topic) {
  if (robot.waitForFirstState(wait_s)) return;
  const RobotBackendStats stats = robot.stats();
  std::string why = "no joint state on " + topic + " (domain " + std::to_string(domain) + ") within " +
                    std::to_string(wait_s) + " s: is the robot driver (or pivot sim-serve) running?";
  if (stats.states_refused > 0) {
    why = std::to_string(stats.states_refused) + " joint states on " + topic + " refused, the last: " + stats.last_refusal;
  }
  throw BackendError(robot.name() + ": " + why);
}

std::string cleanNamespace(const std::string& ns) {
  std::string out = ns;
  while (!out.empty() && out.front() == '/') out.erase(out.begin());
  while (!out.empty() && out.back() == '/') out.pop_back();
  return out;
}

/// A pose from the ground-truth message's position and quaternion (x, y, z, w).
Eigen::Isometry3d poseOf(const std::array<double, 3>& p, const std::array<double, 4>& q) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
  T.linear() = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
  return T;
}

/// The simulator's world over DDS: ground truth from rt/pivot/sim/ground_truth, scene controls and
/// limit counts through rt/pivot/sim/act. Holds the child process, if any, for as long as it lives.

class DdsWorld final : public runtime::WorldPort {
 public:
  DdsWorld(std::shared_ptr<Domain> domain, std::shared_ptr<SimServeProcess> process)
      : truth_(domain), client_(domain), process_(std::move(process)) {}

  bool waitForTruth(double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (truth_.received() == 0 && std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return truth_.received() > 0;
  }

  runtime::WorldTruth truth() override {
    GroundTruthSample s;
    runtime::WorldTruth t;
    if (!truth_.latest(s)) return t;
    t.time_s = s.time_s;
    t.q = Eigen::Map<const Eigen::VectorXd>(s.q.data(), static_cast<Eigen::Index>(s.q.size()));
    t.T_world_camera = poseOf(s.camera_position, s.camera_orientation);
    t.T_world_phantom = poseOf(s.phantom_position, s.phantom_orientation);
    t.T_world_tissue = poseOf(s.tissue_position, s.tissue_orientation);
    t.p_trocar_world = Eigen::Vector3d(s.trocar_position[0], s.trocar_position[1], s.trocar_position[2]);
    t.rcm_deviation_m = s.rcm_deviation_m;
    t.insertion_m = s.insertion_m;
    t.wall_force_n = s.wall_force_n;
    return t;
  }
  cv::Mat overviewImage() override { return {}; }
  std::vector<runtime::WorldControl> controls() const override {
    return {{"instrument:0", {"insert", "retract", "move", "hold", "path"}},
            {"instrument:1", {"insert", "retract", "move", "hold", "path"}},
            {"phantom", {"cw", "ccw", "tilt", "reset", "move_to"}}};
  }
  std::string act(const std::string& target, const std::string& action) override {
    try {
      return client_.act(target, action).error;
    } catch (const DdsError& e) {
      return e.what();
    }
  }
  runtime::LimitViolationCounts limitViolations() override {
    const SimActResult r = client_.act("sim", "limits");
    return {r.limit_position, r.limit_velocity, r.limit_rejected};
  }
  void resetLimitViolations() override { client_.act("sim", "reset_limits"); }

 private:
  GroundTruthSubscriber truth_;
  mutable SimActClient client_;
  std::shared_ptr<SimServeProcess> process_;
};

}  // namespace

std::shared_ptr<Domain> sharedDomain(int domain_id) {
  static std::mutex mutex;
  static std::map<int, std::weak_ptr<Domain>> domains;
  std::lock_guard lock(mutex);
  if (auto existing = domains[domain_id].lock()) return existing;
  auto domain = std::make_shared<Domain>(domain_id);
  domains[domain_id] = domain;
  return domain;
}

int domainOf(const BackendRequest& request) {
  const auto it = request.options.find("domain");
  try {
    if (it == request.options.end() || it->second.empty()) return domainIdFromEnvironment();
    std::size_t used = 0;
    const int id = std::stoi(it->second, &used);
    if (used != it->second.size() || id < 0 || id > 232) throw std::invalid_argument("range");
    return id;
  } catch (const DdsError& e) {
    throw BackendError(e.what());
  } catch (const std::exception&) {
    throw BackendError("option domain='" + it->second + "' is not a DDS domain id 0…232");
  }
}

void registerBackends(runtime::BackendFactory& factory) {
  factory.addRobot(
      "lbr",
      [](const std::string& argument, const BackendRequest& request, Backends& b) {
        if (request.model == nullptr) throw BackendError("lbr: no robot model");
        const int domain_id = domainOf(request);
        RobotBackendOptions options;
        options.ns = cleanNamespace(argument.empty() ? "lbr" : argument);
        std::unique_ptr<DdsRobot> robot;
        try {
          robot = makeLbrRobot(sharedDomain(domain_id), *request.model, clockOf(b), options);
        } catch (const std::exception& e) {
          throw BackendError(std::string("lbr: ") + e.what());
        }
        waitForRobot(*robot, numberOption(request, "wait_s", 10.0), domain_id, "/" + options.ns + "/state");
        b.robot = std::move(robot);
      },
      "KUKA LBR through lbr_fri_ros2_stack: rt/NS/state in, rt/NS/command/joint_position out (NS default lbr)");
  factory.addRobot(
      "ros2-control",
      [](const std::string& argument, const BackendRequest& request, Backends& b) {
        if (request.model == nullptr) throw BackendError("ros2-control: no robot model");
        const int domain_id = domainOf(request);
        RobotBackendOptions options;
        options.ns = cleanNamespace(argument);
        options.default_period_s = numberOption(request, "period", 0.01);
        std::unique_ptr<DdsRobot> robot;
        try {
          robot = makeRos2ControlRobot(sharedDomain(domain_id), *request.model, clockOf(b), options);
        } catch (const std::exception& e) {
          throw BackendError(std::string("ros2-control: ") + e.what());
        }
        waitForRobot(*robot, numberOption(request, "wait_s", 10.0), domain_id,
                     (options.ns.empty() ? "" : "/" + options.ns) + "/joint_states");
        b.robot = std::move(robot);
      },
      "ros2_control: rt/NS/joint_states in, rt/NS/forward_position_controller/commands out (NS default none)");
  factory.addCamera(
      "ros2",
      [](const std::string& argument, const BackendRequest& request, Backends& b) {
        const int domain_id = domainOf(request);
        const std::string topic = argument.empty() ? "/endoscope/image_raw" : argument;
        auto camera = makeRos2Camera(sharedDomain(domain_id), topic, clockOf(b));
        const double wait_s = numberOption(request, "wait_s", 10.0);
        if (!camera->waitForFirstFrame(wait_s)) {
          const CameraBackendStats stats = camera->stats();
          std::string why = "no image on " + topic + " with its camera_info on " + cameraInfoTopicFor(topic) +
                            " (domain " + std::to_string(domain_id) + ") within " + std::to_string(wait_s) + " s";
          if (stats.frames_refused > 0 || stats.camera_infos_refused > 0) why += "; refused: " + stats.last_refusal;
          if (stats.frames_before_info > 0) why += "; images came but no camera_info";
          throw BackendError("ros2:" + topic + ": " + why);
        }
        b.camera = std::move(camera);
      },
      "ROS 2 image topic (rgb8, bgr8, mono8) with camera_info next to it (default /endoscope/image_raw)");
  factory.addVentilator(
      "ros2",
      [](const std::string& argument, const BackendRequest& request, Backends& b) {
        const std::string topic = argument.empty() ? kVentilatorTopic : argument;
        try {
          b.ventilator = makeRos2Ventilator(sharedDomain(domainOf(request)), topic, clockOf(b));
        } catch (const DdsError& e) {
          throw BackendError("ros2 ventilator " + topic + ": " + e.what());
        }
      },
      std::string("pivot_msgs/VentilatorCycle, one per breath (default ") + kVentilatorTopic +
          "); does not wait: without cycles the breathing compensation stays off");
}

Backends makeSimServeBackends(const BackendRequest& request, SimServeOptions options, double wait_s) {
  if (request.model == nullptr) throw BackendError("sim-serve: no robot model");
  if (!request.urdf_path.empty()) options.extra_arguments.insert(options.extra_arguments.end(), {"--urdf", request.urdf_path});
  if (!request.scope.empty()) options.extra_arguments.insert(options.extra_arguments.end(), {"--scope", request.scope});
  if (const auto seed = request.options.find("seed"); seed != request.options.end()) {
    options.extra_arguments.insert(options.extra_arguments.end(), {"--seed", seed->second});
  }
  // The world's conditions, as the in-process sim backend reads them (a name or file, ';'-separated overrides).
  if (const auto c = request.options.find("conditions"); c != request.options.end()) {
    options.extra_arguments.insert(options.extra_arguments.end(), {"--conditions", c->second});
  }
  if (const auto c = request.options.find("condition_overrides"); c != request.options.end()) {
    std::istringstream in(c->second);
    for (std::string assignment; std::getline(in, assignment, ';');) {
      if (!assignment.empty()) options.extra_arguments.insert(options.extra_arguments.end(), {"--set", assignment});
    }
  }
  auto process = std::make_shared<SimServeProcess>(options);
  const auto domain = sharedDomain(options.domain);
  Backends b;
  auto world = std::make_shared<DdsWorld>(domain, process);
  RobotBackendOptions robot_options;
  robot_options.ns = cleanNamespace(options.robot_ns);
  auto robot = makeLbrRobot(domain, *request.model, clockOf(b), robot_options);
  auto camera = makeRos2Camera(domain, options.camera_topic, clockOf(b));
  auto ventilator = makeRos2Ventilator(domain, kVentilatorTopic, clockOf(b));  // the simulator's, once per breath
  if (!robot->waitForFirstState(wait_s) || !process->running()) {
    throw BackendError("pivot sim-serve (pid " + std::to_string(process->pid()) + ") sent no LBRState within " +
                       std::to_string(wait_s) + " s" + (process->running() ? "" : ": it exited"));
  }
  if (!camera->waitForFirstFrame(wait_s)) throw BackendError("pivot sim-serve sent no image within the wait");
  if (!world->waitForTruth(wait_s)) throw BackendError("pivot sim-serve sent no ground truth within the wait");
  b.robot = std::move(robot);
  b.camera = std::move(camera);
  b.world = std::move(world);
  b.ventilator = std::move(ventilator);
  return b;
}

}  // namespace pivot::dds
