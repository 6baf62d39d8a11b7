#include <pivot/servo/session.hpp>
#include <pivot/servo/task_filter.hpp>

#include <pivot/robot/kinematics.hpp>

#include <cmath>
#include <mutex>
#include <optional>
#include <stdexcept>

namespace pivot::servo {

const char* toString(SessionState state) {
  switch (state) {
    case SessionState::Idle: return "idle";
    case SessionState::Manual: return "manual";
    case SessionState::Servoing: return "servoing";
    case SessionState::Converged: return "converged";
    case SessionState::Aborted: return "aborted";
    case SessionState::Fault: return "fault";
  }
  return "unknown";
}

const char* toString(Reason reason) {
  switch (reason) {
    case Reason::None: return "none";
    case Reason::Cancelled: return "cancelled";
    case Reason::HomographyLost: return "homography_lost";
    case Reason::FramesLost: return "frames_lost";
    case Reason::RcmDeviation: return "rcm_deviation";
    case Reason::InvalidJointState: return "invalid_joint_state";
    case Reason::ControllerRefused: return "controller_refused";
    case Reason::UnknownVertex: return "unknown_vertex";
    case Reason::NoPath: return "no_path";
    case Reason::NoCurrentVertex: return "no_current_vertex";
    case Reason::RcmNotInitialised: return "rcm_not_initialised";
    case Reason::FaultActive: return "fault_active";
    case Reason::InvalidRequest: return "invalid_request";
    case Reason::Servoing: return "servoing";
    case Reason::PreprocessingFailed: return "preprocessing_failed";
    case Reason::RobotLost: return "robot_lost";
    case Reason::Diverging: return "diverging";
  }
  return "unknown";
}

const char* describe(Reason reason) {
  switch (reason) {
    case Reason::None: return "";
    case Reason::Cancelled: return "stopped by the operator";
    case Reason::HomographyLost: return "no valid homography to the target view for too long (view lost)";
    case Reason::FramesLost: return "no new camera frames for too long (image signal lost)";
    case Reason::RcmDeviation: return "the endoscope left the trocar: RCM deviation past its bound";
    case Reason::InvalidJointState: return "invalid joint state from the robot (missing, wrong size or not finite)";
    case Reason::ControllerRefused: return "the controller refused every step (predicted RCM or task error past its bound)";
    case Reason::UnknownVertex: return "no such view in the graph";
    case Reason::NoPath: return "no path of views from the current view to the target";
    case Reason::NoCurrentVertex: return "no current view: capture a view first";
    case Reason::RcmNotInitialised: return "the remote centre of motion is not initialised";
    case Reason::FaultActive: return "a fault is active: clear it first";
    case Reason::InvalidRequest: return "invalid request";
    case Reason::Servoing: return "not while servoing: press STOP first";
    case Reason::PreprocessingFailed: return "the frame could not be processed (no field-of-view circle: check the lighting)";
    case Reason::RobotLost: return "no joint state from the robot for too long (robot link lost)";
    case Reason::Diverging: return "the image error grew while servoing towards the view (a wrong estimate?): stopped";
  }
  return "unknown reason";
}

namespace {

vision::TrackerParams trackerParams(const vision::HomographyParams& homography) {
  vision::TrackerParams t;
  t.homography = homography;
  return t;
}

// The controller's parameters with the task rows of the PID gains scaled (SessionParams::task_gain_scale).
control::RcmControllerParams scaledControllerParams(const SessionParams& p) {
  if (!p.task_gain_scale.allFinite() || (p.task_gain_scale.array() <= 0.0).any()) {
    throw std::invalid_argument("invalid servo session parameters: task_gain_scale must be positive");
  }
  control::RcmControllerParams c = p.controller;
  const Eigen::Vector4d row_scale = control::projectionMatrix(c.projection) * p.task_gain_scale;
  c.Kp.head<4>().array() *= row_scale.array();
  c.Ki.head<4>().array() *= row_scale.array();
  c.Kd.head<4>().array() *= row_scale.array();
  return c;
}

/// The session's own checks (ServoSession's constructor): the sub-objects check theirs when built.
std::string sessionChecks(const SessionParams& p) {
  if (!(p.mpd_final_px > 0) || !std::isfinite(p.mpd_final_px)) return "mpd_final_px must be > 0";
  if (!(p.mpd_intermediate_px >= p.mpd_final_px) || !std::isfinite(p.mpd_intermediate_px)) {
    return "mpd_intermediate_px must be >= mpd_final_px";
  }
  if (!(p.hold_after_s > 0) || !std::isfinite(p.hold_after_s)) return "hold_after_s must be > 0";
  if (!(p.abort_after_s >= p.hold_after_s) || !std::isfinite(p.abort_after_s)) return "abort_after_s must be >= hold_after_s";
  if (!(p.rcm_fault_bound_m > 0) || !std::isfinite(p.rcm_fault_bound_m)) return "rcm_fault_bound_m must be > 0";
  if (p.final_confirm_frames < 1) return "final_confirm_frames must be >= 1";
  if (!(p.divergence_rise_px > 0) || !std::isfinite(p.divergence_rise_px)) return "divergence_rise_px must be > 0";
  if (!(p.divergence_ratio >= 1) || !std::isfinite(p.divergence_ratio)) return "divergence_ratio must be >= 1";
  if (p.divergence_frames < 0) return "divergence_frames must be >= 0 (0 = off)";
  if (!(p.manual_twist_timeout_s > 0) || !std::isfinite(p.manual_twist_timeout_s)) return "manual_twist_timeout_s must be > 0";
  if (p.moving_average_length < 1) return "moving_average_length must be >= 1";
  if (!(p.unverified_edge_cost >= 1.0)) return "unverified_edge_cost must be >= 1";
  if (!(p.ventilator_timeout_periods > 0) || !std::isfinite(p.ventilator_timeout_periods)) {
    return "ventilator_timeout_periods must be > 0";
  }
  return "";
}

}  // namespace

std::string validateSessionParams(const SessionParams& p) {
  if (std::string error = sessionChecks(p); !error.empty()) return error;
  if (std::string error = p.controller.validate(); !error.empty()) return "controller." + error;
  if (std::string error = p.trocar_follower.validate(); !error.empty()) return "trocar_follower." + error;
  try {
    BreathingCompensator check(p.breathing_compensation);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

struct ServoSession::Impl {
  Impl(const robot::RobotModel& m, const robot::EndoscopeLinks& s, const vision::CameraModel& camera,
       const SessionParams& p)
      : model(m),
        scope(s),
        params(p),
        controller(m, s, scaledControllerParams(p)),
        preprocessor(camera, p.preprocess),
        estimator(p.homography),
        tracker(trackerParams(p.homography)),
        follower(p.trocar_follower),
        filter(p.moving_average_length),
        compensator(p.breathing_compensation),
        kin(m),
        link_i(m.linkId(s.link_i)),
        link_optical(m.linkId(s.link_optical)) {
    if (const std::string error = sessionChecks(p); !error.empty()) {
      throw std::invalid_argument("invalid servo session parameters: " + error);
    }
    hold_q.setZero(m.nq());
    follower_in.J_i.setZero(6, m.nq());
    follower_in.J_ip1.setZero(6, m.nq());
  }

  const robot::RobotModel& model;
  robot::EndoscopeLinks scope;
  SessionParams params;

  // Guards everything below except the vision objects.
  mutable std::mutex mutex;
  control::RcmController controller;
  // Guards preprocessor (stateful circle tracker) and the heavy per-frame work.
  std::mutex vision_mutex;
  vision::Preprocessor preprocessor;
  vision::HomographyEstimator estimator;
  // Per-frame G against the next view of the path: verified, tracked, refined (docs/method.md
  // §target-tracking); re-targeted when the view or the goal changes.
  vision::TargetTracker tracker;
  std::uint64_t tracker_generation = ~std::uint64_t{0};

  // Trocar following (SessionParams::trocar_following): moves p_trocar; inputs preallocated (no heap).
  control::TrocarFollower follower;
  control::TrocarFollowerInput follower_in;
  control::TrocarFollowerOutput follower_out;

  ViewGraph graph;
  TaskErrorFilter filter;
  // Respiratory compensation (SessionParams::breathing_compensation), fitted over the last view's frames.
  BreathingCompensator compensator;
  VentilatorSync ventilator;
  bool compensating = false;  ///< the last frame's error was compensated
  double final_threshold_px = 0.0;  ///< the final convergence threshold applied to the last frame (Feedback)
  double compensating_since = -1.0;  ///< capture time of the first compensated frame of this goal
  /// The gate's integral (BreathingCompensationParams::gate_integral_gain), added to the servo's input.
  Vector6d gate_offset = Vector6d::Zero();
  Vector6d gate_sum = Vector6d::Zero();  ///< the corrected errors of the current passage through the gate
  int gate_count = 0;
  void clearGateIntegral() {
    gate_offset.setZero();
    gate_sum.setZero();
    gate_count = 0;
  }
  robot::KinematicsData kin;
  robot::LinkId link_i, link_optical;

  SessionState state = SessionState::Idle;
  Reason reason = Reason::None;
  bool rcm_initialised = false;
  Eigen::Vector3d p_trocar = Eigen::Vector3d::Zero();
  int current_vertex = -1;
  int target_vertex = -1;
  std::vector<int> path;
  int path_index = 0;
  std::uint64_t goal_generation = 0;  // changes with every goal and vertex switch
  bool reset_task_pending = false;

  // Per-frame results.
  double mpd_px = -1.0;
  int inliers = 0;
  bool homography_valid = false;
  double last_valid_homography_time = 0.0;
  double last_new_frame_time = 0.0;
  std::uint64_t last_frame_sequence = 0;
  bool have_frame_sequence = false;
  // The divergence watchdog (SessionParams::divergence_*): the goal it watches, the lowest MPD since, and how
  // many consecutive estimates have been past both thresholds.
  std::uint64_t watched_generation = ~std::uint64_t{0};
  double lowest_mpd_px = 0.0;
  int rising_estimates = 0;
  /// Feeds one valid estimate of the current goal to the watchdog; true when the servo is diverging.
  bool diverging(const FrameAnalysis& a) {
    if (a.generation != watched_generation) {  // a new goal (or the next vertex of the path)
      watched_generation = a.generation;
      lowest_mpd_px = a.mpd_px;
      rising_estimates = 0;
      return false;
    }
    lowest_mpd_px = std::min(lowest_mpd_px, a.mpd_px);
    const bool rising = a.mpd_px >= lowest_mpd_px + params.divergence_rise_px &&
                        a.mpd_px >= params.divergence_ratio * lowest_mpd_px;
    rising_estimates = rising ? rising_estimates + 1 : 0;
    return params.divergence_frames > 0 && rising_estimates >= params.divergence_frames;
  }
  int confirm_count = 0;
  /// Mean and standard deviation of the confirming frames' MPDs (sums of x and x², counted by confirm_count).
  struct Moments {
    double sum = 0.0, sum_sq = 0.0;
    void add(double x) { sum += x, sum_sq += x * x; }
    std::pair<double, double> meanStd(int n) const {
      const double mean = sum / n;
      return {mean, std::sqrt(std::max(0.0, sum_sq / n - mean * mean))};
    }
  };
  Moments confirm_mpd, confirm_paper_mpd;
  void clearConfirm() {
    confirm_count = 0;
    confirm_mpd = confirm_paper_mpd = {};
  }
  std::pair<double, double> final_mpd{-1.0, 0.0}, final_paper_mpd{-1.0, 0.0};

  // Manual teleoperation.
  Vector6d manual_twist = Vector6d::Zero();
  double manual_twist_time = -1e300;

  // Control loop.
  double now = 0.0;
  double last_control_time = 0.0;
  bool have_control_time = false;
  double refused_since = -1.0;
  bool holding = false;
  // With trocar following, in Converged and in Manual between keys (released, or the dead-man timed out):
  // the camera's controlled DOF hold (zero twist) while the RCM follows the port, until cancel() (STOP) or
  // a change to any other state.
  bool follow_while_holding = false;
  robot::JointVector hold_q;
  robot::JointVector last_valid_q;
  robot::JointVector last_command_q;
  double rcm_deviation = 0.0;

  /// The ventilator's phase at @p time_s; none without a signal or when it is stale (no cycle onset for
  /// ventilator_timeout_periods periods before now).
  std::optional<double> phaseAt(double time_s) const {
    if (!ventilator.valid || !(ventilator.period_s > 0) || !std::isfinite(ventilator.cycle_start_s)) return {};
    if (now - ventilator.cycle_start_s > params.ventilator_timeout_periods * ventilator.period_s) return {};
    return ventilatorPhase(ventilator.cycle_start_s, ventilator.period_s, time_s);
  }

  void enterState(SessionState s, Reason r) {
    state = s;
    reason = r;
    filter.clear();
    compensator.reset();
    compensating = false;
    compensating_since = -1.0;
    clearGateIntegral();
    reset_task_pending = true;
    clearConfirm();
    if (s != SessionState::Manual) manual_twist.setZero();
    follow_while_holding = (s == SessionState::Converged || s == SessionState::Manual) && params.trocar_following;
  }

  ControlCommand hold(const robot::JointVector& q) {
    if (!holding) {
      hold_q = q;  // latch where the arm is: no drift towards an older set-point
      holding = true;
    }
    ControlCommand cmd;
    cmd.q_command = hold_q;
    cmd.qd_command = robot::JointVector::Zero(model.nq());
    cmd.moving = false;
    last_command_q = cmd.q_command;
    return cmd;
  }

  // Trocar following, docs/method.md §trocar-following: the lateral wall force from the measured external
  // torques (J_cᵀ F = τ_ext at the model's RCM point) moves the RCM target towards the port. Needs
  // forwardKinematics at the measured q (done by controlStep). Without a torque measurement the target holds.
  void followTrocar(const JointState& js, double dt) {
    if (js.external_torque.size() != model.nq()) return;
    if (robot::linkJacobian(model, kin, link_i, follower_in.J_i) != robot::KinematicsStatus::Ok ||
        robot::linkJacobian(model, kin, link_optical, follower_in.J_ip1) != robot::KinematicsStatus::Ok) {
      return;
    }
    follower_in.x_i = kin.linkPose(link_i).translation();
    follower_in.x_ip1 = kin.linkPose(link_optical).translation();
    follower_in.lambda = controller.lambda();
    follower_in.tau_ext = js.external_torque;
    follower_in.dt = dt;
    p_trocar = follower.step(follower_in, follower_out);  // unchanged on invalid input or in the dead band
  }

  // Distance of the trocar from the shaft line through x_i and x_{i+1}: ‖x_trocar − x_RCM‖ with λ the
  // projection of the trocar onto the shaft (eq. lambda with the paper's λ feedback).
  double rcmDeviation() const {
    const Eigen::Vector3d p_i = kin.linkPose(link_i).translation();
    const Eigen::Vector3d p_ip1 = kin.linkPose(link_optical).translation();
    const Eigen::Vector3d d = p_ip1 - p_i;
    const double lambda = std::clamp(d.dot(p_trocar - p_i) / d.squaredNorm(), 0.0, 1.0);
    return (p_trocar - (p_i + lambda * d)).norm();
  }
};

ServoSession::ServoSession(const robot::RobotModel& model, const robot::EndoscopeLinks& scope,
                           const vision::CameraModel& camera, const SessionParams& params)
    : impl_(std::make_unique<Impl>(model, scope, camera, params)) {}

ServoSession::~ServoSession() = default;

const SessionParams& ServoSession::params() const { return impl_->params; }

Response ServoSession::initialiseRcm(const JointState& js) {
  Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  if (s.state == SessionState::Servoing) return {false, Reason::Servoing};
  if (!js.valid || js.position.size() != s.model.nq() || !js.position.allFinite()) {
    return {false, Reason::InvalidJointState};
  }
  if (robot::forwardKinematics(s.model, s.kin, js.position) != robot::KinematicsStatus::Ok) {
    return {false, Reason::InvalidJointState};
  }
  // The paper's protocol: the trocar is where the tip is now, λ = 1.
  s.p_trocar = s.kin.linkPose(s.link_optical).translation();
  s.follower.reset(s.p_trocar);
  s.follower_out = {};
  if (!s.controller.initialise(js.position, 1.0)) return {false, Reason::InvalidJointState};
  s.rcm_initialised = true;
  s.last_valid_q = js.position;
  s.now = js.time_s;
  return {true, Reason::None};
}

Response ServoSession::setManualTwist(const Vector6d& twist_camera, double time_s) {
  Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  if (!twist_camera.allFinite() || !std::isfinite(time_s)) return {false, Reason::InvalidRequest};
  if (s.state == SessionState::Fault) return {false, Reason::FaultActive};
  if (!s.rcm_initialised) return {false, Reason::RcmNotInitialised};
  if (s.state == SessionState::Servoing) return {false, Reason::Servoing};
  if (s.state != SessionState::Manual) {
    s.enterState(SessionState::Manual, Reason::None);
  }
  s.manual_twist = twist_camera;
  s.manual_twist_time = time_s;
  return {true, Reason::None};
}

Response ServoSession::capture(const Frame& frame, const JointState& js) {
  Impl& s = *impl_;
  {
    std::lock_guard lock(s.mutex);
    if (s.state == SessionState::Servoing) return {false, Reason::Servoing};
  }
  if (frame.image.empty()) return {false, Reason::InvalidRequest};
  View view;
  {
    std::lock_guard vision_lock(s.vision_mutex);
    vision::ProcessedFrame processed;
    if (s.preprocessor.process(frame.image, processed) != vision::PreprocessStatus::Ok) {
      return {false, Reason::PreprocessingFailed};
    }
    view.image = processed.image.clone();
    view.K = processed.K;
    view.features = s.estimator.describe(view.image);
  }
  view.joint_positions = js.position;
  view.capture_time_s = frame.time_s;

  // Homographies to every stored view (outside the state lock: the graph only grows under it).
  ViewGraph snapshot = graphSnapshot();
  std::vector<std::pair<int, int>> links;  // (view, inliers)
  for (int id = 0; id < snapshot.numViews(); ++id) {
    const vision::HomographyResult h = s.estimator.estimate(snapshot.view(id).features, view.features);
    if (h.ok() && h.inliers >= s.params.edge_min_inliers) links.emplace_back(id, h.inliers);
  }

  std::lock_guard lock(s.mutex);
  if (s.state == SessionState::Servoing) return {false, Reason::Servoing};
  const int previous = s.current_vertex;
  view.breathing_phase_rad = s.phaseAt(frame.time_s);
  const int id = s.graph.addView(std::move(view));
  for (const auto& [other, n] : links) {
    if (other < id) s.graph.addEdge(other, id, n, 1.0);
  }
  // The paper: the new view is linked to the current vertex (even without a valid homography).
  if (previous >= 0 && !s.graph.hasEdge(previous, id)) s.graph.addEdge(previous, id, 0, s.params.unverified_edge_cost);
  s.current_vertex = id;
  return {true, Reason::None, id};
}

Response ServoSession::execute(int target) {
  Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  if (s.state == SessionState::Fault) return {false, Reason::FaultActive};
  if (!s.rcm_initialised) return {false, Reason::RcmNotInitialised};
  if (!s.graph.hasView(target)) return {false, Reason::UnknownVertex};
  if (s.current_vertex < 0 || !s.graph.hasView(s.current_vertex)) return {false, Reason::NoCurrentVertex};
  std::vector<int> path = s.graph.shortestPath(s.current_vertex, target);
  if (path.empty()) return {false, Reason::NoPath};

  s.path = std::move(path);
  s.path_index = 0;
  s.target_vertex = target;
  ++s.goal_generation;
  s.enterState(SessionState::Servoing, Reason::None);
  s.homography_valid = false;
  s.mpd_px = -1.0;
  s.inliers = 0;
  s.last_valid_homography_time = s.now;
  s.last_new_frame_time = s.now;
  s.refused_since = -1.0;
  s.final_mpd = {-1.0, 0.0};
  s.final_paper_mpd = {-1.0, 0.0};
  return {true, Reason::None, target};
}

void ServoSession::cancel() {
  Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  if (s.state == SessionState::Servoing) {
    s.enterState(SessionState::Aborted, Reason::Cancelled);
  } else if (s.state == SessionState::Manual) {
    s.enterState(SessionState::Idle, Reason::None);
  } else {
    s.manual_twist.setZero();
    s.follow_while_holding = false;  // STOP: exactly zero velocity from the next step, following included
  }
}

bool ServoSession::clearFault() {
  Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  if (s.state != SessionState::Fault) return true;
  if (s.reason == Reason::RcmDeviation && s.rcm_deviation > s.params.rcm_fault_bound_m) return false;
  s.enterState(SessionState::Idle, Reason::None);
  return true;
}

void ServoSession::noteVentilator(const VentilatorSync& sync) {
  Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  if (!sync.valid || !(sync.period_s > 0) || !std::isfinite(sync.period_s) || !std::isfinite(sync.cycle_start_s)) {
    return;  // a malformed signal is ignored; the last good one goes stale on its own
  }
  s.ventilator = sync;
}

void ServoSession::noteFrame(std::uint64_t sequence, double time_s) {
  Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  if (s.have_frame_sequence && sequence == s.last_frame_sequence) return;  // same frame again
  s.have_frame_sequence = true;
  s.last_frame_sequence = sequence;
  s.last_new_frame_time = time_s;
}

void ServoSession::processFrame(const Frame& frame) {
  noteFrame(frame.sequence, frame.time_s);
  applyAnalysis(analyseFrame(frame));
}

AnalysisTarget ServoSession::analysisTarget() const {
  const Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  AnalysisTarget t;
  if (s.state != SessionState::Servoing) return t;
  t.servoing = true;
  t.generation = s.goal_generation;
  t.vertex = s.path[static_cast<std::size_t>(s.path_index)];
  return t;
}

FrameAnalysis ServoSession::analyseFrame(const Frame& frame) { return analyseFrame(frame, analysisTarget()); }

FrameAnalysis ServoSession::analyseFrame(const Frame& frame, const AnalysisTarget& goal) {
  Impl& s = *impl_;
  FrameAnalysis a;
  a.sequence = frame.sequence;
  a.time_s = frame.time_s;
  if (!goal.servoing) return a;
  vision::ViewFeatures target;
  Eigen::Matrix3d K_target = Eigen::Matrix3d::Identity();
  cv::Mat target_image;
  {
    std::lock_guard lock(s.mutex);  // the graph does not grow while servoing
    if (goal.vertex < 0 || goal.vertex >= s.graph.numViews()) return a;
    const View& view = s.graph.view(goal.vertex);
    target = view.features;
    target_image = view.image;
    K_target = view.K;  // K′_target of eq. (h_norm)
    a.generation = goal.generation;
    a.relevant = true;
  }

  // Heavy work without the state lock: the control loop keeps running on the previous task error.
  vision::HomographyResult h;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  if (!frame.image.empty()) {
    std::lock_guard vision_lock(s.vision_mutex);
    vision::ProcessedFrame processed;
    if (s.preprocessor.process(frame.image, processed) == vision::PreprocessStatus::Ok) {
      a.processed_ok = true;
      K = processed.K;
      if (s.tracker_generation != a.generation) {  // a new goal or vertex: track the new target view
        s.tracker_generation = s.tracker.setTarget(target_image, target) ? a.generation : ~std::uint64_t{0};
      }
      h = s.tracker.update(processed.image);
    }
  }
  Vector6d e_t = Vector6d::Zero();
  a.valid = a.processed_ok && h.ok() &&
            control::homographyTaskError(h.G, K, K_target, e_t) == control::TaskStatus::Ok && e_t.allFinite();
  a.inliers = a.processed_ok ? h.inliers : 0;
  // the servo's MPD: refined G over the grid, in the target's processed pixels (docs/method.md §mpd)
  a.mpd_px = h.ok() ? vision::servoMpdPx(h, K, K_target, target_image.size()) : h.servo_mpd_px;
  a.paper_mpd_px = h.ok() ? h.mpd_px : -1.0;  // the paper's, reported
  a.task_error = e_t;
  return a;
}

void ServoSession::applyAnalysis(const FrameAnalysis& a) {
  Impl& s = *impl_;
  if (!a.relevant) return;
  std::lock_guard lock(s.mutex);
  if (s.state != SessionState::Servoing || a.generation != s.goal_generation) return;  // goal changed meanwhile
  s.homography_valid = a.valid;
  if (!a.valid) {
    s.inliers = a.inliers;
    return;  // the watchdog in controlStep decides between hold and abort
  }
  s.last_valid_homography_time = a.time_s;
  s.mpd_px = a.mpd_px;
  s.inliers = a.inliers;
  if (s.diverging(a)) {
    s.enterState(SessionState::Aborted, Reason::Diverging);
    return;
  }

  const bool last = s.path_index + 1 >= static_cast<int>(s.path.size());
  // docs/method.md §respiratory-compensation: on the last view, remove the error's periodic part in the
  // ventilator's phase, relative to the phase at which the view was captured.
  Vector6d e = a.task_error;
  s.compensating = false;
  bool settled = true;  // final convergence may be judged (always without compensation) …
  bool gated_out = false;  // … but not on this frame, which is outside the compensation's gate
  bool gate_timed_out = false;  // the gate has not confirmed in time: the paper's criterion on every frame
  const BreathingCompensationParams& bc = s.params.breathing_compensation;
  if (last && bc.enabled) {
    const View& view = s.graph.view(s.path[static_cast<std::size_t>(s.path_index)]);
    const std::optional<double> phase = s.phaseAt(a.time_s);
    if (phase && view.breathing_phase_rad) {
      s.compensator.add(a.time_s, *phase, s.ventilator.period_s, a.task_error);
      if (s.compensator.ready()) {
        e -= s.compensator.periodic(*phase, *view.breathing_phase_rad);
        s.compensating = true;
        if (s.compensating_since < 0) s.compensating_since = a.time_s;
      }
      const double periods_compensated =
          s.compensating ? (a.time_s - s.compensating_since) / s.ventilator.period_s : 0.0;
      settled = s.compensating && periods_compensated >= bc.settle_periods;
      gate_timed_out =
          bc.gate_timeout_periods > 0 && periods_compensated >= bc.settle_periods + bc.gate_timeout_periods;
      const bool in_gate = s.compensator.inGate(*phase, *view.breathing_phase_rad);
      gated_out = settled && !gate_timed_out && !in_gate;
      if (settled && bc.gate_integral_gain > 0) {
        if (in_gate) {  // one more frame of this passage through the gate
          s.gate_sum += e;
          ++s.gate_count;
        } else if (s.gate_count > 0) {  // the passage is over: its mean corrected error into the offset
          s.gate_offset = (s.gate_offset + bc.gate_integral_gain * s.gate_sum / s.gate_count)
                              .cwiseMax(-bc.max_correction)
                              .cwiseMin(bc.max_correction);
          s.gate_sum.setZero();
          s.gate_count = 0;
        }
      }
    }
  }
  if (last && s.compensating) e += s.gate_offset;
  s.filter.push(e);

  if (!last) {
    if (a.mpd_px < s.params.mpd_intermediate_px) {  // early convergence at intermediate vertices
      s.current_vertex = s.path[static_cast<std::size_t>(s.path_index)];
      ++s.path_index;
      ++s.goal_generation;
      s.filter.clear();
      s.compensator.reset();
      s.compensating_since = -1.0;
      s.clearGateIntegral();
      s.reset_task_pending = true;
      s.clearConfirm();
    }
    return;
  }
  if (gated_out) return;  // neither confirms nor breaks the run of confirming frames
  // On the gate's frames the stricter of the two thresholds (BreathingCompensationParams::mpd_final_px); the
  // paper's on every frame otherwise, the gate's fallback included.
  const double mpd_final_px =
      s.compensating && !gate_timed_out ? std::min(s.params.mpd_final_px, bc.mpd_final_px) : s.params.mpd_final_px;
  s.final_threshold_px = mpd_final_px;
  if (settled && a.mpd_px < mpd_final_px) {
    ++s.confirm_count;
    s.confirm_mpd.add(a.mpd_px);
    s.confirm_paper_mpd.add(a.paper_mpd_px);
  } else {
    s.clearConfirm();
  }
  if (s.confirm_count >= s.params.final_confirm_frames) {
    s.final_mpd = s.confirm_mpd.meanStd(s.confirm_count);
    s.final_paper_mpd = s.confirm_paper_mpd.meanStd(s.confirm_count);
    s.current_vertex = s.target_vertex;
    s.enterState(SessionState::Converged, Reason::None);
  }
}

void ServoSession::raiseFault(Reason reason) {
  Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  if (s.state != SessionState::Fault) s.enterState(SessionState::Fault, reason);
}

ControlCommand ServoSession::controlStep(const JointState& js) {
  Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  const int n = s.model.nq();

  if (!js.valid || js.position.size() != n || !js.position.allFinite() || !std::isfinite(js.time_s)) {
    if (s.state != SessionState::Fault) s.enterState(SessionState::Fault, Reason::InvalidJointState);
    // Where the arm is cannot be known: hold the last position it was sent to (it is already on its way
    // there, so it stops without reversing), else the last valid measurement.
    if (s.last_command_q.size() == n) return s.hold(s.last_command_q);
    return s.hold(s.last_valid_q.size() == n ? s.last_valid_q : robot::JointVector(robot::JointVector::Zero(n)));
  }
  s.last_valid_q = js.position;
  constexpr double dt_nominal = 0.005;  // s, the first step only (no measured period yet)
  double dt = s.have_control_time ? js.time_s - s.last_control_time : dt_nominal;
  s.have_control_time = true;
  s.last_control_time = js.time_s;
  s.now = js.time_s;
  if (!(dt > 0)) dt = dt_nominal;

  if (robot::forwardKinematics(s.model, s.kin, js.position) != robot::KinematicsStatus::Ok) {
    s.enterState(SessionState::Fault, Reason::InvalidJointState);
    return s.hold(js.position);
  }
  if (s.rcm_initialised) {
    s.rcm_deviation = s.rcmDeviation();
    if (s.rcm_deviation > s.params.rcm_fault_bound_m && s.state != SessionState::Fault) {
      s.enterState(SessionState::Fault, Reason::RcmDeviation);
    }
  }

  control::RcmStepInput in;
  in.q = js.position;
  in.p_trocar_world = s.p_trocar;
  in.dt = std::min(dt, s.params.controller.max_dt);

  switch (s.state) {
    case SessionState::Servoing: {
      const double since_frame = s.now - s.last_new_frame_time;
      const double since_valid = s.now - s.last_valid_homography_time;
      // A silent camera also starves the homography, whose last valid time always lags the last frame's by
      // the analysis latency: once it times out while frames have been missing past the hold bound, the
      // cause is the image signal, and that is what the operator is told.
      if (since_frame > s.params.abort_after_s ||
          (since_valid > s.params.abort_after_s && since_frame > s.params.hold_after_s)) {
        s.enterState(SessionState::Aborted, Reason::FramesLost);
        return s.hold(js.position);
      }
      if (since_valid > s.params.abort_after_s) {
        s.enterState(SessionState::Aborted, Reason::HomographyLost);
        return s.hold(js.position);
      }
      // docs/method.md §divergence: no valid homography right after an estimate that rose past the divergence
      // thresholds → hold at once, rather than steer on for hold_after_s on a trend that was leaving the view.
      const bool lost_while_rising = !s.homography_valid && s.rising_estimates > 0;
      if (since_valid > s.params.hold_after_s || since_frame > s.params.hold_after_s || s.filter.empty() ||
          lost_while_rising) {
        s.reset_task_pending = true;  // derivative memory is stale after a hold
        return s.hold(js.position);
      }
      if (s.reset_task_pending) {
        s.controller.resetTaskState();
        s.reset_task_pending = false;
      }
      in.mode = control::RcmMode::Error;
      in.task_camera = s.filter.mean();
      break;
    }
    case SessionState::Manual: {
      const bool fresh = s.now - s.manual_twist_time <= s.params.manual_twist_timeout_s;
      in.mode = control::RcmMode::Velocity;
      if (!fresh || s.manual_twist.isZero(0.0)) {  // dead-man / released keys: the camera holds
        // docs/method.md §trocar-following: with following on, the RCM keeps following the port meanwhile.
        if (!s.follow_while_holding) return s.hold(js.position);
        in.task_camera.setZero();
        break;
      }
      in.task_camera = s.manual_twist;
      break;
    }
    case SessionState::Converged:
      // docs/method.md §trocar-following: converged, the view holds and the RCM keeps following the port.
      if (!s.follow_while_holding) return s.hold(js.position);
      in.mode = control::RcmMode::Velocity;
      in.task_camera.setZero();
      break;
    default:
      return s.hold(js.position);
  }

  if (s.params.trocar_following) {  // the target follows the port while the controller steps
    s.followTrocar(js, in.dt);
    in.p_trocar_world = s.p_trocar;
  }
  control::RcmStepOutput out;
  const control::RcmStatus status = s.controller.step(in, out);
  if (status != control::RcmStatus::Ok) {
    if (s.refused_since < 0) s.refused_since = s.now;
    if (s.state == SessionState::Servoing && s.now - s.refused_since > s.params.refused_steps_abort_s) {
      s.enterState(SessionState::Aborted, Reason::ControllerRefused);
    }
    return s.hold(js.position);
  }
  s.refused_since = -1.0;
  s.holding = false;
  ControlCommand cmd;
  cmd.q_command = out.q_command;
  cmd.qd_command = out.qd;
  cmd.moving = true;
  s.last_command_q = cmd.q_command;
  return cmd;
}

Feedback ServoSession::feedback() const {
  Feedback f;
  feedback(f);
  return f;
}

void ServoSession::feedback(Feedback& f) const {
  const Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  f.state = s.state;
  f.reason = s.reason;
  f.current_vertex = s.current_vertex;
  f.target_vertex = s.target_vertex;
  f.path = s.path;
  f.path_index = s.path_index;
  f.mpd_px = s.mpd_px;
  f.mpd_frame_time_s = s.mpd_px >= 0 ? s.last_valid_homography_time : -1.0;
  f.inliers = s.inliers;
  f.homography_valid = s.homography_valid;
  f.task_error = s.filter.mean();
  f.rcm_deviation_m = s.rcm_deviation;
  f.p_trocar_world = s.p_trocar;
  f.trocar_lateral_force_world = s.follower_out.lateral_force_world;
  f.lambda = s.controller.lambda();
  f.time_s = s.now;
  f.rcm_initialised = s.rcm_initialised;
  f.breathing_compensating = s.compensating;
  f.mpd_final_px = s.final_threshold_px > 0 ? s.final_threshold_px : s.params.mpd_final_px;
}

std::pair<double, double> ServoSession::finalMpd() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->final_mpd;
}

std::pair<double, double> ServoSession::finalPaperMpd() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->final_paper_mpd;
}

ViewGraph ServoSession::graphSnapshot() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->graph;
}

bool ServoSession::annotateView(int id, const Eigen::Isometry3d& camera_world, const Eigen::Isometry3d& camera_phantom) {
  Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  if (!s.graph.hasView(id)) return false;
  s.graph.setGroundTruth(id, camera_world, camera_phantom);
  return true;
}

Response ServoSession::replaceGraph(ViewGraph graph) {
  Impl& s = *impl_;
  std::lock_guard lock(s.mutex);
  if (s.state == SessionState::Servoing) return {false, Reason::Servoing};
  s.graph = std::move(graph);
  s.current_vertex = -1;
  s.target_vertex = -1;
  s.path.clear();
  s.path_index = 0;
  return {true, Reason::None};
}

}  // namespace pivot::servo
