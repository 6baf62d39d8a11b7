// `pivot run`: the runtime on a real (or DDS-served) arm and camera. The robot backends are DDS names
// (lbr[:NS], ros2-control[:NS]) or the simulator (sim, on the wall clock); the camera a ROS 2 image topic
// (ros2[:TOPIC]), a recording (video:FILE) or a capture device (v4l2:/dev/videoN), the last two with
// --camera-info. pivot publishes its status on rt/pivot/status at the camera rate and takes capture /
// execute / stop / clear_fault requests on rt/pivot/* (README, "pivot on the bus").
#include "cli_checks.hpp"
#include "command.hpp"
#if PIVOT_HAVE_GUI
#include "gui/http_server.hpp"
#include "gui/live_system.hpp"
#endif

#include <pivot/dds/backends.hpp>
#include <pivot/dds/camera_backend.hpp>
#include <pivot/dds/peers.hpp>
#include <pivot/dds/robot_backends.hpp>
#include <pivot/dds/ventilator_backend.hpp>
#include <pivot/robot/endoscope.hpp>
#include <pivot/runtime/runtime.hpp>
#include <pivot/servo/session_config.hpp>
#if PIVOT_HAVE_SIM
#include <pivot/sim/backend.hpp>
#endif
#if PIVOT_HAVE_VIDEO
#include <pivot/video/backend.hpp>
#endif

#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <thread>

namespace pivot::apps {
namespace {

std::atomic<bool> g_run_stop{false};
extern "C" void onRunStopSignal(int) { g_run_stop = true; }

struct RunOptions {
  std::string robot = "lbr";
  std::string camera = "ros2:/endoscope/image_raw";
  std::string camera_info;  ///< calibration of video:/v4l2: frames (ROS camera_info YAML)
  std::string urdf;
  std::string scope = "tilt";
  std::string graph_dir;
  int domain = -1;
  double wait_s = 10.0;
  double duration_s = 0.0;
  bool init_rcm = true;
  bool json = false;
  int gui_port = -1;  ///< ≥ 0: serve the browser GUI on 127.0.0.1:PORT (0 picks one)
  std::string ventilator;  ///< ventilator backend; empty: the robot backend's own (sim), else none
  bool trocar_following = false;
  bool breathing_compensation = false;
  std::string servo_file;                    ///< --servo
  std::vector<std::string> servo_overrides;  ///< --servo-set
};

void say(const std::string& line) { std::fprintf(stderr, "pivot run: %s\n", line.c_str()); }

int runRun(const RunOptions& o) {
  const robot::EndoscopeLinks scope = robot::endoscopeByName(o.scope);
  const std::string urdf = o.urdf.empty() ? robot::defaultUrdfPath() : o.urdf;
  const robot::RobotModel model = robot::loadEndoscopeRobot(urdf, scope);

  runtime::BackendRequest request;
  request.robot = o.robot;
  request.camera = o.camera;
  request.ventilator = o.ventilator;
  request.model = &model;
  request.urdf_path = urdf;
  request.scope = o.scope;
  if (o.domain >= 0) request.options["domain"] = std::to_string(o.domain);
  request.options["wait_s"] = std::to_string(o.wait_s);
  // The servo's parameters: a bad one is an error before anything waits or moves.
  servo::SessionParams session;
  session.trocar_following = o.trocar_following;
  session.breathing_compensation.enabled = o.breathing_compensation;
  servo::applySessionParamsConfig(session, o.servo_file, o.servo_overrides);
  const std::string camera_scheme = runtime::splitBackendName(o.camera).first;
  if ((camera_scheme == "video" || camera_scheme == "v4l2") && o.camera_info.empty()) {
    std::cerr << "pivot run: --camera " << o.camera << " needs --camera-info YAML (the calibration of its frames)\n";
    return 2;
  }
  if (!o.camera_info.empty()) request.options["camera_info"] = o.camera_info;
  if (runtime::splitBackendName(o.robot).first == "sim") request.options["realtime"] = "1";  // wall clock, as the camera
  say("waiting for the first joint state of " + o.robot + " and the first frame of " + o.camera + " (at most " +
      std::to_string(o.wait_s) + " s each)");
  if (session.breathing_compensation.enabled && o.ventilator.empty() && runtime::splitBackendName(o.robot).first != "sim") {
    say("--breathing-compensation without --ventilator: no ventilator signal, the compensation stays off");
  }
  int domain_id = 0;
  try {
    domain_id = dds::domainOf(request);
  } catch (const runtime::BackendError& e) {
    std::cerr << "pivot run: " << e.what() << "\n";
    return 3;
  }

  // The runtime: the GUI's live system over the same backends (--gui), else a runtime of our own.
  std::unique_ptr<runtime::Runtime> own_runtime;
  runtime::Runtime* runtime_ptr = nullptr;
#if PIVOT_HAVE_GUI
  std::unique_ptr<gui::LiveSystem> live;
  std::unique_ptr<gui::GuiServer> server;
#endif
  try {
    if (o.gui_port >= 0) {
#if PIVOT_HAVE_GUI
      gui::LiveOptions live_options;
      live_options.robot = o.robot;
      live_options.camera = o.camera;
      live_options.ventilator = o.ventilator;
      live_options.session = session;
      live_options.urdf_path = o.urdf;
      live_options.scope = o.scope;
      live_options.backend_options = request.options;
      if (!o.graph_dir.empty()) live_options.graph_dir = o.graph_dir;
      live = std::make_unique<gui::LiveSystem>(live_options);  // initialises the RCM, loads the graph
      gui::ServerOptions server_options;
      server_options.port = o.gui_port;
      server = std::make_unique<gui::GuiServer>(*live, server_options);
      live->start();
      server->start();
      runtime_ptr = &live->runtime();
      say("GUI on http://127.0.0.1:" + std::to_string(server->port()) + "/");
#else
      std::cerr << "pivot run: --gui needs the GUI (built with PIVOT_BUILD_GUI and the simulator layer)\n";
      return 2;
#endif
    } else {
      runtime::BackendFactory factory;
      dds::registerBackends(factory);
#if PIVOT_HAVE_SIM
      sim::registerBackends(factory);
#endif
#if PIVOT_HAVE_VIDEO
      video::registerBackends(factory);
#endif
      runtime::RuntimeOptions runtime_options;
      runtime_options.realtime_priority = true;
      own_runtime = std::make_unique<runtime::Runtime>(model, scope, factory.make(request), session, runtime_options);
      runtime_ptr = own_runtime.get();
    }
  } catch (const runtime::BackendError& e) {
    std::cerr << "pivot run: " << e.what() << "\n";
    return 3;
  }
  runtime::Runtime& runtime = *runtime_ptr;
  auto domain = dds::sharedDomain(domain_id);
  auto* dds_robot = dynamic_cast<dds::DdsRobot*>(runtime.backends().robot.get());
  auto* dds_camera = dynamic_cast<dds::DdsCamera*>(runtime.backends().camera.get());
  auto* dds_ventilator = dynamic_cast<dds::DdsVentilator*>(runtime.backends().ventilator.get());
  if (runtime.backends().ventilator) say("ventilator: " + runtime.backends().ventilator->name());

  if (own_runtime) {
    if (!o.graph_dir.empty() && std::filesystem::is_regular_file(std::filesystem::path(o.graph_dir) / "graph.json")) {
      const vision::HomographyEstimator estimator(runtime.session().params().homography);
      servo::ViewGraph graph = servo::ViewGraph::load(o.graph_dir, estimator);
      const int views = graph.numViews();
      if (const servo::Response r = runtime.session().replaceGraph(std::move(graph)); !r) {
        std::cerr << "pivot run: the graph in " << o.graph_dir << " was refused: " << servo::describe(r.reason) << "\n";
        return 2;
      }
      say("loaded " + std::to_string(views) + " views from " + o.graph_dir);
    }
    runtime.start();
    if (o.init_rcm) {
      if (const servo::Response r = runtime.initialiseRcm(); !r) {
        std::cerr << "pivot run: cannot initialise the RCM: " << servo::describe(r.reason) << "\n";
        return 2;
      }
      say("RCM initialised at the scope tip (lambda = 1)");
    }
  }

  auto log = [](const std::string& what, const servo::Response& r) {
    say(what + (r ? " accepted" + (r.vertex >= 0 ? std::string(" (vertex ") + std::to_string(r.vertex) + ")" : "")
                  : std::string(" refused: ") + servo::describe(r.reason)));
  };
  dds::RequestSubscriber requests(domain, {.capture = [&] { log("capture", runtime.capture()); },
                                           .execute = [&](int t) { log("execute " + std::to_string(t), runtime.execute(t)); },
                                           .stop = [&] { runtime.stop(); say("stop"); },
                                           .clear_fault = [&] {
                                             say(runtime.clearFault() ? "fault cleared" : "fault persists");
                                           }});
  dds::StatusPublisher status(domain);
  std::signal(SIGINT, onRunStopSignal);
  std::signal(SIGTERM, onRunStopSignal);
  say("running on domain " + std::to_string(domain_id) + "; status on rt/pivot/status");

  const double status_period = 1.0 / runtime.backends().camera->frameRate();
  const auto start = std::chrono::steady_clock::now();
  std::string last_state;
  runtime::Telemetry t;
  for (int k = 1; !g_run_stop; ++k) {
    runtime.telemetry(t);
    dds::ServoStatusSample s = dds::statusFromFeedback(t.session, std::chrono::duration<double>(
                                                                     std::chrono::system_clock::now().time_since_epoch())
                                                                     .count());
    s.time_s = t.time_s;
    if (t.robot_link != runtime::RobotLink::Ok && s.reason.empty()) s.reason = std::string("robot_") + runtime::toString(t.robot_link);
    if (dds_robot) {
      const dds::RobotBackendStats rs = dds_robot->stats();
      s.refused_joint_states = static_cast<std::uint32_t>(rs.states_refused);
      s.last_refusal = rs.last_refusal;
    }
    if (dds_camera) {
      const dds::CameraBackendStats cs = dds_camera->stats();
      s.refused_frames = static_cast<std::uint32_t>(cs.frames_refused);
      if (!cs.last_refusal.empty()) s.last_refusal = cs.last_refusal;
    }
    status.publish(s);
    const std::string now = s.state + " " + s.reason + " robot " + runtime::toString(t.robot_link);
    if (now != last_state) say(now);
    last_state = now;
    if (o.duration_s > 0.0 && k * status_period >= o.duration_s) break;
    std::this_thread::sleep_until(start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                              std::chrono::duration<double>(k * status_period)));
  }
#if PIVOT_HAVE_GUI
  if (server) server->stop();
#endif
  runtime.shutdown();
  if (!o.graph_dir.empty()) {
    runtime.session().graphSnapshot().save(o.graph_dir);
    say("graph saved to " + o.graph_dir);
  }
  runtime.telemetry(t);
  if (o.json) {
    nlohmann::json out{{"state", servo::toString(t.session.state)},
                       {"reason", servo::toString(t.session.reason)},
                       {"robot_link", runtime::toString(t.robot_link)},
                       {"ticks", t.ticks},
                       {"commands_sent", t.commands_sent},
                       {"commands_refused", t.commands_refused},
                       {"frames_processed", t.frames_processed},
                       {"p99_period_s", t.p99_period_s}};
    if (dds_robot) {
      const dds::RobotBackendStats rs = dds_robot->stats();
      out["robot"] = {{"states_received", rs.states_received},      {"states_refused", rs.states_refused},
                      {"last_refusal", rs.last_refusal},            {"commands_published", rs.commands_published},
                      {"commands_scaled", rs.commands_scaled},      {"commands_refused", rs.commands_refused},
                      {"last_command_refusal", rs.last_command_refusal}};
    }
    if (dds_camera) {
      const dds::CameraBackendStats cs = dds_camera->stats();
      out["camera"] = {{"frames_received", cs.frames_received}, {"frames_refused", cs.frames_refused},
                       {"last_refusal", cs.last_refusal}};
    }
    if (dds_ventilator) {
      const dds::VentilatorBackendStats vs = dds_ventilator->stats();
      out["ventilator"] = {{"cycles_received", vs.cycles_received}, {"cycles_refused", vs.cycles_refused},
                           {"last_refusal", vs.last_refusal}};
    }
    std::cout << out.dump(2) << "\n";
  }
  return 0;
}

const Command run_command{
    "run", "Run the servo on a DDS robot and camera (lbr_fri_ros2_stack / ros2_control and a ROS 2 image topic)",
    [](CLI::App& app) -> RunFunction {
      auto o = std::make_shared<RunOptions>();
      app.add_option("--robot", o->robot, "robot backend: lbr[:NS], ros2-control[:NS] or sim (the simulator on the wall clock)")
          ->capture_default_str();
      app.add_option("--camera", o->camera, "camera backend: ros2[:TOPIC], video:FILE (a recording, folder or glob) or v4l2:/dev/videoN")
          ->capture_default_str();
      app.add_option("--camera-info", o->camera_info, "calibration of the video:/v4l2: camera's frames (ROS camera_info YAML)");
      app.add_option("--urdf", o->urdf, "robot description (URDF); default: pivot's LBR Med 7 + Storz scopes");
      app.add_option("--scope", o->scope, "endoscope")->check(CLI::IsMember({"tilt", "straight"}));
      app.add_option("--graph", o->graph_dir, "view-graph folder: loaded at start if present, saved on exit");
      app.add_option("--domain", o->domain, "DDS domain id (default: ROS_DOMAIN_ID or 0)");
      app.add_option("--wait", o->wait_s, "start-up: seconds to wait for the first joint state and frame")->capture_default_str();
      app.add_option("--duration", o->duration_s, "stop after this many seconds (0: until SIGINT/SIGTERM)");
      app.add_flag("--init-rcm,!--no-init-rcm", o->init_rcm, "initialise the RCM at the scope tip at start (the paper's protocol)");
      app.add_option("--ventilator", o->ventilator,
                     "ventilator backend: ros2[:TOPIC] (pivot_msgs/VentilatorCycle, default /pivot/ventilator) or none; "
                     "default: the robot backend's own (sim), else none");
      app.add_flag("--trocar-following", o->trocar_following, kTrocarFollowingHelp);
      app.add_flag("--breathing-compensation", o->breathing_compensation, kBreathingCompensationHelp);
      addServoParamOptions(app, o->servo_file, o->servo_overrides);
      app.add_flag("--json", o->json, "print a JSON summary on exit");
      app.add_option("--gui", o->gui_port, "also serve the browser GUI on 127.0.0.1:PORT (0 picks a free port)")
          ->check(CLI::Range(0, 65535));
      return [o] { return runRun(*o); };
    }};

}  // namespace
}  // namespace pivot::apps
