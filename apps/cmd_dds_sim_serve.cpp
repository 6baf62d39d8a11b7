// `pivot sim serve`: the simulator as a DDS robot. It publishes LBRState at the FRI period on
// rt/NS/state, obeys LBRJointPositionCommand on rt/NS/command/joint_position (what lbr_fri_ros2_stack
// offers), publishes the endoscope images and camera_info at the camera rate and its ground truth on
// rt/pivot/sim/ground_truth (every period) and the ventilator's cycles on rt/pivot/ventilator (once per breath);
// scene controls arrive on rt/pivot/sim/act. It runs in wall-clock time, paced at the FRI period.
//
// Rendering a frame takes longer than an FRI period, so it never runs in the state loop: at each
// camera tick the loop snapshots the world's state (joint positions, phantom and instrument poses) and a
// render thread draws that snapshot in a second Simulation of the same world (same URDF, scene and
// seeds) whose arm is set to the snapshot's joints. The image's stamp is its capture time; its delay
// (the render time) is the camera pipeline's latency, as on real hardware.
#include "command.hpp"

#include <pivot/dds/peers.hpp>
#include <pivot/dds/ventilator_backend.hpp>
#include <pivot/sim/backend.hpp>
#include <pivot/sim/conditions.hpp>
#include <pivot/sim/simulation.hpp>

#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <cmath>
#include <csignal>
#include <pthread.h>
#include <sched.h>
#include <cstdio>
#include <iostream>
#include <memory>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <thread>

namespace pivot::apps {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void onStopSignal(int) { g_stop = true; }

struct SimServeOptions {
  std::string robot_ns = "lbr";
  std::string camera_topic = "/endoscope/image_raw";
  std::string scope = "tilt";
  std::string urdf;
  double insertion_m = 0.07;
  int size_px = 480;
  std::uint64_t seed = 1;
  double duration_s = 0.0;
  int domain = -1;
  bool json = false;
  std::string conditions = "realistic";   ///< the simulated world (ideal, realistic, harsh or a YAML file)
  std::vector<std::string> overrides;     ///< "section.field=value" condition overrides
};

double systemSeconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

/// @p T as the ground-truth message's position and quaternion (x, y, z, w).
void setPose(const Eigen::Isometry3d& T, std::array<double, 3>& p, std::array<double, 4>& q) {
  const Eigen::Quaterniond r(T.linear());
  for (int i = 0; i < 3; ++i) p[i] = T.translation()[i];
  q = {r.x(), r.y(), r.z(), r.w()};
}

dds::GroundTruthSample toSample(const sim::GroundTruth& truth, double stamp_s) {
  dds::GroundTruthSample s;
  s.stamp_s = stamp_s;
  s.time_s = truth.time_s;
  s.q.assign(truth.q.data(), truth.q.data() + truth.q.size());
  setPose(truth.T_world_camera, s.camera_position, s.camera_orientation);
  setPose(truth.T_world_phantom, s.phantom_position, s.phantom_orientation);
  setPose(truth.T_world_tissue, s.tissue_position, s.tissue_orientation);
  for (int i = 0; i < 3; ++i) s.trocar_position[i] = truth.p_trocar_world[i];
  s.rcm_deviation_m = truth.rcm_deviation_m;
  s.insertion_m = truth.insertion_m;
  s.wall_force_n = truth.wall_force_n;
  return s;
}

/// What a frame shows: the world at its capture time.
struct WorldSnapshot {
  Eigen::VectorXd q;
  sim::PhantomPose phantom;
  std::array<sim::InstrumentPose, 2> instruments;
  double stamp_s = 0.0;
  double time_s = 0.0;  ///< simulated capture time (breathing: the organs move with the patient's clock)
};

/// Renders snapshots in a Simulation of its own and publishes them (image + camera_info).
class FrameRenderer {
 public:
  FrameRenderer(const sim::Options& options, dds::ImagePublisher& images)
      : renderer_(rendererOptions(options)),
        images_(images),
        camera_(sim::toVisionCameraModel(renderer_.endoscopeCameraModel())),
        thread_([this] { loop(); }) {}
  ~FrameRenderer() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    thread_.join();
  }
  /// Hands over the newest snapshot; an older one not yet drawn is dropped (counted).
  void submit(WorldSnapshot snapshot) {
    {
      std::lock_guard lock(mutex_);
      if (pending_) ++dropped_;
      pending_ = std::move(snapshot);
    }
    wake_.notify_one();
  }
  std::uint64_t published() const { return published_; }
  std::uint64_t withheld() const { return withheld_; }
  /// Camera off (true): frames are still drawn but not published, as when the video signal is lost.
  void pause(bool paused) { paused_ = paused; }
  std::uint64_t dropped() const { return dropped_; }
  double maxRenderSeconds() const { return max_render_s_; }

 private:
  static sim::Options rendererOptions(sim::Options options) {
    options.joint_time_constant_s = 0.0;  // the arm is exactly where it is set
    return options;
  }
  void loop() {
    (void)renderer_.renderEndoscope();  // make the GL context and upload the scene before the first frame
    for (;;) {
      WorldSnapshot snapshot;
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [this] { return stop_ || pending_.has_value(); });
        if (stop_) return;
        snapshot = std::move(*pending_);
        pending_.reset();
      }
      const auto start = std::chrono::steady_clock::now();
      // The renderer's world at the capture time (breathing), its arm put where the snapshot's is: a
      // placement, not a command (a CommandGuard would refuse the jump between two frames).
      renderer_.advanceTo(snapshot.time_s);
      renderer_.placeArm(snapshot.q);
      renderer_.setPhantomPose(snapshot.phantom);
      for (int k = 0; k < 2; ++k) renderer_.setInstrumentPose(k, snapshot.instruments[static_cast<std::size_t>(k)]);
      const cv::Mat image = renderer_.renderEndoscope();
      if (paused_) {  // the camera cable pulled (scene control camera off): nothing on the topic
        ++withheld_;
        continue;
      }
      images_.publishCameraInfo(camera_, snapshot.stamp_s);
      images_.publish(image, "bgr8", snapshot.stamp_s);
      ++published_;
      max_render_s_ = std::max(max_render_s_.load(),
                               std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    }
  }

  sim::Simulation renderer_;
  dds::ImagePublisher& images_;
  vision::CameraModel camera_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::optional<WorldSnapshot> pending_;
  bool stop_ = false;
  std::atomic<std::uint64_t> published_{0}, dropped_{0}, withheld_{0};
  std::atomic<bool> paused_{false};
  std::atomic<double> max_render_s_{0.0};
  std::thread thread_;
};

int runSimServe(const SimServeOptions& o) {
  sim::Options options;
  options.scope = o.scope;
  options.urdf_path = o.urdf;
  options.noise_seed = o.seed;
  options.endoscope_size_px = o.size_px;
  try {
    options.conditions = sim::loadConditions(o.conditions);
    options.conditions.seed = o.seed;  // the conditions' draws follow the run's seed (as in the sim backend)
    for (const std::string& assignment : o.overrides) sim::applyConditionOverride(options.conditions, assignment);
  } catch (const sim::ConditionsError& e) {
    std::cerr << "pivot sim serve: " << e.what() << "\n";
    return 1;
  }
  sim::Simulation simulation(options);
  const double period = options.command_period_s;  // the FRI period (5 ms)
  // Start with the scope inserted through the trocar, settled.
  const Eigen::VectorXd q_start = simulation.configurationAboutTrocar(o.insertion_m);
  try {
    simulation.placeArm(q_start);  // set-up, not a command: a real CommandGuard would refuse the jump
  } catch (const std::invalid_argument& e) {
    std::cerr << "pivot sim serve: the start configuration is refused: " << e.what() << "\n";
    return 2;
  }
  simulation.step(3.0);

  auto domain = std::make_shared<dds::Domain>(o.domain >= 0 ? o.domain : dds::domainIdFromEnvironment());
  dds::LbrArmPeer arm(domain, o.robot_ns);
  dds::ImagePublisher images(domain, o.camera_topic);
  dds::GroundTruthPublisher ground_truth(domain);
  dds::VentilatorPublisher ventilator(domain, dds::kVentilatorTopic);  // the patient's ventilator, once per breath
  dds::SimActServer scene_controls(domain);
  FrameRenderer renderer(simulation.options(), images);
  // Scene controls over DDS (WorldPort::act): the simulator's own forms, and the limit counts.
  const auto act = [&simulation, &renderer](const std::string& target, const std::string& action) {
    dds::SimActResult result;
    if (target == "sim" && action == "reset_limits") {
      simulation.resetLimitViolations();
    } else if (target == "camera" && (action == "off" || action == "on")) {
      renderer.pause(action == "off");
    } else if (!(target == "sim" && action == "limits")) {
      result.error = sim::actOn(simulation, target, action);
    }
    const sim::LimitViolations v = simulation.limitViolations();
    result.limit_position = v.position;
    result.limit_velocity = v.velocity;
    result.limit_rejected = v.rejected;
    return result;
  };

  // The state loop is the arm's controller: real-time priority when the system allows it.
  sched_param param{};
  param.sched_priority = sched_get_priority_min(SCHED_FIFO) + 10;
  const bool realtime = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0;
  std::signal(SIGINT, onStopSignal);
  std::signal(SIGTERM, onStopSignal);
  std::fprintf(stderr, "pivot sim serve: domain %d, robot rt/%s/state, camera rt%s, period %.1f ms\n", domain->id(),
               o.robot_ns.c_str(), o.camera_topic.c_str(), period * 1e3);

  // Robot-controller time of the simulation: the wall time at start plus the simulated time since.
  const double sim_origin = simulation.time();
  const double stamp_origin = systemSeconds();
  auto stamp = [&](double sim_time) { return stamp_origin + (sim_time - sim_origin); };

  std::uint64_t states = 0, commands = 0, refused = 0, late = 0, cycles = 0;
  std::uint64_t last_cycle = 0;  // the ventilator's (sequence 0: none yet)
  double max_lateness_s = 0.0;
  Eigen::VectorXd q_commanded = simulation.robot().readJointState().position;
  const double frame_period = 1.0 / options.camera_rate_hz;
  std::int64_t last_frame_tick = -1;
  auto wall_start = std::chrono::steady_clock::now();
  std::int64_t k0 = 0;  // the schedule restarts after a slip (no burst of catch-up states)
  std::uint64_t slips = 0;
  for (std::int64_t k = 1; !g_stop; ++k) {
    std::array<double, 7> command{};
    if (arm.takeCommand(command)) {
      Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(command.data(), 7);
      if (simulation.robot().commandJointPositions(q)) {
        q_commanded = q;
        ++commands;
      } else {
        ++refused;
      }
    }
    scene_controls.poll(act);
    simulation.step(period);
    const servo::JointState joint = simulation.robot().readJointState();
    dds::LbrStateSample state;
    state.sample_time_s = period;
    state.stamp_s = stamp(simulation.time());
    for (int j = 0; j < 7; ++j) {
      state.measured_joint_position[j] = joint.position[j];
      state.commanded_joint_position[j] = q_commanded[j];
      state.ipo_joint_position[j] = q_commanded[j];
      // What the arm's torque sensors attribute to external forces (the trocar's wall force, noisy).
      if (joint.external_torque.size() == 7) state.external_torque[j] = joint.external_torque[j];
    }
    arm.publishState(state);
    ++states;

    const sim::GroundTruth truth = simulation.groundTruth();
    ground_truth.publish(toSample(truth, state.stamp_s));
    // Each new cycle as a bridge to a ventilator's trigger output would send it: when its onset is reported
    // (sim::ventilatorSyncAt: after the onset, with the conditions' timing error), with the delay since.
    if (const servo::VentilatorSync v =
            sim::ventilatorSyncAt(options.conditions.patient, options.conditions.seed, simulation.time());
        v.valid && v.sequence != last_cycle) {
      last_cycle = v.sequence;
      ventilator.publish({stamp(v.cycle_start_s), static_cast<std::uint32_t>(v.sequence), v.period_s,
                          std::max(0.0, simulation.time() - v.cycle_start_s)});
      ++cycles;
    }
    const auto tick = static_cast<std::int64_t>(std::floor((simulation.time() - sim_origin) / frame_period));
    if (tick != last_frame_tick) {
      last_frame_tick = tick;
      renderer.submit({truth.q, truth.phantom, truth.instruments, state.stamp_s, truth.time_s});
    }
    if (o.duration_s > 0.0 && k * period >= o.duration_s) break;
    const auto due = wall_start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                      std::chrono::duration<double>(static_cast<double>(k - k0) * period));
    const auto now = std::chrono::steady_clock::now();
    if (now > due) {
      ++late;
      const double lateness = std::chrono::duration<double>(now - due).count();
      max_lateness_s = std::max(max_lateness_s, lateness);
      if (lateness > 2.0 * period) {
        wall_start = now;
        k0 = k;
        ++slips;
      }
    } else {
      std::this_thread::sleep_until(due);
    }
  }
  nlohmann::json summary{{"states_published", states},   {"commands_applied", commands},
                         {"commands_refused", refused},  {"frames_published", renderer.published()},
                         {"frames_dropped", renderer.dropped()},
                         {"frames_withheld", renderer.withheld()}, {"max_render_s", renderer.maxRenderSeconds()},
                         {"late_periods", late},         {"max_lateness_s", max_lateness_s},
                         {"schedule_slips", slips}, {"realtime_priority", realtime},
                         {"ventilator_cycles_published", cycles},
                         {"simulated_time_s", simulation.time() - sim_origin}};
  if (o.json) {
    std::cout << summary.dump(2) << "\n";
  } else {
    std::fprintf(stderr, "pivot sim serve: %s\n", summary.dump().c_str());
  }
  return 0;
}

const Command sim_serve_command{
    "sim-serve", "Serve the simulator as a DDS robot (lbr_fri_ros2_stack topics) and camera (ROS 2 image topics)",
    [](CLI::App& app) -> RunFunction {
      auto o = std::make_shared<SimServeOptions>();
      app.add_option("--robot-ns", o->robot_ns, "ROS namespace of the arm's topics (rt/NS/state, rt/NS/command/joint_position)");
      app.add_option("--camera-topic", o->camera_topic, "ROS image topic; camera_info on its sibling topic");
      app.add_option("--scope", o->scope, "endoscope")->check(CLI::IsMember({"tilt", "straight"}));
      app.add_option("--urdf", o->urdf, "robot description (URDF); default: pivot's LBR Med 7 + Storz scopes");
      app.add_option("--insert", o->insertion_m, "start insertion beyond the trocar (m)");
      app.add_option("--size", o->size_px, "raw endoscope frame size (px, square)");
      app.add_option("--seed", o->seed, "sensor-noise seed");
      app.add_option("--duration", o->duration_s, "stop after this many seconds (0: until SIGINT/SIGTERM)");
      app.add_option("--domain", o->domain, "DDS domain id (default: ROS_DOMAIN_ID or 0)");
      app.add_option("--conditions", o->conditions, "the simulated world: ideal, realistic (default), harsh, or a conditions YAML file")
          ->capture_default_str();
      app.add_option("--set", o->overrides, "override one condition, e.g. --set patient.breathing_rate_per_min=15 (repeatable)");
      app.add_flag("--json", o->json, "print the summary (states, commands, frames, late periods) as JSON on exit");
      return [o] { return runSimServe(*o); };
    }};

}  // namespace
}  // namespace pivot::apps
