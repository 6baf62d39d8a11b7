#pragma once
/// @file
/// The servo session: the surgeon's workflow of the paper (§Processing Pipeline) as a state machine.
///
///   idle ──(twist)──▶ manual ──(execute)──▶ servoing ──▶ converged
///     ▲                  ▲                      │ ├──▶ aborted (reason)   e.g. cancel, homography lost 3 s
///     └──────────────────┴──────────────────────┘ └──▶ fault (reason)     RCM deviation past bound, bad joint state
///
/// Threads: processFrame() (camera rate, heavy vision) and controlStep() (control rate, 200 Hz) may run
/// on different threads; every public method is thread-safe. controlStep() never waits for vision.
///
/// Usage (simulated or real):
///   ServoSession session(model, scope, camera_model, params);
///   session.initialiseRcm(robot.readJointState());            // trocar := tip, λ = 1 (paper protocol)
///   session.setManualTwist(twist_camera);                     // drive, insert, look around
///   session.capture(frame);                                   // vertex 0 = root, then more views
///   session.execute(target_id);                               // Dijkstra path, servo along it
///   loop: session.processFrame(camera.latest()); cmd = session.controlStep(robot.readJointState());
///         robot.commandJointPositions(cmd.q_command);

#include <pivot/control/rcm_controller.hpp>
#include <pivot/control/trocar_follower.hpp>
#include <pivot/robot/endoscope.hpp>
#include <pivot/servo/breathing_compensator.hpp>
#include <pivot/servo/ports.hpp>
#include <pivot/servo/view_graph.hpp>
#include <pivot/vision/camera_model.hpp>
#include <pivot/vision/homography.hpp>
#include <pivot/vision/preprocess.hpp>
#include <pivot/vision/target_tracker.hpp>

#include <Eigen/Core>

#include <memory>
#include <utility>
#include <string>
#include <vector>

namespace pivot::servo {

using Vector6d = Eigen::Matrix<double, 6, 1>;

enum class SessionState { Idle, Manual, Servoing, Converged, Aborted, Fault };
const char* toString(SessionState state);

/// Why a session stopped (aborted or fault) or why a request was refused.
enum class Reason {
  None = 0,
  Cancelled,              ///< cancel() / STOP
  HomographyLost,         ///< no valid homography for abort_after_s
  FramesLost,             ///< no new camera frame for abort_after_s
  RcmDeviation,           ///< RCM deviation past its bound → fault
  InvalidJointState,      ///< NaN/Inf/invalid joint state → fault
  ControllerRefused,      ///< the controller refused a step (predicted RCM or task error past bound)
  UnknownVertex,          ///< goal names a vertex that does not exist
  NoPath,                 ///< no path from the current vertex to the goal
  NoCurrentVertex,        ///< nothing captured yet / current vertex unknown
  RcmNotInitialised,      ///< initialiseRcm() not called
  FaultActive,            ///< a fault must be cleared first
  InvalidRequest,         ///< malformed input (non-finite twist, empty frame, …)
  Servoing,               ///< a valid request that must wait until the servo stops (twist, capture, …)
  PreprocessingFailed,    ///< capture refused: no field-of-view circle / bad frame
  RobotLost,              ///< no joint state from the robot for too long (link lost) → fault
  Diverging,              ///< the servo's MPD grew while servoing towards one view (SessionParams::divergence_*)
};
/// The reason in words, for logs and the GUI.
const char* describe(Reason reason);
/// A short machine-readable code: "cancelled", "homography_lost", … ("none" for Reason::None).
const char* toString(Reason reason);

/// A snapshot for feedback (GUI, logs, metrics).
struct Feedback {
  SessionState state = SessionState::Idle;
  Reason reason = Reason::None;
  int current_vertex = -1;
  int target_vertex = -1;
  std::vector<int> path;      ///< remaining path, path[path_index] is the vertex being servoed to
  int path_index = 0;
  double mpd_px = -1.0;       ///< latest MPD to the next vertex; −1 when none
  /// Capture time of the frame that mpd_px is from (the session's clock, s); −1 when none. It lags time_s by the
  /// image latency: compare mpd_px with the world at this time, not at time_s.
  double mpd_frame_time_s = -1.0;
  int inliers = 0;
  bool homography_valid = false;
  Vector6d task_error = Vector6d::Zero();      ///< filtered e_t' = [e_v; e_ω], camera frame
  double rcm_deviation_m = 0.0;                ///< ‖x_trocar − x_RCM‖ at the last control step (the model's)
  Eigen::Vector3d p_trocar_world = Eigen::Vector3d::Zero();  ///< the RCM target x_trocar (moves with trocar following)
  /// Trocar following's filtered lateral force estimate (N, world frame; TrocarFollowerOutput); zero when off.
  Eigen::Vector3d trocar_lateral_force_world = Eigen::Vector3d::Zero();
  double lambda = 1.0;
  double time_s = 0.0;
  bool rcm_initialised = false;
  /// The last frame's task error was respiratory-compensated (docs/method.md §respiratory-compensation).
  bool breathing_compensating = false;
  /// The final convergence threshold on the last analysed frame (px): SessionParams::mpd_final_px, or while the
  /// compensation's gate judges, the stricter BreathingCompensationParams::mpd_final_px.
  double mpd_final_px = 0.0;
};

/// Result of a request (capture, execute, twist): accepted, or refused with a reason; a refused request
/// changes nothing.
struct Response {
  bool accepted = false;
  Reason reason = Reason::None;
  int vertex = -1;  ///< capture: the new vertex id
  explicit operator bool() const { return accepted; }
};

/// What the control step asks of the arm.
/// Joint vectors are inline (robot::JointVector): returning a command never allocates.
struct ControlCommand {
  robot::JointVector q_command;   ///< next joint positions (= measured q when holding still)
  robot::JointVector qd_command;  ///< commanded joint velocity (exactly zero when holding still)
  bool moving = false;
};

/// The goal of a frame's analysis (ServoSession::analysisTarget): copied by value, no allocation.
struct AnalysisTarget {
  bool servoing = false;         ///< false: nothing to analyse for (the analysis is not relevant)
  std::uint64_t generation = 0;  ///< the goal/vertex generation
  int vertex = -1;               ///< the view it tracks
};

/// The result of the heavy, camera-rate half of processFrame (analyseFrame), applied to the session by
/// the light half (applyAnalysis). The runtime runs the first on its vision worker and the second on the
/// control thread, so the session's state changes only at control ticks (deterministic on simulated time).
struct FrameAnalysis {
  std::uint64_t sequence = 0;     ///< the frame's
  double time_s = 0.0;            ///< the frame's capture time
  std::uint64_t generation = 0;   ///< the goal/vertex it was computed for; stale results are dropped
  bool relevant = false;          ///< false: not servoing when analysed (nothing to apply)
  bool processed_ok = false;      ///< preprocessing succeeded
  bool valid = false;             ///< a usable homography and task error
  int inliers = 0;
  double mpd_px = -1.0;            ///< the servo's MPD (refined G over the grid, docs/method.md §mpd)
  double paper_mpd_px = -1.0;      ///< the paper's MPD over the correspondences' inliers (reported only)
  Vector6d task_error = Vector6d::Zero();  ///< e_t' of this frame (unfiltered)
};

/// Every parameter of the session, named as in the paper where it has one. Defaults are the paper's.
struct SessionParams {
  control::RcmControllerParams controller;   ///< gains, damping, bounds (eq. pid); the paper's by default
  /// Scale on the task rows of Kp, Ki, Kd when servoing on images, per camera DOF [v_x v_y v_z ω_x ω_y ω_z]
  /// (mapped through the projection). Why not 1: the paper's gains were tuned on a loop whose trajectory
  /// controller realised only ≈ 0.13 of each step (docs/method.md §D9); applied at full strength through a
  /// 30 Hz camera, the 10-frame moving average and 0.1–0.15 s of image latency they oscillate and diverge
  /// (tested with `pivot scenario --vision-latency`). e_ω = vee(H − Hᵀ) ≈ 2θ doubles the rotation gain and
  /// e_v ≈ t/d makes the translation gain grow as the scope nears the tissue, hence the smaller v scale.
  Vector6d task_gain_scale = (Vector6d() << 0.15, 0.15, 0.15, 0.5, 0.5, 0.5).finished();
  vision::PreprocessParams preprocess;       ///< undistort → circle → crop → rescale (§Processing Pipeline)
  vision::HomographyParams homography;       ///< detector, ratio test, robust estimation
  int moving_average_length = 10;            ///< task-error filter, frames (paper: 10)
  double mpd_intermediate_px = 5.0;          ///< early convergence at intermediate vertices (paper: 5 px)
  /// Final convergence on the servo's MPD (refined G, docs/method.md §mpd, §D20). Paper: 1.5 px (on its
  /// feature MPD). 1.0 px gives final MPDs ≤ 1 px in the LBR scenarios but leaves the UR5e chasing the
  /// breathing above 1.5 px in the realistic world (§D20).
  double mpd_final_px = 1.5;
  double hold_after_s = 0.5;                 ///< no valid homography this long → hold still
  double abort_after_s = 3.0;                ///< … this long → abort
  double rcm_fault_bound_m = 0.005;          ///< measured RCM deviation past this → fault
  int edge_min_inliers = 25;                 ///< a homography with this many inliers links two views (cost 1)
  /// Dijkstra cost of the paper's capture-order edge when no homography verifies it: such an edge is used
  /// only when no verified path exists (the authors' unconditional edges made the servo fail, docs/method.md §D21).
  double unverified_edge_cost = 100.0;
  double manual_twist_timeout_s = 0.2;       ///< dead-man: a manual twist not refreshed this long → zero
  int final_confirm_frames = 5;              ///< consecutive frames below mpd_final_px to converge
  double refused_steps_abort_s = 0.5;        ///< controller refusing every step this long → abort
  /// Divergence watchdog (docs/method.md §divergence): servoing towards one view, the servo's MPD on
  /// `divergence_frames` consecutive valid estimates at least `divergence_rise_px` above and `divergence_ratio`
  /// times its lowest since that view became the goal → abort (zero velocity), Reason::Diverging. A servo that
  /// follows a wrong estimate drives the camera away from the view until the view is lost; this stops it first.
  /// The abort is off by default (0 frames): a servo oscillating under a long image latency (0.2 s) raises its MPD
  /// by 20–34 px and still converges, and these thresholds would stop it. 2 is the setting tested in closed loop.
  /// Always on: no valid homography right after an estimate past both thresholds holds at once (controlStep).
  double divergence_rise_px = 12.0;
  double divergence_ratio = 1.15;
  int divergence_frames = 0;
  /// Trocar following (beyond the paper, docs/method.md §trocar-following): at every controller step the
  /// RCM target x_trocar moves towards the patient's port, estimated from JointState::external_torque and
  /// the model's Jacobians at the RCM point. Off by default: the paper's fixed RCM, and on a real arm the
  /// external-torque estimate also carries the scope's payload and friction errors, which must be
  /// identified before the target may move on it. When on, a converged session, and a paused
  /// teleoperation (keys released or the dead-man timed out), keep stepping the controller with zero camera
  /// twist so that the RCM follows the port while the view holds, until cancel() (STOP gives exactly zero
  /// velocity) or a new request.
  bool trocar_following = false;
  control::TrocarFollowerParams trocar_follower;  ///< admittance, dead band, limits of the following
  /// Respiratory compensation (beyond the paper, docs/method.md §respiratory-compensation): on the last view
  /// of a path, the periodic part of the task error in the ventilator's phase is fitted and removed, so
  /// that the servo brings the camera to where the view was captured. Needs noteVentilator() and a view
  /// captured with a ventilator signal; otherwise the paper's servo. Off by default.
  BreathingCompensationParams breathing_compensation;
  /// A ventilator signal older than this many periods is stale: no phase, no compensation.
  double ventilator_timeout_periods = 2.0;
};

/// Empty when @p params is valid, else the first problem: the session's own checks (thresholds, timeouts,
/// filter length), the controller's (RcmControllerParams::validate), the trocar follower's and the
/// breathing compensation's. ServoSession refuses parameters for which this is not empty.
std::string validateSessionParams(const SessionParams& params);

class ServoSession {
 public:
  /// @param model   chain world → optical frame of @p scope (the controller's robot)
  /// @param camera  the endoscope camera's calibration (raw frames are undistorted with it)
  ServoSession(const robot::RobotModel& model, const robot::EndoscopeLinks& scope,
               const vision::CameraModel& camera, const SessionParams& params = {});
  ~ServoSession();
  ServoSession(const ServoSession&) = delete;
  ServoSession& operator=(const ServoSession&) = delete;

  /// The paper's protocol: the trocar is where the scope tip is now, λ = 1.
  Response initialiseRcm(const JointState& state);

  /// Teleoperation twist [v; ω] in the camera frame; only the 4 controllable DOF of the projection are
  /// used. Enters manual (from idle, manual, converged, aborted); refused while servoing or in fault.
  /// Must be refreshed within manual_twist_timeout_s or the motion stops (dead-man).
  Response setManualTwist(const Vector6d& twist_camera, double time_s);

  /// Processes @p frame and stores it as a new vertex, linked to the current vertex and to every view it
  /// has a valid homography with. The new vertex becomes current.
  Response capture(const Frame& frame, const JointState& state);
  /// Final MPD statistics of the last converged goal: mean and std of the MPD over the frames that
  /// confirmed final convergence (SessionParams::final_confirm_frames). {-1, 0} when none.
  std::pair<double, double> finalMpd() const;
  /// The paper's MPD (over the inliers, FrameAnalysis::paper_mpd_px) on the same confirming frames.
  std::pair<double, double> finalPaperMpd() const;

  /// Servo along the shortest path from the current vertex to @p target.
  Response execute(int target);

  /// Stops: velocity zero from the next control step, state aborted (reason Cancelled) if servoing,
  /// idle if manual; converged stays converged (and stops following the trocar).
  void cancel();

  /// Clears a fault once the cause is gone (operator acknowledgement). Returns false if still faulty.
  bool clearFault();

  /// Camera-rate work: homography from the live image to the next vertex, task error, filter, convergence.
  /// Equivalent to applyAnalysis(analyseFrame(frame)) after noteFrame(frame).
  void processFrame(const Frame& frame);
  /// The ventilator's latest synchronisation (VentilatorSync). Frames and captures are given their phase
  /// from it. Cheap; never allocates.
  void noteVentilator(const VentilatorSync& sync);
  /// A new frame arrived (camera alive): feeds the FramesLost watchdog. Cheap; never allocates.
  void noteFrame(std::uint64_t sequence, double time_s);
  /// The heavy half: preprocessing, homography to the next vertex, task error. Changes no session state
  /// (only the vision layer's own trackers). Thread-safe; may run concurrently with controlStep.
  /// Works towards the session's goal at the call (analysisTarget()).
  FrameAnalysis analyseFrame(const Frame& frame);
  /// The same towards @p target, the goal when the frame was handed over: a frame analysed later on another
  /// thread, while the results of earlier frames change the goal, is analysed for the goal of its hand-off
  /// (the runtime's frames in flight; deterministic on simulated time). Frames must come in capture order.
  FrameAnalysis analyseFrame(const Frame& frame, const AnalysisTarget& target);
  /// The goal a frame arriving now is analysed for. Cheap; never allocates.
  AnalysisTarget analysisTarget() const;
  /// The light half: filter, early/final convergence, vertex switches. Drops a result computed for another
  /// goal or vertex. Never allocates.
  void applyAnalysis(const FrameAnalysis& analysis);
  /// Enters fault with @p reason (e.g. Reason::RobotLost from the runtime's robot watchdog): motion stops
  /// from the next control step. A fault already active keeps its reason.
  void raiseFault(Reason reason);

  /// Control-rate work: one controller step on the latest task error (or manual twist), watchdogs.
  /// Holding still (idle, converged, aborted, fault, watchdog hold) returns q_command = measured q and
  /// qd_command = 0.
  ControlCommand controlStep(const JointState& state);

  Feedback feedback() const;
  /// As feedback(), into @p out (no allocation when out.path has the capacity).
  void feedback(Feedback& out) const;
  /// A copy of the view graph (cheap: images and descriptors are shared, reference-counted cv::Mat).
  ViewGraph graphSnapshot() const;
  /// Evaluation only: attaches simulator ground truth to a stored view (not used by the servo).
  bool annotateView(int id, const Eigen::Isometry3d& camera_world, const Eigen::Isometry3d& camera_phantom);
  /// Replaces the graph (e.g. loaded from disk); refused while servoing. The current vertex becomes −1.
  Response replaceGraph(ViewGraph graph);
  const SessionParams& params() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pivot::servo
