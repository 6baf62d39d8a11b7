// The one servo loop (docs/method.md §runtime).
#include <pivot/runtime/runtime.hpp>

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace pivot::runtime {

const char* toString(RobotLink link) {
  switch (link) {
    case RobotLink::Waiting: return "waiting";
    case RobotLink::Ok: return "ok";
    case RobotLink::Hold: return "hold";
    case RobotLink::Lost: return "lost";
  }
  return "unknown";
}

std::string RuntimeOptions::validate() const {
  if (!std::isfinite(vision_latency_s) || vision_latency_s < 0.0) return "vision_latency_s must be finite and ≥ 0";
  if (vision_pipeline_depth < 1 || vision_pipeline_depth > kMaxVisionPipelineDepth) {
    return "vision_pipeline_depth must be in 1…" + std::to_string(kMaxVisionPipelineDepth);
  }
  if (hold_after_periods < 1) return "hold_after_periods must be ≥ 1";
  if (!std::isfinite(robot_lost_after_s) || robot_lost_after_s <= 0.0) return "robot_lost_after_s must be positive";
  if (recorder_capacity < 1 || event_capacity < 1) return "recorder capacities must be ≥ 1";
  return {};
}

namespace {
using SteadyClock = std::chrono::steady_clock;
double seconds(SteadyClock::duration d) { return std::chrono::duration<double>(d).count(); }
constexpr double kHistogramBin_s = 10e-6;
constexpr std::size_t kHistogramBins = 20000;  // up to 200 ms
constexpr std::size_t kPathCapacity = 256;
}  // namespace

struct Runtime::Impl {
  Impl(const robot::RobotModel& m, const robot::EndoscopeLinks& s, Backends b, const servo::SessionParams& sp,
       const RuntimeOptions& o)
      : model(m), scope(s), backends(std::move(b)), options(o), recorder(o.recorder_capacity, o.event_capacity) {
    if (const std::string e = options.validate(); !e.empty()) throw std::invalid_argument("runtime options: " + e);
    if (!backends.robot || !backends.camera || !backends.clock) throw BackendError("runtime needs a robot, a camera and a clock");
    if (backends.robot->dof() != model.nq()) {
      throw BackendError("robot '" + backends.robot->name() + "' has " + std::to_string(backends.robot->dof()) +
                         " joints, the controller's model " + std::to_string(model.nq()));
    }
    session = std::make_unique<servo::ServoSession>(model, scope, backends.camera->cameraModel(), sp);
    simulated = backends.clock->simulated();
    period = backends.robot->period();
    const int n = model.nq();
    js.position.setZero(n);
    js.velocity.setZero(n);
    last_command.setZero(n);
    feedback.path.reserve(kPathCapacity);
    tele.session.path.reserve(kPathCapacity);
    tele.q.setZero(n);
    tele.q_command.setZero(n);
    tele.period_s = period;
    histogram.assign(kHistogramBins, 0);
    t0 = backends.clock->now();
    next_tick = t0 + period;
    sample.q.setZero(n);
    sample.q_command.setZero(n);
  }

  const robot::RobotModel& model;
  robot::EndoscopeLinks scope;
  Backends backends;
  RuntimeOptions options;
  Recorder recorder;
  std::unique_ptr<servo::ServoSession> session;
  bool simulated = false;
  double period = 0.005;

  // ---- control thread state (touched only by the thread running the loop) ----
  servo::JointState js;
  std::uint64_t last_state_sequence = 0;
  // The ventilator signal (optional port), handed to the session on every new cycle.
  servo::VentilatorSync ventilator_sync;
  bool have_ventilator = false;
  std::uint64_t last_ventilator_sequence = 0;
  bool have_state = false;
  double last_state_clock = 0.0;
  RobotLink link = RobotLink::Waiting;
  JointVector last_command;
  bool have_command = false;
  double t0 = 0.0, next_tick = 0.0;
  std::uint64_t tick_index = 0;
  double previous_tick_time = -1.0;
  servo::Feedback feedback;
  servo::SessionState logged_state = servo::SessionState::Idle;
  servo::Reason logged_reason = servo::Reason::None;
  servo::Frame frame_tmp;
  std::uint64_t last_frame_sequence = 0;
  bool have_frame = false;
  // Frames handed to the worker whose results are not applied yet, oldest first (a ring of
  // RuntimeOptions::vision_pipeline_depth, allocated here: the tick never allocates).
  struct InFlight {
    std::uint64_t sequence = 0;
    double capture_time = 0.0;
    double due = 0.0;  // simulated clock: when its result is applied
  };
  // (Sized before the constructor validates the options: clamped so that a bad depth throws there.)
  std::size_t pipeline_depth = static_cast<std::size_t>(std::clamp(options.vision_pipeline_depth, 1, kMaxVisionPipelineDepth));
  std::vector<InFlight> in_flight = std::vector<InFlight>(pipeline_depth);
  std::size_t in_flight_head = 0, in_flight_count = 0;
  const InFlight& oldestInFlight() const { return in_flight[in_flight_head]; }
  servo::FrameAnalysis analysis_tmp;
  std::vector<std::uint32_t> histogram;
  RecordSample sample;
  double vision_window_start = -1.0;
  std::uint64_t vision_window_count = 0;
  double work_sum = 0.0;

  // ---- vision worker mailboxes ----
  std::mutex vision_mutex;
  std::condition_variable vision_changed;
  // Rings of vision_pipeline_depth: frames for the worker, each with the goal at its hand-off, in order,
  // and its results, in the same order.
  struct Job {
    servo::Frame frame;
    servo::AnalysisTarget target;
  };
  struct Result {
    servo::FrameAnalysis analysis;
    double work_s = 0.0;
  };
  std::vector<Job> jobs = std::vector<Job>(pipeline_depth);
  std::size_t job_head = 0, job_count = 0;
  std::vector<Result> results = std::vector<Result>(pipeline_depth);
  std::size_t result_head = 0, result_count = 0;
  bool stopping = false;
  std::thread worker;

  // ---- threads ----
  std::atomic<bool> running{false};
  std::atomic<bool> reset_stats{false};
  std::atomic<bool> loop_stop{false};
  std::thread control;
  std::mutex loop_mutex;  // one thread runs the loop at a time

  // ---- shared snapshots ----
  mutable std::mutex tele_mutex;
  Telemetry tele;
  servo::JointState state_snapshot;  // newest joint state (for requests)
  bool have_state_snapshot = false;
  mutable std::mutex frame_mutex;
  servo::Frame newest_frame;
  bool have_newest_frame = false;
  mutable std::mutex observer_mutex;
  TickObserver observer;

  // ------------------------------------------------------------------------------------------------
  void workerLoop() {
    Job job;
    for (;;) {
      {
        std::unique_lock lock(vision_mutex);
        vision_changed.wait(lock, [&] { return job_count > 0 || stopping; });
        if (stopping) return;
        job = jobs[job_head];  // pixels shared
        jobs[job_head].frame.image.release();
        job_head = (job_head + 1) % jobs.size();
        --job_count;
      }
      // A camera that makes its pixels meanwhile (the simulator) delivers them here, off the control thread.
      const bool have_pixels = backends.camera->completeFrame(job.frame);
      if (have_pixels) {
        std::lock_guard lock(frame_mutex);
        if (!have_newest_frame || job.frame.sequence > newest_frame.sequence) {
          newest_frame = job.frame;
          have_newest_frame = true;
        }
      }
      const auto start = SteadyClock::now();
      servo::FrameAnalysis a = session->analyseFrame(job.frame, job.target);
      const double work = seconds(SteadyClock::now() - start);
      bool idle = false;
      {
        std::lock_guard lock(vision_mutex);
        Result& r = results[(result_head + result_count) % results.size()];
        r.analysis = a;
        r.work_s = work;
        ++result_count;
        idle = job_count == 0;
      }
      vision_changed.notify_all();
      // Done with the frame now, not when a later tick applies the result: a world that waits for the
      // worker (CameraPort::visionBusy) must be able to advance to that tick.
      if (idle) backends.camera->visionBusy(false, job.frame.sequence);
    }
  }

  /// Applies the oldest result (the caller made sure there is one) to the oldest frame in flight.
  void applyVisionResult(double now) {
    {
      std::lock_guard lock(vision_mutex);
      analysis_tmp = results[result_head].analysis;
      tele_work_s = results[result_head].work_s;
      result_head = (result_head + 1) % results.size();
      --result_count;
    }
    session->applyAnalysis(analysis_tmp);
    last_vision_latency = now - oldestInFlight().capture_time;
    in_flight_head = (in_flight_head + 1) % in_flight.size();
    --in_flight_count;
    ++frames_processed;
    if (vision_window_start < 0 || now - vision_window_start > 1.0) {
      vision_rate = vision_window_start < 0 ? 0.0 : static_cast<double>(vision_window_count) / (now - vision_window_start);
      vision_window_start = now;
      vision_window_count = 0;
    }
    ++vision_window_count;
  }
  double tele_work_s = 0.0;
  double last_vision_latency = 0.0;
  double vision_rate = 0.0;
  std::uint64_t frames_seen = 0, frames_processed = 0, frames_dropped = 0;
  std::uint64_t commands_sent = 0, commands_refused = 0;
  double last_moving_time = -1.0;
  double max_work = 0.0;
  double mean_period = 0.0, max_period = 0.0;
  std::uint64_t stat_ticks = 0, stat_periods = 0;

  /// The frames in flight at most: RuntimeOptions::vision_pipeline_depth on a simulated clock; a wall clock
  /// keeps one, its worker's own time being the latency.
  std::size_t visionPipelineDepth() const { return simulated ? in_flight.size() : 1; }

  void visionTick(double now, bool servoing) {
    if (!options.vision) return;
    // 1. The results that are due, oldest first.
    if (simulated) {
      while (in_flight_count > 0 && now + 1e-9 >= oldestInFlight().due) {
        std::unique_lock lock(vision_mutex);
        vision_changed.wait(lock, [&] { return result_count > 0 || stopping; });
        if (stopping) return;
        lock.unlock();
        applyVisionResult(now);
      }
    } else if (in_flight_count > 0) {
      bool ready = false;
      {
        std::lock_guard lock(vision_mutex);
        ready = result_count > 0;
      }
      if (ready) applyVisionResult(now);
    }
    // 2. The newest frame: only while servoing does the loop need images (capture reads the camera itself).
    if (!servoing) return;
    // Sequence and time now; the pixels may follow (CameraPort::latestFrameDeferred): the worker waits.
    if (!backends.camera->latestFrameDeferred(frame_tmp)) return;
    if (have_frame && frame_tmp.sequence == last_frame_sequence) return;
    have_frame = true;
    last_frame_sequence = frame_tmp.sequence;
    ++frames_seen;
    session->noteFrame(frame_tmp.sequence, frame_tmp.time_s);
    if (!frame_tmp.image.empty()) {
      std::lock_guard lock(frame_mutex);
      newest_frame = frame_tmp;
      have_newest_frame = true;
    }
    if (in_flight_count >= visionPipelineDepth()) {
      ++frames_dropped;  // the pipeline is full: dropped, never queued beyond it
      return;
    }
    // The goal as of now: the results applied while the frame waits in the pipeline do not change it.
    const servo::AnalysisTarget target_tmp = session->analysisTarget();
    backends.camera->visionBusy(true, frame_tmp.sequence);  // before the worker can answer false
    {
      std::lock_guard lock(vision_mutex);
      Job& j = jobs[(job_head + job_count) % jobs.size()];
      j.frame = frame_tmp;
      j.target = target_tmp;
      ++job_count;
    }
    vision_changed.notify_all();
    InFlight& f = in_flight[(in_flight_head + in_flight_count) % in_flight.size()];
    f.sequence = frame_tmp.sequence;
    f.capture_time = frame_tmp.time_s;
    f.due = now + options.vision_latency_s;
    ++in_flight_count;
  }

  void send(const JointVector& q) {
    if (backends.robot->commandJointPositions(q)) {
      ++commands_sent;
    } else {
      ++commands_refused;
    }
  }

  void event(double t, const char* text) { recorder.event(t, text); }

  // One tick: joint state in → command out (docs/method.md §runtime).
  void tick() {
    const auto work_start = SteadyClock::now();
    Clock& clock = *backends.clock;
    const double now = clock.now();
    if (reset_stats.exchange(false)) {
      std::fill(histogram.begin(), histogram.end(), 0);
      mean_period = max_period = max_work = work_sum = 0.0;
      stat_ticks = stat_periods = 0;
      previous_tick_time = -1.0;
    }
    if (previous_tick_time >= 0) {
      const double p = now - previous_tick_time;
      const auto bin = std::min<std::size_t>(static_cast<std::size_t>(std::max(0.0, p) / kHistogramBin_s), kHistogramBins - 1);
      ++histogram[bin];
      ++stat_periods;
      mean_period += (p - mean_period) / static_cast<double>(stat_periods);
      max_period = std::max(max_period, p);
    }
    previous_tick_time = now;

    // Joint state and the robot watchdog.
    bool fresh = false;
    if (backends.robot->latestJointState(js) && js.valid) {
      if (!have_state || js.sequence != last_state_sequence) {
        fresh = true;
        have_state = true;
        last_state_sequence = js.sequence;
        last_state_clock = now;
      }
    }
    const double age = have_state ? now - last_state_clock : now - t0;
    RobotLink new_link = RobotLink::Ok;
    if (age > options.robot_lost_after_s) {
      new_link = RobotLink::Lost;
    } else if (!have_state) {
      new_link = RobotLink::Waiting;
    } else if (age > options.hold_after_periods * period + 1e-9) {
      new_link = RobotLink::Hold;
    }
    if (new_link != link) {
      char text[96];
      std::snprintf(text, sizeof text, "robot link %s (joint state age %.3f s)", toString(new_link), age);
      event(now, text);
      if (new_link == RobotLink::Lost) session->raiseFault(servo::Reason::RobotLost);
      link = new_link;
    }
    if (fresh) {
      std::lock_guard lock(tele_mutex);
      state_snapshot = js;
      have_state_snapshot = true;
    }

    if (backends.ventilator && backends.ventilator->latestSync(ventilator_sync) &&
        (!have_ventilator || ventilator_sync.sequence != last_ventilator_sequence)) {
      have_ventilator = true;
      last_ventilator_sequence = ventilator_sync.sequence;
      session->noteVentilator(ventilator_sync);
    }
    session->feedback(feedback);
    visionTick(now, feedback.state == servo::SessionState::Servoing);

    // Control: one step per new joint state; a stale or lost robot holds the last command.
    double qd_norm = 0.0;
    bool moving = false;
    if (link == RobotLink::Ok && fresh) {
      const servo::ControlCommand cmd = session->controlStep(js);
      last_command = cmd.q_command;
      have_command = true;
      send(last_command);
      qd_norm = cmd.qd_command.norm();
      moving = cmd.moving;
    } else if ((link == RobotLink::Hold || link == RobotLink::Lost) && have_command) {
      send(last_command);  // zero motion: the arm stays at the last set-point
    }
    if (moving) last_moving_time = now;

    session->feedback(feedback);
    if (feedback.state != logged_state || feedback.reason != logged_reason) {
      logged_state = feedback.state;
      logged_reason = feedback.reason;
      char text[112];
      std::snprintf(text, sizeof text, "session %s (%s)", servo::toString(feedback.state), servo::toString(feedback.reason));
      event(now, text);
    }
    const double work = seconds(SteadyClock::now() - work_start);
    max_work = std::max(max_work, work);
    work_sum += work;
    ++tick_index;
    ++stat_ticks;

    {
      std::lock_guard lock(tele_mutex);
      tele.session = feedback;  // path within its capacity: no allocation
      tele.time_s = now;
      tele.robot_link = link;
      tele.joint_state_age_s = age;
      if (have_state) tele.q = js.position;
      if (have_command) tele.q_command = last_command;
      tele.qd_command_norm = qd_norm;
      tele.moving = moving;
      tele.last_moving_time_s = last_moving_time;
      tele.commands_sent = commands_sent;
      tele.commands_refused = commands_refused;
      tele.ticks = tick_index;
      tele.mean_period_s = mean_period;
      tele.max_period_s = max_period;
      tele.max_tick_work_s = max_work;
      tele.mean_tick_work_s = work_sum / static_cast<double>(stat_ticks);
      tele.stat_periods = stat_periods;
      tele.frames_seen = frames_seen;
      tele.frames_processed = frames_processed;
      tele.frames_dropped = frames_dropped;
      tele.vision_rate_hz = vision_rate;
      tele.vision_latency_s = last_vision_latency;
      tele.vision_work_s = tele_work_s;
    }
    sample.time_s = now;
    sample.state = static_cast<int>(feedback.state);
    sample.robot_link = static_cast<int>(link);
    if (have_state) sample.q = js.position;
    if (have_command) sample.q_command = last_command;
    sample.task_error = feedback.task_error;
    sample.mpd_px = feedback.mpd_px;
    sample.rcm_deviation_m = feedback.rcm_deviation_m;
    sample.lambda = feedback.lambda;
    sample.current_vertex = feedback.current_vertex;
    sample.target_vertex = feedback.target_vertex;
    sample.next_vertex = feedback.path_index < static_cast<int>(feedback.path.size())
                             ? feedback.path[static_cast<std::size_t>(feedback.path_index)]
                             : -1;
    sample.moving = moving;
    recorder.record(sample);
    std::lock_guard lock(observer_mutex);
    if (observer) observer(tele);  // no tele_mutex: this thread is its only writer
  }

  // The loop: sleep (or advance the simulated world) to the next tick, tick. Stops when loop_stop is set,
  // when the clock reaches @p until (simulated), or when @p done says so.
  void loop(double until, const std::function<bool(const Telemetry&)>* keep_running, double deadline) {
    Clock& clock = *backends.clock;
    while (!loop_stop.load(std::memory_order_relaxed)) {
      if (next_tick > until + 1e-9 || next_tick > deadline + 1e-9) break;
      clock.sleepUntil(next_tick);
      tick();
      next_tick = t0 + static_cast<double>(tick_index + 1) * period;
      if (!simulated && clock.now() > next_tick + period) {  // overran: do not try to catch up
        t0 = clock.now() - static_cast<double>(tick_index) * period;
        next_tick = t0 + static_cast<double>(tick_index + 1) * period;
      }
      if (keep_running && !(*keep_running)(tele)) break;
    }
  }

  void controlThreadMain() {
    if (options.realtime_priority) {
      sched_param param{};
      param.sched_priority = 20;
      const bool rt = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0;
      std::lock_guard lock(tele_mutex);
      tele.realtime = rt;
    }
    std::lock_guard lock(loop_mutex);
    loop(1e300, nullptr, 1e300);
  }
};

Runtime::Runtime(const robot::RobotModel& model, const robot::EndoscopeLinks& scope, Backends backends,
                 const servo::SessionParams& session_params, const RuntimeOptions& options)
    : impl_(std::make_unique<Impl>(model, scope, std::move(backends), session_params, options)) {}

Runtime::~Runtime() { shutdown(); }

servo::ServoSession& Runtime::session() { return *impl_->session; }
const Backends& Runtime::backends() const { return impl_->backends; }
const robot::RobotModel& Runtime::model() const { return impl_->model; }
const RuntimeOptions& Runtime::options() const { return impl_->options; }
int Runtime::visionPipelineDepth() const { return static_cast<int>(impl_->visionPipelineDepth()); }
Recorder& Runtime::recorder() { return impl_->recorder; }
Clock& Runtime::clock() { return *impl_->backends.clock; }
bool Runtime::running() const { return impl_->running.load(); }

void Runtime::start() {
  Impl& s = *impl_;
  if (s.running.exchange(true)) return;
  s.loop_stop = false;
  {
    std::lock_guard lock(s.vision_mutex);
    s.stopping = false;
  }
  s.worker = std::thread([&s] { s.workerLoop(); });
  if (!s.simulated) s.control = std::thread([&s] { s.controlThreadMain(); });
}

void Runtime::shutdown() {
  Impl& s = *impl_;
  if (!s.running.exchange(false)) return;
  s.session->cancel();
  s.loop_stop = true;
  {
    std::lock_guard lock(s.vision_mutex);
    s.stopping = true;
  }
  s.vision_changed.notify_all();
  if (s.control.joinable()) s.control.join();
  if (s.worker.joinable()) s.worker.join();
  if (s.have_command) s.send(s.last_command);  // hold where the arm was last sent
  if (s.in_flight_count > 0) {
    s.backends.camera->visionBusy(false, s.in_flight[(s.in_flight_head + s.in_flight_count - 1) % s.in_flight.size()].sequence);
  }
  s.in_flight_head = s.in_flight_count = 0;
  {
    std::lock_guard lock(s.vision_mutex);
    for (Impl::Job& j : s.jobs) j.frame.image.release();
    s.job_head = s.job_count = 0;
    s.result_head = s.result_count = 0;
  }
}

void Runtime::runUntil(double time_s) {
  Impl& s = *impl_;
  if (!s.running) throw std::logic_error("Runtime::runUntil before start()");
  if (s.simulated) {
    std::lock_guard lock(s.loop_mutex);
    s.loop(time_s, nullptr, 1e300);
  } else {
    while (s.running && s.backends.clock->now() < time_s) {
      s.backends.clock->sleepUntil(std::min(time_s, s.backends.clock->now() + 0.01));
    }
  }
}

void Runtime::runFor(double duration_s) { runUntil(clock().now() + duration_s); }

bool Runtime::runWhile(const std::function<bool(const Telemetry&)>& keep_running, double timeout_s) {
  Impl& s = *impl_;
  if (!s.running) throw std::logic_error("Runtime::runWhile before start()");
  const double deadline = s.backends.clock->now() + timeout_s;
  if (s.simulated) {
    std::lock_guard lock(s.loop_mutex);
    bool stopped_by_predicate = false;
    const std::function<bool(const Telemetry&)> wrapped = [&](const Telemetry& t) {
      const bool go_on = keep_running(t);
      if (!go_on) stopped_by_predicate = true;
      return go_on;
    };
    s.loop(1e300, &wrapped, deadline);
    return stopped_by_predicate;
  }
  // Wall clock: the telemetry of a tick that began before the caller's last request (e.g. execute) may
  // not show it yet; judge only ticks that began after this call.
  Telemetry t;
  telemetry(t);
  const std::uint64_t first_tick = t.ticks;
  while (s.running && s.backends.clock->now() < deadline) {
    telemetry(t);
    if (t.ticks > first_tick + 1 && !keep_running(t)) return true;
    s.backends.clock->sleepUntil(s.backends.clock->now() + s.period);
  }
  return false;
}

void Runtime::tickNow() { impl_->tick(); }

servo::Response Runtime::initialiseRcm() {
  Impl& s = *impl_;
  servo::JointState state;
  {
    std::lock_guard lock(s.tele_mutex);
    if (s.have_state_snapshot) state = s.state_snapshot;
  }
  if (!state.valid && !s.backends.robot->latestJointState(state)) return {false, servo::Reason::InvalidJointState};
  return s.session->initialiseRcm(state);
}

servo::Response Runtime::twist(const servo::Vector6d& twist_camera) {
  return impl_->session->setManualTwist(twist_camera, impl_->backends.clock->now());
}

servo::Response Runtime::capture() {
  Impl& s = *impl_;
  servo::Frame frame;
  if (!s.backends.camera->latestFrame(frame) || frame.image.empty()) return {false, servo::Reason::FramesLost};
  servo::JointState state;
  {
    std::lock_guard lock(s.tele_mutex);
    if (s.have_state_snapshot) state = s.state_snapshot;
  }
  if (!state.valid && !s.backends.robot->latestJointState(state)) return {false, servo::Reason::InvalidJointState};
  return s.session->capture(frame, state);
}

servo::Response Runtime::execute(int target) { return impl_->session->execute(target); }

void Runtime::stop() { impl_->session->cancel(); }

bool Runtime::clearFault() {
  Impl& s = *impl_;
  const servo::Feedback f = s.session->feedback();
  if (f.state == servo::SessionState::Fault && f.reason == servo::Reason::RobotLost) {
    std::lock_guard lock(s.tele_mutex);
    if (s.tele.robot_link != RobotLink::Ok) return false;  // the robot has not come back
  }
  return s.session->clearFault();
}

Telemetry Runtime::telemetry() const {
  Telemetry t;
  telemetry(t);
  return t;
}

void Runtime::telemetry(Telemetry& out) const {
  const Impl& s = *impl_;
  {
    std::lock_guard lock(s.tele_mutex);
    out = s.tele;
    const std::uint64_t rank = static_cast<std::uint64_t>(std::ceil(0.99 * static_cast<double>(s.tele.stat_periods)));
    std::uint64_t seen = 0;
    for (std::size_t i = 0; i < s.histogram.size() && rank > 0; ++i) {
      seen += s.histogram[i];
      if (seen >= rank) {
        out.p99_period_s = static_cast<double>(i + 1) * kHistogramBin_s;
        break;
      }
    }
  }
  out.final_mpd_px = s.session->finalMpd();
}

bool Runtime::latestFrame(Frame& frame) const {
  const Impl& s = *impl_;
  std::lock_guard lock(s.frame_mutex);
  if (!s.have_newest_frame) return false;
  frame = s.newest_frame;
  return true;
}

void Runtime::resetLoopStats() { impl_->reset_stats = true; }

void Runtime::setTickObserver(TickObserver observer) {
  std::lock_guard lock(impl_->observer_mutex);
  impl_->observer = std::move(observer);
}

}  // namespace pivot::runtime
