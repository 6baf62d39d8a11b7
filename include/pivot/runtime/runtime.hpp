#pragma once
/// @file
/// The one servo loop every program runs (docs/method.md §runtime): `pivot scenario`, `pivot gui`,
/// `pivot run`, the benchmarks and the closed-loop tests all drive the servo session through a Runtime.
///
///   control thread  one tick per robot period, paced by the Clock port: newest joint state → robot
///                   watchdog → vision result (if due) → session.controlStep → command → telemetry and
///                   recorder. It takes only short, allocation-free locks; it never waits for vision on a
///                   wall clock.
///   vision worker   session.analyseFrame on the newest frame handed over by the control thread; frames
///                   that arrive while it works are dropped, never queued. Its result is applied on a later
///                   tick (latest-value mailbox). On a simulated clock the worker's processing time is
///                   simulated (RuntimeOptions::vision_latency_s) and the control thread waits for the
///                   result when it is due, so a run gives the same numbers on any machine. There up to
///                   RuntimeOptions::vision_pipeline_depth frames may be in flight (analysed in order, each
///                   applied the latency after it was handed over): the world renders the next frames while
///                   the worker analyses earlier ones, as a camera with transport latency would deliver them.
///
/// Pacing is the same code on both clocks: a simulated clock advances the world in sleepUntil(); a wall
/// clock sleeps. On a simulated clock the loop runs in the thread that calls runUntil() (scripted
/// scenarios, tests); on a wall clock start() runs it on its own thread and runUntil() only waits.
///
/// Watchdogs: the session's (frames, homography, RCM, controller) and the robot's — no new joint state
/// for RuntimeOptions::hold_after_periods periods → the last command is held (zero motion); no new joint
/// state for robot_lost_after_s → fault RobotLost. A fault is cleared only by clearFault() once its cause
/// is gone (a robot that comes back does not resume motion by itself).

#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/robot_model.hpp>
#include <pivot/runtime/backend_factory.hpp>
#include <pivot/runtime/ports.hpp>
#include <pivot/runtime/recorder.hpp>
#include <pivot/servo/session.hpp>

#include <functional>
#include <memory>
#include <string>

namespace pivot::runtime {

inline constexpr int kMaxVisionPipelineDepth = 16;

struct RuntimeOptions {
  /// Simulated clocks only: time from a frame's capture to its result reaching the controller (the vision
  /// worker's processing time, simulated so that results do not depend on this machine), s.
  double vision_latency_s = 0.1;
  /// Simulated clocks only: frames that may be in flight at once (handed to the worker, results not applied
  /// yet), 1…kMaxVisionPipelineDepth. 1: a frame that arrives while one is in flight is dropped, so frames are
  /// analysed at most every vision_latency_s. ⌈vision_latency_s × frame rate⌉ + 1 (4 at 0.1 s and 30 Hz)
  /// analyses every frame, each applied vision_latency_s after it was handed over: a camera whose transport
  /// latency is the latency, with a worker faster than the frame rate. A wall clock always keeps one.
  int vision_pipeline_depth = 1;
  /// No new joint state for this many robot periods → hold the last command.
  int hold_after_periods = 3;
  /// No new joint state for this long → fault RobotLost (s).
  double robot_lost_after_s = 0.5;
  /// Wall clock: run the control thread under SCHED_FIFO (priority 20) when the system allows it.
  bool realtime_priority = false;
  /// Samples the recorder keeps (one per tick; the oldest are overwritten beyond this).
  std::size_t recorder_capacity = 200 * 600;
  /// Events the recorder keeps.
  std::size_t event_capacity = 4096;
  /// Run the vision worker at all (false: the loop never looks at images; for manual-only use and tests).
  bool vision = true;

  /// Empty when valid, else a message naming the first option at fault.
  std::string validate() const;
};

/// How the robot watchdog sees the arm.
enum class RobotLink { Waiting, Ok, Hold, Lost };
const char* toString(RobotLink link);

/// The one snapshot the GUI, the CLI and tests read. Copying it allocates only for the path.
struct Telemetry {
  servo::Feedback session;                 ///< state, reason, vertices, path, MPD, task error, RCM, λ
  std::pair<double, double> final_mpd_px{-1.0, 0.0};
  double time_s = 0.0;                     ///< clock time of the last tick
  // Robot.
  RobotLink robot_link = RobotLink::Waiting;
  double joint_state_age_s = 0.0;          ///< since the last new joint state
  JointVector q;                           ///< last measured joint positions
  JointVector q_command;                   ///< last command sent
  double qd_command_norm = 0.0;            ///< ‖q̇ commanded‖ (rad/s), 0 when holding
  bool moving = false;
  double last_moving_time_s = -1.0;
  std::uint64_t commands_sent = 0;
  std::uint64_t commands_refused = 0;      ///< by the robot port
  // Loop.
  double period_s = 0.0;                   ///< the robot's period
  std::uint64_t ticks = 0;
  double mean_period_s = 0.0, max_period_s = 0.0, p99_period_s = 0.0;   ///< clock time between ticks
  std::uint64_t stat_periods = 0;          ///< periods the statistics are over (since resetLoopStats)
  double max_tick_work_s = 0.0;            ///< wall time inside one tick (excluding the wait)
  double mean_tick_work_s = 0.0;
  bool realtime = false;                   ///< running under SCHED_FIFO
  // Vision.
  std::uint64_t frames_seen = 0;           ///< new frames the control thread saw
  std::uint64_t frames_processed = 0;      ///< analysed by the worker
  std::uint64_t frames_dropped = 0;        ///< new frames the worker was too busy for
  double vision_rate_hz = 0.0;             ///< analysed frames per clock second (last second)
  double vision_latency_s = 0.0;           ///< capture → result applied, last frame
  double vision_work_s = 0.0;              ///< wall time of the last analysis
};

/// Called on the control thread at the end of every tick (after the command). Must not block; for
/// scenario ground truth and tests.
using TickObserver = std::function<void(const Telemetry&)>;

class Runtime {
 public:
  /// @p model: the controller's robot (chain to the scope's optical frame); must outlive the runtime.
  /// @throws BackendError if the ports do not match the model (DOF, joint names) or are missing;
  ///         std::invalid_argument for invalid options or session parameters.
  Runtime(const robot::RobotModel& model, const robot::EndoscopeLinks& scope, Backends backends,
          const servo::SessionParams& session_params = {}, const RuntimeOptions& options = {});
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  servo::ServoSession& session();
  const Backends& backends() const;
  const robot::RobotModel& model() const;
  const RuntimeOptions& options() const;
  /// The frames the vision worker may have in flight: options().vision_pipeline_depth on a simulated clock,
  /// one on a wall clock (the worker's own time is the latency there).
  int visionPipelineDepth() const;
  Recorder& recorder();
  Clock& clock();

  /// Starts the threads: the vision worker and, on a wall clock, the control thread. Idempotent.
  void start();
  /// Stops the threads and holds the arm (last command). Idempotent; the destructor calls it.
  void shutdown();
  bool running() const;

  /// Simulated clock: runs the loop on the calling thread until clock().now() ≥ @p time_s.
  /// Wall clock: waits until then (the control thread runs). start() must have been called.
  void runUntil(double time_s);
  void runFor(double duration_s);
  /// Simulated clock: runs ticks until @p done returns true (checked after each tick) or @p timeout_s
  /// passes; wall clock: polls. @return true if done.
  bool runWhile(const std::function<bool(const Telemetry&)>& keep_running, double timeout_s);

  // ---- requests (thread-safe; any thread) ----
  /// The paper's protocol: the trocar is where the scope tip is now (newest joint state), λ = 1.
  servo::Response initialiseRcm();
  /// Teleoperation twist [v; ω] (camera frame) at the clock's time; refresh within the dead-man timeout.
  servo::Response twist(const servo::Vector6d& twist_camera);
  /// Stores the newest frame as a new view, with the joint state of the newest tick.
  servo::Response capture();
  servo::Response execute(int target);
  /// Velocity zero from the next tick. Never blocks on the loop, never refused.
  void stop();
  /// Clears a fault once its cause is gone (RobotLost: a fresh joint state; RCM: back in bound).
  bool clearFault();

  Telemetry telemetry() const;
  /// As telemetry(), into @p out (no allocation when out.session.path has the capacity).
  void telemetry(Telemetry& out) const;
  /// The newest frame with pixels the loop saw (for display; pixels shared). From a camera whose pixels
  /// follow later (CameraPort::latestFrameDeferred, the simulator), the newest the vision worker received.
  bool latestFrame(Frame& frame) const;

  void setTickObserver(TickObserver observer);
  /// Restarts the loop's period and work statistics (applied at the next tick).
  void resetLoopStats();

  /// The tick itself, for benchmarks and allocation tests: one pass of the control loop at the clock's
  /// current time, without waiting. Call only when no control thread runs (simulated clock).
  void tickNow();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pivot::runtime
