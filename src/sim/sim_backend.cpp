// The simulator behind the runtime's ports (include/pivot/sim/backend.hpp).
#include <pivot/sim/backend.hpp>

#include <pivot/robot/endoscope.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <condition_variable>
#include <deque>
#include <functional>
#include <future>
#include <mutex>
#include <numbers>
#include <sstream>
#include <thread>

namespace pivot::sim {
namespace {

using runtime::JointVector;
using SteadyClock = std::chrono::steady_clock;
double seconds(SteadyClock::duration d) { return std::chrono::duration<double>(d).count(); }

runtime::JointLimits limitsOf(const robot::RobotModel& model) {
  runtime::JointLimits l;
  l.position_lower = model.positionLower();
  l.position_upper = model.positionUpper();
  l.velocity = model.velocityLimit();
  return l;
}

}  // namespace

// ---- scene controls, shared by both modes (run where the simulation may be touched) -----------------
std::vector<runtime::WorldControl> sceneControls() {
  return {{"instrument:0", {"insert", "retract", "move", "hold", "path"}},
          {"instrument:1", {"insert", "retract", "move", "hold", "path"}},
          {"phantom", {"cw", "ccw", "tilt", "reset", "move_to"}}};
}

namespace {

// "move_to ROT TILT DURATION" (phantom) and "path DT YAW PITCH INSERTION [DT YAW PITCH INSERTION …]"
// (instrument; DT seconds from now): the scripted forms a scenario uses.
std::vector<double> numbersAfter(const std::string& action, const std::string& verb) {
  std::vector<double> values;
  std::istringstream in(action.substr(verb.size()));
  std::string token;
  while (in >> token) {
    std::size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(token, &used);
    } catch (const std::exception&) {
      return {};
    }
    if (used != token.size() || !std::isfinite(v)) return {};
    values.push_back(v);
  }
  return values;
}

}  // namespace

std::string actOn(Simulation& sim, const std::string& target, const std::string& action) {
  if (target == "phantom" && action.rfind("move_to ", 0) == 0) {
    const std::vector<double> v = numbersAfter(action, "move_to ");
    if (v.size() != 3 || v[2] < 0 || std::abs(v[0]) > std::numbers::pi || std::abs(v[1]) > 0.5 * std::numbers::pi) {
      return "phantom move_to takes ROTATION_RAD TILT_RAD DURATION_S (|rotation| <= pi, |tilt| <= pi/2, duration >= 0)";
    }
    sim.movePhantomTo({v[0], v[1]}, v[2]);
    return {};
  }
  if ((target == "instrument:0" || target == "instrument:1") && action.rfind("path ", 0) == 0) {
    const std::vector<double> v = numbersAfter(action, "path ");
    if (v.empty() || v.size() % 4 != 0) return "instrument path takes groups of DT YAW_RAD PITCH_RAD INSERTION_M";
    std::vector<InstrumentWaypoint> path;
    const double t = sim.time();
    for (std::size_t k = 0; k < v.size(); k += 4) {
      if (v[k] < 0 || (!path.empty() && t + v[k] < path.back().time_s)) return "instrument path times must not decrease";
      path.push_back({t + v[k], {v[k + 1], v[k + 2], v[k + 3]}});
    }
    sim.setInstrumentPath(target == "instrument:0" ? 0 : 1, std::move(path));
    return {};
  }
  if (target == "phantom") {
    if (action != "cw" && action != "ccw" && action != "tilt" && action != "reset") {
      return "phantom actions: cw, ccw, tilt, reset";
    }
    constexpr double kTurn_rad = 15.0 * std::numbers::pi / 180.0;
    constexpr double kMaxTurn_rad = 60.0 * std::numbers::pi / 180.0;
    constexpr double kTilt_rad = 10.0 * std::numbers::pi / 180.0;
    PhantomPose pose = sim.phantomPose();
    if (action == "cw") pose.rotation_rad = std::max(pose.rotation_rad - kTurn_rad, -kMaxTurn_rad);  // seen from above
    if (action == "ccw") pose.rotation_rad = std::min(pose.rotation_rad + kTurn_rad, kMaxTurn_rad);
    if (action == "tilt") pose.tilt_rad = std::abs(pose.tilt_rad) > 1e-6 ? 0.0 : kTilt_rad;
    if (action == "reset") pose = {};
    sim.movePhantomTo(pose, 2.0);
    return {};
  }
  int index = -1;
  if (target == "instrument:0") index = 0;
  if (target == "instrument:1") index = 1;
  if (index < 0) return "unknown scene target '" + target + "' (instrument:0, instrument:1, phantom)";
  if (action != "insert" && action != "retract" && action != "move" && action != "hold") {
    return "instrument actions: insert, retract, move, hold";
  }
  // Depths and sweep as in pivot scenario's tool motion: the tips reach the organs at about 0.15 m.
  constexpr double kStep_m = 0.05, kMaxInsertion_m = 0.15, kSweep_rad = 0.10;
  const double t = sim.time();
  const InstrumentPose now = sim.instrumentPose(index);
  std::vector<InstrumentWaypoint> path{{t, now}};
  InstrumentPose goal = now;
  if (action == "insert") {
    goal.insertion_m = std::min(std::max(now.insertion_m, 0.0) + kStep_m, kMaxInsertion_m);
    path.push_back({t + 1.0, goal});
  } else if (action == "retract") {
    goal.insertion_m = 0.0;
    path.push_back({t + 1.0, goal});
  } else if (action == "move") {
    InstrumentPose left = now, right = now;
    left.yaw_rad += kSweep_rad;
    right.yaw_rad -= kSweep_rad;
    right.pitch_rad += 0.5 * kSweep_rad;
    path.push_back({t + 1.0, left});
    path.push_back({t + 3.0, right});
    path.push_back({t + 4.0, now});
  } else {  // hold
    sim.setInstrumentPose(index, now);
    return {};
  }
  sim.setInstrumentPath(index, std::move(path));
  return {};
}

runtime::WorldTruth truthOf(const Simulation& sim) {
  const GroundTruth g = sim.groundTruth();
  runtime::WorldTruth t;
  t.time_s = g.time_s;
  t.q = g.q;
  t.T_world_camera = g.T_world_camera;
  t.T_world_phantom = g.T_world_phantom;
  t.T_world_tissue = g.T_world_tissue;
  t.p_trocar_world = g.p_trocar_world;
  t.rcm_deviation_m = g.rcm_deviation_m;
  t.insertion_m = g.insertion_m;
  t.wall_force_n = g.wall_force_n;  // conditions: compliant abdominal wall (0 in the ideal world)
  return t;
}

namespace {

runtime::LimitViolationCounts countsOf(const LimitViolations& v) { return {v.position, v.velocity, v.rejected}; }

// ======================================= simulated time ================================================
struct SimulatedWorld {
  explicit SimulatedWorld(const Options& o)
      : sim(o), model(robot::loadEndoscopeRobot(sim.options().urdf_path, robot::endoscopeByName(o.scope))),
        limits(limitsOf(model)), camera(toVisionCameraModel(sim.endoscopeCameraModel())) {}
  Simulation sim;
  robot::RobotModel model;
  runtime::JointLimits limits;
  vision::CameraModel camera;
};

class SimulatedRobot final : public runtime::RobotPort {
 public:
  explicit SimulatedRobot(std::shared_ptr<SimulatedWorld> w) : w_(std::move(w)) {}
  std::string name() const override { return "sim"; }
  int dof() const override { return w_->model.nq(); }
  const std::vector<std::string>& jointNames() const override { return w_->model.jointNames(); }
  const runtime::JointLimits& limits() const override { return w_->limits; }
  double period() const override { return w_->sim.options().command_period_s; }
  bool latestJointState(runtime::JointState& state) override {
    state = w_->sim.robot().readJointState();
    state.sequence = static_cast<std::uint64_t>(std::llround(w_->sim.time() * w_->sim.options().physics_rate_hz));
    return state.valid;
  }
  bool commandJointPositions(const JointVector& q) override { return w_->sim.robot().commandJointPositions(q); }

 private:
  std::shared_ptr<SimulatedWorld> w_;
};

class SimulatedCamera final : public runtime::CameraPort {
 public:
  explicit SimulatedCamera(std::shared_ptr<SimulatedWorld> w) : w_(std::move(w)) {}
  std::string name() const override { return w_->sim.endoscopeCamera().name(); }
  bool latestFrame(runtime::Frame& frame) override { return w_->sim.endoscopeCamera().latestFrame(frame); }
  // The world advances while the camera's threads render; the runtime's vision worker waits for the pixels.
  bool latestFrameDeferred(runtime::Frame& frame) override {
    w_->sim.requestEndoscopeFrame(frame);
    return true;  // as latestFrame: a frame (sequence 0, no pixels, before the first capture)
  }
  bool completeFrame(runtime::Frame& frame) override {
    if (!frame.image.empty()) return true;
    try {
      return w_->sim.waitEndoscopeFrame(frame) && !frame.image.empty();
    } catch (const std::exception&) {
      // On the vision worker: the frame is lost (the session holds, then aborts), and the world's own
      // thread gets the same failure from its next requestEndoscopeFrame.
      return false;
    }
  }
  vision::CameraModel cameraModel() const override { return w_->camera; }
  double frameRate() const override { return w_->sim.options().camera_rate_hz; }

 private:
  std::shared_ptr<SimulatedWorld> w_;
};

class SimulatedClock final : public runtime::Clock {
 public:
  explicit SimulatedClock(std::shared_ptr<SimulatedWorld> w) : w_(std::move(w)) {}
  double now() const override { return w_->sim.time(); }
  void sleepUntil(double time_s) override { w_->sim.advanceTo(time_s); }
  bool simulated() const override { return true; }

 private:
  std::shared_ptr<SimulatedWorld> w_;
};

class SimulatedWorldPort final : public runtime::WorldPort {
 public:
  explicit SimulatedWorldPort(std::shared_ptr<SimulatedWorld> w) : w_(std::move(w)) {}
  runtime::WorldTruth truth() override { return truthOf(w_->sim); }
  cv::Mat overviewImage() override { return w_->sim.overviewImage(); }
  std::vector<runtime::WorldControl> controls() const override { return sceneControls(); }
  std::string act(const std::string& target, const std::string& action) override { return actOn(w_->sim, target, action); }
  runtime::LimitViolationCounts limitViolations() override { return countsOf(w_->sim.limitViolations()); }
  void resetLimitViolations() override { w_->sim.resetLimitViolations(); }
  Simulation& simulation() { return w_->sim; }

 private:
  std::shared_ptr<SimulatedWorld> w_;
};

// The patient's ventilator (both time bases): its sync output on the runtime's clock, from the conditions.
class SimulatedVentilator final : public runtime::VentilatorPort {
 public:
  SimulatedVentilator(const Conditions& c, std::shared_ptr<runtime::Clock> clock)
      : patient_(c.patient), seed_(c.seed), clock_(std::move(clock)) {}
  std::string name() const override { return "sim:ventilator"; }
  bool latestSync(servo::VentilatorSync& sync) override {
    sync = ventilatorSyncAt(patient_, seed_, clock_->now());
    return sync.valid;
  }

 private:
  PatientConditions patient_;
  std::uint64_t seed_;
  std::shared_ptr<runtime::Clock> clock_;
};

// ========================================= real time ===================================================
// The simulation thread: the only one that touches the Simulation once it runs. Physics at its rate paced
// to the wall clock, the newest command applied at every physics step, the endoscope frame at its rate,
// the overview at its own, ground truth at 50 Hz; everything published into latest-value mailboxes.
class RealtimeWorld {
 public:
  RealtimeWorld(const BackendOptions& o)
      : options_(o), sim_(o.sim), model_(robot::loadEndoscopeRobot(sim_.options().urdf_path, robot::endoscopeByName(o.sim.scope))),
        limits_(limitsOf(model_)), camera_(toVisionCameraModel(sim_.endoscopeCameraModel())) {
    state_ = sim_.robot().readJointState();
    state_.sequence = 1;
    sim_time_ = sim_.time();
    truth_ = truthOf(sim_);
    running_ = true;
    thread_ = std::thread([this] { loop(); });
  }
  ~RealtimeWorld() {
    {
      std::lock_guard lock(time_mutex_);
      running_ = false;
    }
    time_changed_.notify_all();
    if (thread_.joinable()) thread_.join();
  }

  const robot::RobotModel& model() const { return model_; }
  const runtime::JointLimits& limits() const { return limits_; }
  const vision::CameraModel& camera() const { return camera_; }
  const Options& simOptions() const { return sim_.options(); }
  std::string cameraName() const { return "sim/" + options_.sim.scope + "_endoscope"; }

  bool latestJointState(runtime::JointState& state) {
    std::lock_guard lock(state_mutex_);
    state = state_;
    return state.valid;
  }
  bool command(const JointVector& q) {
    if (q.size() != model_.nq() || !q.allFinite()) return false;
    std::lock_guard lock(command_mutex_);
    command_ = q;
    ++command_sequence_;
    return true;
  }
  bool latestFrame(runtime::Frame& frame) {
    std::lock_guard lock(frame_mutex_);
    if (frame_.image.empty()) return false;
    frame = frame_;
    return true;
  }
  void visionBusy(bool busy, std::uint64_t sequence) {
    std::lock_guard lock(frame_mutex_);
    vision_busy_ = busy;
    vision_sequence_ = sequence;
  }
  double now() const { return sim_time_.load(); }
  void sleepUntil(double t) {
    std::unique_lock lock(time_mutex_);
    while (running_ && sim_time_.load() < t) time_changed_.wait_for(lock, std::chrono::milliseconds(2));
  }
  runtime::WorldTruth truth() {
    std::lock_guard lock(truth_mutex_);
    return truth_;
  }
  cv::Mat overview() {
    std::lock_guard lock(frame_mutex_);
    return overview_;
  }
  std::string act(const std::string& target, const std::string& action) {
    return onSimulation([&](Simulation& sim) { return actOn(sim, target, action); });
  }
  runtime::LimitViolationCounts violations() {
    return parse(onSimulation([](Simulation& sim) {
      const LimitViolations v = sim.limitViolations();
      return std::to_string(v.position) + " " + std::to_string(v.velocity) + " " + std::to_string(v.rejected);
    }));
  }
  void resetViolations() {
    onSimulation([](Simulation& sim) {
      sim.resetLimitViolations();
      return std::string();
    });
  }
  double realTimeFactor() const { return real_time_factor_.load(); }
  std::string glBackend() {
    std::lock_guard lock(truth_mutex_);
    return gl_backend_;
  }

 private:
  static runtime::LimitViolationCounts parse(const std::string& text) {
    runtime::LimitViolationCounts c;
    std::sscanf(text.c_str(), "%d %d %d", &c.position, &c.velocity, &c.rejected);
    return c;
  }
  // Runs @p task on the simulation thread and waits for it (at most 2 s).
  std::string onSimulation(std::function<std::string(Simulation&)> task) {
    std::packaged_task<std::string(Simulation&)> packaged(std::move(task));
    std::future<std::string> result = packaged.get_future();
    {
      std::lock_guard lock(task_mutex_);
      tasks_.push_back(std::move(packaged));
    }
    if (result.wait_for(std::chrono::seconds(2)) != std::future_status::ready) return "the simulator did not answer in time";
    return result.get();
  }

  void loop() {
    Simulation& sim = sim_;
    const double dt = 1.0 / sim.options().physics_rate_hz;
    const double camera_dt = 1.0 / sim.options().camera_rate_hz;
    const double overview_dt = options_.overview_rate_hz > 0 ? 1.0 / options_.overview_rate_hz : 1e300;
    constexpr double kTruthPeriod_s = 0.02;
    constexpr double kMaxLag_s = 0.05;  // the simulator drops behind the wall clock at most this much
    const auto wall0 = SteadyClock::now();
    const double sim0 = sim.time();
    double offset = 0.0;  // ≤ 0: simulated time given up when the simulator could not keep up or waited
    std::uint64_t applied = 0, last_frame = ~std::uint64_t{0};
    std::deque<runtime::Frame> rendering;  // requested from the camera, pixels not yet made
    bool overview_pending = false;
    double next_overview = sim.time(), next_truth = sim.time();
    JointVector q_command;
    runtime::JointState state;
    auto rtf_wall = wall0;
    double rtf_sim = sim0;
    for (;;) {
      {
        std::lock_guard lock(time_mutex_);
        if (!running_) break;
      }
      std::deque<std::packaged_task<std::string(Simulation&)>> tasks;
      {
        std::lock_guard lock(task_mutex_);
        tasks.swap(tasks_);
      }
      for (auto& task : tasks) task(sim);

      double target = sim0 + seconds(SteadyClock::now() - wall0) + offset;
      if (target - sim.time() > kMaxLag_s) {
        offset -= target - sim.time() - kMaxLag_s;
        target = sim.time() + kMaxLag_s;
      }
      bool vision_behind = false;
      {
        std::lock_guard lock(frame_mutex_);
        // The world waits for the vision worker: not more than one camera period past the frame it works on.
        if (options_.pace_by_vision && vision_busy_ && vision_sequence_ == frame_.sequence) {
          vision_behind = true;
          target = std::min(target, frame_.time_s + camera_dt);
        }
      }
      while (sim.time() + 0.5 * dt <= target) {
        {
          std::lock_guard lock(command_mutex_);
          if (command_sequence_ != applied) {
            applied = command_sequence_;
            q_command = command_;
          }
        }
        if (q_command.size() > 0) sim.robot().commandJointPositions(q_command);
        sim.step(dt);
        state = sim.robot().readJointState();
        {
          std::lock_guard lock(state_mutex_);
          state.sequence = state_.sequence + 1;
          state_ = state;
        }
        sim_time_.store(sim.time());
      }
      time_changed_.notify_all();

      // The camera's threads render while the physics goes on at its rate. A frame captured while two
      // are still being made is not rendered (the frame rate drops, as when a capture chain cannot keep
      // up), so the world never waits for its camera.
      while (!rendering.empty() && sim.pollEndoscopeFrame(rendering.front())) {
        runtime::Frame frame = rendering.front();
        rendering.pop_front();
        if (frame.image.empty()) continue;
        std::lock_guard lock(frame_mutex_);
        frame_ = frame;
      }
      if (rendering.size() < 2) {
        runtime::Frame header;
        sim.requestEndoscopeFrame(header);
        if (header.sequence != 0 && header.sequence != last_frame) {
          last_frame = header.sequence;
          rendering.push_back(header);
        }
      }
      // The overview, too, is rendered on the camera's render thread; one at a time.
      if (overview_pending) {
        cv::Mat overview;
        if (sim.pollOverview(overview)) {
          overview_pending = false;
          std::lock_guard lock(frame_mutex_);
          overview_ = overview;
        }
      }
      if (options_.overview_rate_hz > 0 && !overview_pending && sim.time() >= next_overview) {
        next_overview = sim.time() + overview_dt;
        sim.requestOverview();
        overview_pending = true;
      }
      if (sim.time() >= next_truth) {
        next_truth = sim.time() + kTruthPeriod_s;
        runtime::WorldTruth t = truthOf(sim);
        const auto now = SteadyClock::now();
        if (now - rtf_wall > std::chrono::seconds(1)) {
          real_time_factor_ = (sim.time() - rtf_sim) / seconds(now - rtf_wall);
          rtf_wall = now;
          rtf_sim = sim.time();
        }
        std::lock_guard lock(truth_mutex_);
        truth_ = t;
        if (gl_backend_.empty()) gl_backend_ = sim.glBackend();
      }

      if (vision_behind && sim.time() + 0.5 * dt > target) {
        std::this_thread::sleep_for(std::chrono::microseconds(500));  // waiting for the vision worker
        offset -= 0.0005;                                              // that time is not simulated
      } else {
        const double next_step_sim = sim.time() + dt;
        std::this_thread::sleep_until(wall0 + std::chrono::duration_cast<SteadyClock::duration>(
                                                  std::chrono::duration<double>(next_step_sim - sim0 - offset)));
      }
    }
  }

  BackendOptions options_;
  Simulation sim_;
  robot::RobotModel model_;
  runtime::JointLimits limits_;
  vision::CameraModel camera_;

  std::mutex state_mutex_;
  runtime::JointState state_;
  std::mutex command_mutex_;
  JointVector command_;
  std::uint64_t command_sequence_ = 0;
  std::mutex frame_mutex_;
  runtime::Frame frame_;
  cv::Mat overview_;
  bool vision_busy_ = false;
  std::uint64_t vision_sequence_ = 0;
  std::mutex truth_mutex_;
  runtime::WorldTruth truth_;
  std::string gl_backend_;
  std::atomic<double> real_time_factor_{1.0};
  std::atomic<double> sim_time_{0.0};
  std::mutex time_mutex_;
  std::condition_variable time_changed_;
  bool running_ = false;
  std::mutex task_mutex_;
  std::deque<std::packaged_task<std::string(Simulation&)>> tasks_;
  std::thread thread_;
};

class RealtimeRobot final : public runtime::RobotPort {
 public:
  explicit RealtimeRobot(std::shared_ptr<RealtimeWorld> w) : w_(std::move(w)) {}
  std::string name() const override { return "sim(realtime)"; }
  int dof() const override { return w_->model().nq(); }
  const std::vector<std::string>& jointNames() const override { return w_->model().jointNames(); }
  const runtime::JointLimits& limits() const override { return w_->limits(); }
  double period() const override { return w_->simOptions().command_period_s; }
  bool latestJointState(runtime::JointState& state) override { return w_->latestJointState(state); }
  bool commandJointPositions(const JointVector& q) override { return w_->command(q); }

 private:
  std::shared_ptr<RealtimeWorld> w_;
};

class RealtimeCamera final : public runtime::CameraPort {
 public:
  explicit RealtimeCamera(std::shared_ptr<RealtimeWorld> w) : w_(std::move(w)) {}
  std::string name() const override { return w_->cameraName(); }
  bool latestFrame(runtime::Frame& frame) override { return w_->latestFrame(frame); }
  vision::CameraModel cameraModel() const override { return w_->camera(); }
  double frameRate() const override { return w_->simOptions().camera_rate_hz; }
  void visionBusy(bool busy, std::uint64_t sequence) override { w_->visionBusy(busy, sequence); }

 private:
  std::shared_ptr<RealtimeWorld> w_;
};

class RealtimeClock final : public runtime::Clock {
 public:
  explicit RealtimeClock(std::shared_ptr<RealtimeWorld> w) : w_(std::move(w)) {}
  double now() const override { return w_->now(); }
  void sleepUntil(double time_s) override { w_->sleepUntil(time_s); }
  bool simulated() const override { return false; }

 private:
  std::shared_ptr<RealtimeWorld> w_;
};

class RealtimeWorldPort final : public runtime::WorldPort {
 public:
  explicit RealtimeWorldPort(std::shared_ptr<RealtimeWorld> w) : w_(std::move(w)) {}
  runtime::WorldTruth truth() override { return w_->truth(); }
  cv::Mat overviewImage() override { return w_->overview(); }
  std::vector<runtime::WorldControl> controls() const override { return sceneControls(); }
  std::string act(const std::string& target, const std::string& action) override { return w_->act(target, action); }
  runtime::LimitViolationCounts limitViolations() override { return w_->violations(); }
  void resetLimitViolations() override { w_->resetViolations(); }

 private:
  std::shared_ptr<RealtimeWorld> w_;
};

bool flag(const std::map<std::string, std::string>& options, const std::string& key, bool fallback) {
  const auto it = options.find(key);
  if (it == options.end()) return fallback;
  if (it->second == "1" || it->second == "true" || it->second == "yes") return true;
  if (it->second == "0" || it->second == "false" || it->second == "no") return false;
  throw runtime::BackendError("sim: option " + key + " must be 0 or 1, not '" + it->second + "'");
}

double number(const std::map<std::string, std::string>& options, const std::string& key, double fallback) {
  const auto it = options.find(key);
  if (it == options.end()) return fallback;
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(it->second, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != it->second.size() || !std::isfinite(v)) {
    throw runtime::BackendError("sim: option " + key + " must be a finite number, not '" + it->second + "'");
  }
  return v;
}

}  // namespace

runtime::Backends makeBackends(const BackendOptions& options) {
  runtime::Backends b;
  if (options.realtime) {
    auto world = std::make_shared<RealtimeWorld>(options);
    b.robot = std::make_shared<RealtimeRobot>(world);
    b.camera = std::make_shared<RealtimeCamera>(world);
    b.clock = std::make_shared<RealtimeClock>(world);
    b.world = std::make_shared<RealtimeWorldPort>(world);
  } else {
    auto world = std::make_shared<SimulatedWorld>(options.sim);
    b.robot = std::make_shared<SimulatedRobot>(world);
    b.camera = std::make_shared<SimulatedCamera>(world);
    b.clock = std::make_shared<SimulatedClock>(world);
    b.world = std::make_shared<SimulatedWorldPort>(world);
  }
  b.ventilator = std::make_shared<SimulatedVentilator>(options.sim.conditions, b.clock);
  return b;
}

BackendOptions backendOptionsFrom(const runtime::BackendRequest& request) {
  BackendOptions o;
  o.sim.urdf_path = request.urdf_path;
  o.sim.scope = request.scope;
  const auto& opt = request.options;
  o.realtime = flag(opt, "realtime", false);
  o.pace_by_vision = flag(opt, "pace_by_vision", true);
  o.overview_rate_hz = number(opt, "overview_rate_hz", o.overview_rate_hz);
  o.sim.camera_rate_hz = number(opt, "camera_rate_hz", o.sim.camera_rate_hz);
  const double seed = number(opt, "seed", static_cast<double>(o.sim.noise_seed));
  if (seed < 0 || seed != std::floor(seed)) throw runtime::BackendError("sim: seed must be a non-negative integer");
  o.sim.noise_seed = static_cast<std::uint64_t>(seed);
  const double texture_seed = number(opt, "texture_seed", static_cast<double>(o.sim.texture_seed));
  if (texture_seed < 0 || texture_seed != std::floor(texture_seed)) {
    throw runtime::BackendError("sim: texture_seed must be a non-negative integer");
  }
  o.sim.texture_seed = static_cast<std::uint64_t>(texture_seed);
  // The world's conditions: a name (ideal, realistic, harsh) or a YAML file, then "section.field=value"
  // overrides separated by ';'. The conditions' own seed follows the run's seed unless overridden.
  try {
    if (const auto it = opt.find("conditions"); it != opt.end()) o.sim.conditions = loadConditions(it->second);
    if (opt.count("seed")) o.sim.conditions.seed = o.sim.noise_seed;
    if (const auto it = opt.find("condition_overrides"); it != opt.end()) {
      std::istringstream in(it->second);
      for (std::string assignment; std::getline(in, assignment, ';');) {
        if (!assignment.empty()) applyConditionOverride(o.sim.conditions, assignment);
      }
    }
  } catch (const ConditionsError& e) {
    throw runtime::BackendError(std::string("sim: ") + e.what());
  }
  return o;
}

void registerBackends(runtime::BackendFactory& factory) {
  factory.addRobot(
      "sim",
      [](const std::string& argument, const runtime::BackendRequest& request, runtime::Backends& b) {
        if (!argument.empty()) throw runtime::BackendError("sim takes no argument (got 'sim:" + argument + "')");
        runtime::Backends made = makeBackends(backendOptionsFrom(request));
        b.robot = made.robot;
        b.camera = made.camera;
        b.clock = made.clock;
        b.world = made.world;
        b.ventilator = made.ventilator;
      },
      "the MuJoCo simulation of the arm, endoscope and phantom (brings its own camera and clock)");
}

}  // namespace pivot::sim
