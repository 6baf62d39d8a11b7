#include "scenario.hpp"

#include "evaluation.hpp"
#include "plot.hpp"

#include <pivot/robot/endoscope.hpp>
#include <pivot/runtime/runtime.hpp>
#include <pivot/sim/backend.hpp>
#include <pivot/servo/session_config.hpp>
#include <pivot/sim/conditions.hpp>
#include <pivot/vision/target_tracker.hpp>
#include <pivot/vision/camera_model.hpp>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>

namespace pivot::scenario {
namespace fs = std::filesystem;
using servo::SessionState;
using servo::Vector6d;

const char* name(Kind kind) {
  switch (kind) {
    case Kind::AnyToAny: return "any-to-any";
    case Kind::ToolMotion: return "tool-motion";
    case Kind::RepositionCw: return "reposition-cw";
    case Kind::RepositionCcw: return "reposition-ccw";
    case Kind::RepositionTilt: return "reposition-tilt";
  }
  return "unknown";
}

std::vector<Kind> allKinds() {
  return {Kind::AnyToAny, Kind::ToolMotion, Kind::RepositionCw, Kind::RepositionCcw, Kind::RepositionTilt};
}

Kind kindFromName(const std::string& text) {
  for (Kind k : allKinds()) {
    if (text == name(k)) return k;
  }
  throw std::invalid_argument("unknown scenario '" + text +
                              "' (any-to-any, tool-motion, reposition-cw, reposition-ccw, reposition-tilt, all)");
}

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// Scripted teleoperation, as a surgeon would drive with the GUI's keys (camera frame, P_b DOF).
struct Move {
  double vz = 0, wx = 0, wy = 0, wz = 0;  // m/s, rad/s
  double duration_s = 0;
};

Vector6d twistOf(const Move& m) {
  Vector6d t = Vector6d::Zero();
  t << 0, 0, m.vz, m.wx, m.wy, m.wz;
  return t;
}

double angleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

// max, mean and standard deviation of @p values (all 0 when empty).
struct Stats {
  double max = 0, mean = 0, std = 0;
};
Stats statsOf(const std::vector<double>& values) {
  Stats st;
  if (values.empty()) return st;
  double sum = 0, sum_sq = 0;
  st.max = values.front();
  for (double v : values) {
    sum += v;
    sum_sq += v * v;
    st.max = std::max(st.max, v);
  }
  const double n = static_cast<double>(values.size());
  st.mean = sum / n;
  st.std = std::sqrt(std::max(0.0, sum_sq / n - st.mean * st.mean));
  return st;
}

double median(std::vector<double> v) {
  if (v.empty()) return -1.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (v.size() % 2 == 1) return *mid;
  return 0.5 * (*mid + *std::max_element(v.begin(), mid));
}

// The camera's distance from the pose that gives a view whose camera, relative to the tissue it shows, is
// @p camera_in_tissue: that tissue placed where it is in @p truth (it breathes and is repositioned).
double tipDeviation(const runtime::WorldTruth& truth, const Eigen::Isometry3d& camera_in_tissue) {
  return (truth.T_world_camera.translation() - (truth.T_world_tissue * camera_in_tissue).translation()).norm();
}

// The world's conditions as the simulator builds them (for the breathing period).
sim::Conditions conditionsOf(const Options& o, const std::vector<std::string>& overrides) {
  sim::Conditions c = sim::loadConditions(o.conditions);
  for (const std::string& a : overrides) sim::applyConditionOverride(c, a);
  return c;
}

// The seed's draws of what the simulator does not draw itself (Options::seed).
std::vector<std::string> seededOverrides(const Options& o) {
  std::mt19937_64 rng(o.seed ^ 0x9e3779b97f4a7c15ULL);
  std::uniform_real_distribution<double> phase(0.0, 2.0 * std::numbers::pi);
  std::vector<std::string> overrides{"patient.breathing_phase_rad=" + std::to_string(phase(rng))};
  overrides.insert(overrides.end(), o.condition_overrides.begin(), o.condition_overrides.end());  // the user's win
  return overrides;
}

std::string fixed(double v, int precision = 6) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(precision);
  s << v;
  return s.str();
}

// The protocol, scripted through the runtime's requests and the world's scene controls — what a surgeon and
// an assistant do at the GUI. The runtime runs on the simulator's clock, so every number is deterministic.
class Runner {
 public:
  Runner(Kind kind, const Options& options)
      : kind_(kind),
        options_(options),
        model_(robot::loadEndoscopeRobot(options.urdf_path.empty() ? robot::defaultUrdfPath() : options.urdf_path,
                                         robot::tiltEndoscope())),
        runtime_(model_, robot::tiltEndoscope(), makeBackends(options, model_), sessionParams(options), runtimeOptions(options)),
        world_(*runtime_.backends().world),
        jitter_rng_(options.seed) {
    const sim::Conditions c = conditionsOf(options, seededOverrides(options));
    const bool breathing = c.patient.breathing_rate_per_min > 0 &&
                           (c.patient.port_amplitude_m > 0 || c.patient.organ_amplitude_m > 0);
    breath_period_s_ = breathing ? 60.0 / c.patient.breathing_rate_per_min : 0.0;
    patient_ = c.patient;
  }

  Metrics run() {
    const auto wall_start = std::chrono::steady_clock::now();
    Metrics m;
    m.scenario = name(kind_);
    m.seed = options_.seed;
    m.conditions = options_.conditions;
    m.trocar_following = runtime_.session().params().trocar_following;
    m.breathing_compensation = runtime_.session().params().breathing_compensation.enabled;
    m.servo_params_yaml = servo::toYaml(runtime_.session().params());
    m.breath_period_s = breath_period_s_;
    runtime_.start();

    // The paper's protocol: the robot holds the scope tip at the trocar, λ = 1 …
    runtime_.runFor(0.05);
    if (const servo::Response r = runtime_.initialiseRcm(); !r) {
      throw std::runtime_error(std::string("RCM initialisation refused: ") + servo::describe(r.reason));
    }
    say("RCM initialised at the trocar (lambda = 1)");
    // … the user drives the scope through the trocar into the phantom …
    drive({.vz = 0.02, .duration_s = 3.5});
    // … and builds the graph of the four clinically relevant views.
    const int overview = capture("overview (root)");
    drive({.wx = 0.06, .wy = -0.05, .duration_s = 2.0});
    drive({.vz = 0.012, .duration_s = 2.0});
    const int close_up_a = capture("close-up A");
    drive({.wx = -0.05, .wz = 0.08, .duration_s = 1.6});
    capture("close-up B (further examination)");
    drive({.vz = -0.025, .duration_s = 2.0});
    drive({.wx = -0.05, .wy = 0.12, .duration_s = 2.5});
    capture("tool-insertion area");  // the current view when the servo starts

    int target = overview;
    switch (kind_) {
      case Kind::AnyToAny:
        target = close_up_a;
        break;
      case Kind::ToolMotion:
        startInstruments();
        target = overview;
        break;
      case Kind::RepositionCw:
      case Kind::RepositionCcw:
      case Kind::RepositionTilt: {
        say("returning to the overview before repositioning");
        const ServoOutcome back = servo(overview, false);
        if (back.state != SessionState::Converged) {
          m.failure = "return to the overview failed: " + failureOf(back);
        }
        double rotation = 0.0, tilt = 0.0;
        if (kind_ == Kind::RepositionCw) rotation = -15.0 * kDeg;  // clockwise seen from above
        if (kind_ == Kind::RepositionCcw) rotation = 10.0 * kDeg;
        if (kind_ == Kind::RepositionTilt) tilt = 5.0 * kDeg;
        act("phantom", "move_to " + fixed(rotation, 12) + " " + fixed(tilt, 12) + " 2.0");
        hold(2.2);
        say("phantom repositioned");
        target = overview;
        break;
      }
    }

    world_.resetLimitViolations();
    snapshot("servo_start.png");
    const ServoOutcome outcome = servo(target, true);
    snapshot("servo_end.png");
    m.limit_violations = world_.limitViolations().total();

    // Metrics, as in the paper.
    const servo::ViewGraph graph = runtime_.session().graphSnapshot();
    const servo::View& goal = graph.view(target);
    const runtime::WorldTruth end = world_.truth();
    if (!goal.ground_truth_camera_phantom) throw std::runtime_error("the target view has no ground truth");
    if (outcome.state == SessionState::Converged && !samples_.empty()) {
      // The sample nearest the capture of the frame whose analysis converged (applied a vision latency later).
      const double t_image = outcome.duration_s - options_.vision_latency_s;
      const auto nearest = std::min_element(samples_.begin(), samples_.end(), [&](const Sample& a, const Sample& b) {
        return std::abs(a.time_s - t_image) < std::abs(b.time_s - t_image);
      });
      if (nearest->tip_deviation_m >= 0) m.tip_deviation_image_mm = 1e3 * nearest->tip_deviation_m;
    }
    m.tip_deviation_mm = 1e3 * tipDeviation(end, *goal.ground_truth_camera_phantom);
    const Eigen::VectorXd dq_deg = (end.q - goal.joint_positions).cwiseAbs() / kDeg;
    m.joint_deviation_mean_deg = dq_deg.mean();
    m.joint_deviation_std_deg = std::sqrt((dq_deg.array() - dq_deg.mean()).square().mean());
    m.camera_motion_mm = 1e3 * (end.T_world_camera.translation() - outcome.start_camera.translation()).norm();
    m.camera_rotation_deg = angleBetween(outcome.start_camera.linear(), end.T_world_camera.linear()) / kDeg;
    m.execution_time_s = outcome.duration_s;
    m.path_length = static_cast<int>(outcome.path.size());
    std::tie(m.final_mpd_mean_px, m.final_mpd_std_px) = runtime_.session().finalMpd();
    std::tie(m.final_paper_mpd_mean_px, m.final_paper_mpd_std_px) = runtime_.session().finalPaperMpd();
    std::vector<double> model_mm, true_mm, force_n;
    for (const Sample& s : samples_) {
      model_mm.push_back(1e3 * s.rcm_deviation_m);
      true_mm.push_back(1e3 * s.rcm_deviation_true_m);
      force_n.push_back(s.wall_force_n);
    }
    const Stats model_rcm = statsOf(model_mm), true_rcm = statsOf(true_mm), force = statsOf(force_n);
    std::tie(m.rcm_max_mm, m.rcm_mean_mm, m.rcm_std_mm) = std::tuple(model_rcm.max, model_rcm.mean, model_rcm.std);
    std::tie(m.rcm_true_max_mm, m.rcm_true_mean_mm, m.rcm_true_std_mm) = std::tuple(true_rcm.max, true_rcm.mean, true_rcm.std);
    m.rcm_p95_mm = samples_.empty() ? 0.0 : evaluation::percentile(model_mm, 95.0);
    m.rcm_true_p95_mm = samples_.empty() ? 0.0 : evaluation::percentile(true_mm, 95.0);
    m.wall_force_max_n = force.max;
    m.wall_force_mean_n = force.mean;
    if (outcome.state == SessionState::Converged && breath_period_s_ > 0) {
      const std::vector<double> mpd = mpdOverOneBreath(goal, m.tip_deviation_phase_mm);
      m.final_mpd_breath_frames = static_cast<int>(mpd.size());
      if (!mpd.empty()) {
        m.final_mpd_breath_median_px = median(mpd);
        m.final_mpd_breath_max_px = *std::max_element(mpd.begin(), mpd.end());
      }
    }
    m.vertex_switch_times_s = switch_times_;
    m.samples = std::move(samples_);
    m.earlier_samples = std::move(earlier_samples_);
    m.snapshots = std::move(snapshots_);
    m.graph = std::make_shared<servo::ViewGraph>(graph);
    m.simulated_time_s = runtime_.clock().now();
    if (const std::string why = failureOf(outcome); !why.empty()) m.failure = m.failure.empty() ? why : m.failure + "; then " + why;
    m.success = outcome.state == SessionState::Converged && m.limit_violations == 0 && m.failure.empty();
    m.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
    say(std::string(m.success ? "converged" : "FAILED: " + m.failure) + " in " + std::to_string(m.execution_time_s) +
        " s, tip deviation " + std::to_string(m.tip_deviation_mm) + " mm");
    events_ = runtime_.recorder().events();
    runtime_.shutdown();
    return m;
  }

  const std::vector<runtime::RecordEvent>& events() const { return events_; }

 private:
  struct ServoOutcome {
    SessionState state = SessionState::Idle;
    servo::Reason reason = servo::Reason::None;
    double duration_s = 0;
    std::vector<int> path;
    Eigen::Isometry3d start_camera = Eigen::Isometry3d::Identity();
    bool timed_out = false;   ///< still servoing at servo_timeout_s (then stopped)
    double last_mpd_px = -1;  ///< the servo's MPD when it ended
  };

  // Why a servo did not converge, in words ("" when it did).
  std::string failureOf(const ServoOutcome& outcome) {
    if (outcome.timed_out) {
      return "no convergence within " + fmt(options_.servo_timeout_s) + " s (stopped; MPD " + fmt(outcome.last_mpd_px) +
             " px, final convergence needs < " + fmt(runtime_.session().feedback().mpd_final_px) + " px on " +
             std::to_string(runtime_.session().params().final_confirm_frames) + " frames)";
    }
    if (outcome.state != SessionState::Converged) {
      return std::string("servo ended ") + servo::toString(outcome.state) +
             (outcome.reason != servo::Reason::None ? std::string(": ") + servo::describe(outcome.reason) : "");
    }
    return "";
  }

  static runtime::Backends makeBackends(const Options& o, const robot::RobotModel& model) {
    runtime::BackendRequest request;
    request.robot = "sim";
    request.model = &model;
    request.urdf_path = o.urdf_path.empty() ? robot::defaultUrdfPath() : o.urdf_path;
    request.scope = "tilt";
    request.options["seed"] = std::to_string(o.seed);
    request.options["texture_seed"] = std::to_string(6 + o.seed);  // seed 1: texture 7, the simulator's default
    request.options["conditions"] = o.conditions;
    std::string overrides;
    for (const std::string& a : seededOverrides(o)) overrides += (overrides.empty() ? "" : ";") + a;
    if (!overrides.empty()) request.options["condition_overrides"] = overrides;
    runtime::Backends b;
    if (o.make_backends) {
      b = o.make_backends(request);
    } else {
      runtime::BackendFactory factory;
      sim::registerBackends(factory);
      b = factory.make(request);
    }
    if (!b.world) throw std::runtime_error("the scenario needs a simulated world (ground truth and scene controls)");
    return b;
  }

  static runtime::RuntimeOptions runtimeOptions(const Options& o) {
    runtime::RuntimeOptions r;
    r.vision_latency_s = o.vision_latency_s;
    r.vision_pipeline_depth = visionPipelineDepth(o);
    return r;
  }

  void say(const std::string& line) {
    if (options_.progress) options_.progress(std::string(name(kind_)) + " [t=" + fmt(runtime_.clock().now()) + " s] " + line);
  }
  static std::string fmt(double v) { return fixed(v, 2); }

  void act(const std::string& target, const std::string& action) {
    if (const std::string error = world_.act(target, action); !error.empty()) {
      throw std::runtime_error("scene control " + target + " '" + action + "' refused: " + error);
    }
  }

  void snapshot(const std::string& file) {
    runtime::Frame frame;
    if (runtime_.backends().camera->latestFrame(frame)) snapshots_.emplace_back(file, frame.image.clone());
  }

  // Teleoperation as the GUI's keys do it: the twist refreshed well within the dead-man timeout.
  void drive(const Move& move) {
    std::uniform_real_distribution<double> jitter(1.0 - options_.view_jitter, 1.0 + options_.view_jitter);
    const Vector6d twist = twistOf(move) * (options_.view_jitter > 0 ? jitter(jitter_rng_) : 1.0);
    constexpr double kRefresh_s = 0.05;
    const double end = runtime_.clock().now() + move.duration_s;
    while (runtime_.clock().now() + 1e-9 < end) {
      runtime_.twist(twist);
      runtime_.runUntil(std::min(end, runtime_.clock().now() + kRefresh_s));
    }
    runtime_.twist(Vector6d::Zero());  // key released
    runtime_.runFor(0.1);
  }

  void hold(double seconds) {
    // Keys released (Manual) or converged, the arm holds already; with trocar following the RCM keeps
    // following meanwhile (STOP would end it). Any other state: STOP.
    const SessionState state = runtime_.session().feedback().state;
    if (state != SessionState::Converged && state != SessionState::Manual) runtime_.stop();
    runtime_.runFor(seconds);
  }

  int capture(const std::string& label) {
    runtime_.runFor(2.0 / runtime_.backends().camera->frameRate());  // a frame taken after the arm came to rest
    const runtime::WorldTruth gt = world_.truth();
    const servo::Response r = runtime_.capture();
    if (!r) throw std::runtime_error("capture of the " + label + " view refused: " + servo::describe(r.reason));
    runtime_.session().annotateView(r.vertex, gt.T_world_camera, gt.T_world_tissue.inverse() * gt.T_world_camera);
    truth_minus_clock_s_[r.vertex] = gt.time_s - runtime_.clock().now();
    std::string links;
    for (const servo::Edge& e : runtime_.session().graphSnapshot().edges()) {
      if (e.b == r.vertex) links += " " + std::to_string(e.a) + "(" + std::to_string(e.inliers) + " inliers)";
    }
    say("captured view " + std::to_string(r.vertex) + ": " + label + "; linked to" + (links.empty() ? " nothing" : links));
    return r.vertex;
  }

  void startInstruments() {
    std::mt19937_64 rng(options_.seed);
    std::uniform_real_distribution<double> jitter(-0.05, 0.05);
    for (int i = 0; i < 2; ++i) {
      std::string path = "path 0 0 0 0";
      const double yaw = jitter(rng), pitch = jitter(rng);
      path += " 1.5 " + fixed(yaw, 12) + " " + fixed(pitch, 12) + " 0.15";  // inserted down to the organs
      for (int k = 1; k <= 30; ++k) {  // "moving rings": the tips wander over the organ surface
        const double phase = k * 0.9 + 2.0 * i + jitter(rng);
        path += " " + fixed(1.5 + k * 0.8, 12) + " " + fixed(0.10 * std::sin(phase), 12) + " " + fixed(0.06 * std::cos(phase), 12) +
                " " + fixed(0.145 + 0.015 * std::sin(2 * phase), 12);
      }
      act("instrument:" + std::to_string(i), path);
    }
    runtime_.runFor(1.5);  // the tools are in before the servo starts
    say("instruments inserted and moving");
  }

  ServoOutcome servo(int target, bool record) {
    ServoOutcome out;
    out.start_camera = world_.truth().T_world_camera;
    const servo::Response r = runtime_.execute(target);
    if (!r) {
      out.state = SessionState::Aborted;
      out.reason = r.reason;
      return out;
    }
    out.path = runtime_.session().feedback().path;
    std::string path_text;
    for (int v : out.path) path_text += (path_text.empty() ? "" : " -> ") + std::to_string(v);
    say("servo to view " + std::to_string(target) + " along " + path_text);
    const double t0 = runtime_.clock().now();
    // The target view's camera relative to the tissue it shows (ground truth, for the tip deviation per sample).
    const std::optional<Eigen::Isometry3d> target_in_tissue = runtime_.session().graphSnapshot().view(target).ground_truth_camera_phantom;
    int last_index = 0;
    double last_report = t0;
    const auto keep_running = [&](const runtime::Telemetry& tele) {
      const servo::Feedback& f = tele.session;
      {  // every servo's time series: the scenario's (record) into the metrics, an earlier one beside them
        Sample s;
        const runtime::WorldTruth gt = world_.truth();
        s.time_s = tele.time_s - t0;
        s.rcm_deviation_m = f.rcm_deviation_m;        // the paper's, from the controller's model
        s.rcm_deviation_true_m = gt.rcm_deviation_m;  // the truth
        s.wall_force_n = gt.wall_force_n;
        s.task_error = f.task_error;
        s.mpd_px = f.mpd_px;
        s.mpd_frame_age_s = f.mpd_px >= 0 ? f.time_s - f.mpd_frame_time_s : -1.0;
        s.current_vertex = f.current_vertex;
        s.target_vertex = f.target_vertex;
        s.next_vertex = f.path_index < static_cast<int>(f.path.size()) ? f.path[static_cast<std::size_t>(f.path_index)] : -1;
        s.q = gt.q;
        s.camera_position = gt.T_world_camera.translation();
        if (target_in_tissue) {
          s.tip_deviation_m = tipDeviation(gt, *target_in_tissue);
          const Eigen::AngleAxisd r(gt.T_world_camera.linear().transpose() * (gt.T_world_tissue * *target_in_tissue).linear());
          s.rotation_deviation = r.angle() * r.axis();
        }
        s.rcm_target = f.p_trocar_world;
        s.port = gt.p_trocar_world;
        s.lateral_force_estimate = f.trocar_lateral_force_world;
        if (record) {
          samples_.push_back(std::move(s));
          if (f.path_index != last_index) switch_times_.push_back(tele.time_s - t0);
        } else {
          earlier_samples_.push_back(std::move(s));
        }
      }
      if (f.path_index != last_index) {
        say("reached view " + std::to_string(f.current_vertex) + " (early convergence, MPD " + fmt(f.mpd_px) + " px)");
        last_index = f.path_index;
      }
      if (tele.time_s - last_report >= 2.0) {
        say("servoing: MPD " + fmt(f.mpd_px) + " px, RCM deviation " + fmt(1e3 * f.rcm_deviation_m) + " mm");
        last_report = tele.time_s;
      }
      if (f.state != SessionState::Servoing) {
        out.state = f.state;
        out.reason = f.reason;
        return false;
      }
      return true;
    };
    const bool ended = runtime_.runWhile(keep_running, options_.servo_timeout_s);
    out.duration_s = runtime_.clock().now() - t0;
    out.last_mpd_px = runtime_.telemetry().session.mpd_px;
    if (!ended) {  // timed out while still servoing
      runtime_.stop();
      out.state = SessionState::Aborted;
      out.reason = servo::Reason::None;
      out.timed_out = true;
    }
    if (record && out.state == SessionState::Converged) switch_times_.push_back(out.duration_s);
    runtime_.runFor(0.1);
    return out;
  }

  // The breathing's phase at @p time_s (ground truth, the simulator's), in [0, 2π).
  double breathingPhase(double time_s) const {
    const double theta = sim::breathingAngle(patient_, time_s);
    return theta - 2.0 * std::numbers::pi * std::floor(theta / (2.0 * std::numbers::pi));
  }

  // docs/method.md §periodic-convergence: after convergence the arm holds still for one breathing period
  // while the MPD of the live frames to the target view is measured (preprocessing and tracking as the
  // session's, one analysis per vision latency as the servo's). @return the MPD of each frame with a valid
  // homography. In @p tip_deviation_phase_mm: the tip deviation where the breathing passes the phase of the
  // goal's capture (linear between the two control samples around it; −1 if the breath did not pass it).
  std::vector<double> mpdOverOneBreath(const servo::View& goal, double& tip_deviation_phase_mm) {
    tip_deviation_phase_mm = -1;
    const auto offset = truth_minus_clock_s_.find(goal.id);
    const double capture_phase =
        breathingPhase(goal.capture_time_s + (offset != truth_minus_clock_s_.end() ? offset->second : 0.0));
    const auto phase_from_capture = [&](double t) {  // in [−π, π)
      const double d = breathingPhase(t) - capture_phase;
      return d - 2.0 * std::numbers::pi * std::floor((d + std::numbers::pi) / (2.0 * std::numbers::pi));
    };
    double previous_d = 0, previous_dev = -1;
    const double dt = runtime_.backends().robot->period();
    vision::Preprocessor preprocessor(runtime_.backends().camera->cameraModel(), runtime_.session().params().preprocess);
    vision::TrackerParams tracker_params;
    tracker_params.homography = runtime_.session().params().homography;
    vision::TargetTracker tracker(tracker_params);
    std::vector<double> mpd;
    if (!tracker.setTarget(goal.image, goal.features)) return mpd;
    // As often as the servo analyses: every frame, or one per latency / frames in flight.
    const double step = std::max(options_.vision_latency_s / runtime_.visionPipelineDepth(),
                                 1.0 / runtime_.backends().camera->frameRate());
    const double end = runtime_.clock().now() + breath_period_s_;
    std::uint64_t last_sequence = ~std::uint64_t{0};
    while (runtime_.clock().now() + 1e-9 < end) {
      for (double t = 0; t < step - 1e-9; t += dt) {  // control-rate truth for the phase crossing
        runtime_.runFor(dt);
        const runtime::WorldTruth gt = world_.truth();
        const double d = phase_from_capture(gt.time_s);
        const double dev = 1e3 * tipDeviation(gt, *goal.ground_truth_camera_phantom);
        if (tip_deviation_phase_mm < 0 && previous_dev >= 0 && previous_d < 0 && d >= 0 && d - previous_d < 1.0) {
          tip_deviation_phase_mm = previous_dev + (dev - previous_dev) * (-previous_d / (d - previous_d));
        }
        previous_d = d;
        previous_dev = dev;
      }
      runtime::Frame frame;
      if (!runtime_.backends().camera->latestFrame(frame) || frame.sequence == last_sequence) continue;
      last_sequence = frame.sequence;
      vision::ProcessedFrame processed;
      if (preprocessor.process(frame.image, processed) != vision::PreprocessStatus::Ok) continue;
      const vision::HomographyResult h = tracker.update(processed.image);
      if (h.ok()) mpd.push_back(vision::servoMpdPx(h, processed.K, goal.K, goal.image.size()));
    }
    return mpd;
  }

  Kind kind_;
  Options options_;
  robot::RobotModel model_;
  runtime::Runtime runtime_;
  runtime::WorldPort& world_;
  std::mt19937_64 jitter_rng_;
  double breath_period_s_ = 0;
  sim::PatientConditions patient_;  ///< the world's breathing (for its phase: ground truth)
  /// Per view: the simulator's time minus the runtime's clock at its capture (0 in process; over DDS the
  /// simulator runs on its own time), to find the capture's breathing phase in the simulator's time.
  std::map<int, double> truth_minus_clock_s_;
  std::vector<Sample> samples_;
  std::vector<Sample> earlier_samples_;  // the servo before the measured one (the return to the overview)
  std::vector<double> switch_times_;
  std::vector<std::pair<std::string, cv::Mat>> snapshots_;
  std::vector<runtime::RecordEvent> events_;
};

// −1 marks "none" in Metrics (no convergence, no breathing): null in JSON.
nlohmann::json orNull(double v) { return v >= 0 ? nlohmann::json(v) : nlohmann::json(nullptr); }
/// {mean, std}, both null when there is no mean (mean < 0: nothing converged).
nlohmann::json meanStdOrNull(double mean, double std) {
  return {{"mean", orNull(mean)}, {"std", mean >= 0 ? nlohmann::json(std) : nlohmann::json(nullptr)}};
}

nlohmann::json metricsJson(const Metrics& m) {
  return {
      {"scenario", m.scenario},
      {"success", m.success},
      {"rcm_deviation_mm", {{"max", m.rcm_max_mm}, {"mean", m.rcm_mean_mm}, {"std", m.rcm_std_mm}, {"p95", m.rcm_p95_mm}}},
      {"rcm_deviation_true_mm",
       {{"max", m.rcm_true_max_mm}, {"mean", m.rcm_true_mean_mm}, {"std", m.rcm_true_std_mm}, {"p95", m.rcm_true_p95_mm}}},
      {"wall_force_n", {{"max", m.wall_force_max_n}, {"mean", m.wall_force_mean_n}}},
      {"final_mpd_px", meanStdOrNull(m.final_mpd_mean_px, m.final_mpd_std_px)},
      {"final_paper_mpd_px", meanStdOrNull(m.final_paper_mpd_mean_px, m.final_paper_mpd_std_px)},
      {"final_mpd_breath_px", {{"median", orNull(m.final_mpd_breath_median_px)}, {"max", orNull(m.final_mpd_breath_max_px)},
                               {"period_s", m.breath_period_s}, {"frames", m.final_mpd_breath_frames}}},
      {"tip_deviation_mm", orNull(m.tip_deviation_mm)},
      {"tip_deviation_image_mm", orNull(m.tip_deviation_image_mm)},
      {"tip_deviation_phase_mm", orNull(m.tip_deviation_phase_mm)},
      {"joint_deviation_deg", {{"mean", m.joint_deviation_mean_deg}, {"std", m.joint_deviation_std_deg}}},
      {"camera_motion_mm", m.camera_motion_mm},
      {"camera_rotation_deg", m.camera_rotation_deg},
      {"execution_time_s", m.execution_time_s},
      {"limit_violations", m.limit_violations},
      {"seed", m.seed},
      {"conditions", m.conditions},
      {"trocar_following", m.trocar_following},
      {"breathing_compensation", m.breathing_compensation},
  };
}

}  // namespace

int visionPipelineDepth(const Options& o) {
  if (o.vision_pipeline_depth > 0) return std::min(o.vision_pipeline_depth, runtime::kMaxVisionPipelineDepth);
  const double frames = o.vision_latency_s * sim::Options{}.camera_rate_hz;
  return std::clamp(static_cast<int>(std::ceil(frames - 1e-9)) + 1, 1, runtime::kMaxVisionPipelineDepth);
}

servo::SessionParams sessionParams(const Options& o) {
  servo::SessionParams p;
  p.homography.detector = vision::detectorFromName(o.detector);
  p.trocar_following = o.trocar_following;
  p.breathing_compensation.enabled = o.breathing_compensation;
  p.mpd_final_px = o.mpd_final_px;
  servo::applySessionParamsConfig(p, o.servo_params_file, o.servo_overrides);
  return p;
}

std::string timeseriesCsvText(const std::vector<Sample>& samples) {
  std::ostringstream csv;
  csv << "time_s,rcm_deviation_mm,rcm_deviation_true_mm,wall_force_n,e_vx,e_vy,e_vz,e_wx,e_wy,e_wz,mpd_px,current_vertex,target_vertex,next_vertex";
  const Eigen::Index joints = samples.empty() ? 0 : samples.front().q.size();
  for (Eigen::Index j = 1; j <= joints; ++j) csv << ",q" << j;
  csv << ",camera_x,camera_y,camera_z,tip_deviation_mm,rotation_deviation_x_mrad,rotation_deviation_y_mrad,rotation_deviation_z_mrad,rcm_target_x,rcm_target_y,rcm_target_z,port_x,port_y,port_z"
         ",lateral_force_estimate_x,lateral_force_estimate_y,lateral_force_estimate_z,mpd_frame_age_s\n";
  csv.precision(9);
  for (const Sample& s : samples) {
    csv << s.time_s << ',' << 1e3 * s.rcm_deviation_m << ',' << 1e3 * s.rcm_deviation_true_m << ',' << s.wall_force_n;
    for (int k = 0; k < 6; ++k) csv << ',' << s.task_error[k];
    csv << ',' << s.mpd_px << ',' << s.current_vertex << ',' << s.target_vertex << ',' << s.next_vertex;
    for (int j = 0; j < s.q.size(); ++j) csv << ',' << s.q[j];
    csv << ',' << s.camera_position.x() << ',' << s.camera_position.y() << ',' << s.camera_position.z() << ','
        << (s.tip_deviation_m >= 0 ? 1e3 * s.tip_deviation_m : -1.0);
    for (int k = 0; k < 3; ++k) csv << ',' << 1e3 * s.rotation_deviation[k];
    for (const Eigen::Vector3d* v : {&s.rcm_target, &s.port, &s.lateral_force_estimate}) {
      csv << ',' << v->x() << ',' << v->y() << ',' << v->z();
    }
    csv << ',' << s.mpd_frame_age_s << '\n';
  }
  return csv.str();
}

std::string metricsJsonText(const Metrics& m) { return metricsJson(m).dump(2) + "\n"; }

namespace {

void writeText(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out) throw std::runtime_error("cannot write '" + path.string() + "'");
}

void writeResults(const Metrics& m, const fs::path& dir, bool figures) {
  fs::create_directories(dir);
  writeText(dir / "metrics.json", metricsJsonText(m));
  writeText(dir / "servo_params.yaml", m.servo_params_yaml);
  nlohmann::json run = {{"failure", m.failure},
                        {"path_length", m.path_length},
                        {"wall_time_s", m.wall_time_s},
                        {"simulated_time_s", m.simulated_time_s},
                        {"vertex_switch_times_s", m.vertex_switch_times_s}};
  writeText(dir / "run.json", run.dump(2) + "\n");

  writeText(dir / "timeseries.csv", timeseriesCsvText(m.samples));
  if (!m.earlier_samples.empty()) writeText(dir / "timeseries_return.csv", timeseriesCsvText(m.earlier_samples));
  for (const auto& [file, image] : m.snapshots) {
    if (!image.empty()) cv::imwrite((dir / file).string(), image);
  }
  if (m.graph) m.graph->save((dir / "graph").string());
  if (!figures || m.samples.empty()) return;

  std::vector<double> t, rcm, rcm_true, mpd;
  std::array<std::vector<double>, 6> e;
  std::vector<double> cx, cy, cz;
  for (const Sample& s : m.samples) {
    t.push_back(s.time_s);
    rcm.push_back(1e3 * s.rcm_deviation_m);
    rcm_true.push_back(1e3 * s.rcm_deviation_true_m);
    mpd.push_back(s.mpd_px >= 0 ? s.mpd_px : NAN);
    for (int k = 0; k < 6; ++k) e[static_cast<std::size_t>(k)].push_back(s.task_error[k]);
    cx.push_back(1e3 * s.camera_position.x());
    cy.push_back(1e3 * s.camera_position.y());
    cz.push_back(1e3 * s.camera_position.z());
  }
  PlotSpec rcm_spec{"RCM deviation from the trocar (" + m.scenario + ")", "time [s]", "mm", m.vertex_switch_times_s};
  cv::Mat rcm_plot = plot({{"model (paper) [mm]", t, rcm, {40, 40, 200}}, {"true, moving port [mm]", t, rcm_true, {200, 80, 40}}},
                          rcm_spec);
  PlotSpec task_spec{"Task error e_t' (filtered, camera frame)", "time [s]", "", m.vertex_switch_times_s};
  const std::array<std::string, 6> names{"e_vx", "e_vy", "e_vz", "e_wx", "e_wy", "e_wz"};
  const std::array<cv::Scalar, 6> colours{cv::Scalar(200, 120, 40), {40, 160, 40}, {40, 40, 200}, {160, 40, 160}, {20, 140, 200}, {120, 120, 120}};
  std::vector<Series> task;
  for (std::size_t k = 0; k < 6; ++k) task.push_back({names[k], t, e[k], colours[k]});
  cv::Mat task_plot = plot(task, task_spec);
  PlotSpec mpd_spec{"Mean pairwise distance to the next view", "time [s]", "px", m.vertex_switch_times_s};
  cv::Mat mpd_plot = plot({{"MPD [px]", t, mpd, {30, 120, 30}}}, mpd_spec);
  cv::Mat errors;
  cv::vconcat(std::vector<cv::Mat>{rcm_plot, task_plot, mpd_plot}, errors);
  cv::imwrite((dir / "errors.png").string(), errors);

  PlotSpec xy{"Camera trajectory, top view", "x [mm]", "y [mm]", {}, true, {450, 450}};
  PlotSpec xz{"Camera trajectory, side view", "x [mm]", "z [mm]", {}, true, {450, 450}};
  const std::vector<double> sx{cx.front()}, sy{cy.front()}, sz{cz.front()}, ex{cx.back()}, ey{cy.back()}, ez{cz.back()};
  cv::Mat top = plot({{"path", cx, cy, {200, 80, 40}}, {"start", sx, sy, {40, 160, 40}}, {"end", ex, ey, {40, 40, 200}}}, xy);
  cv::Mat side = plot({{"path", cx, cz, {200, 80, 40}}, {"start", sx, sz, {40, 160, 40}}, {"end", ex, ez, {40, 40, 200}}}, xz);
  cv::Mat trajectory;
  cv::hconcat(top, side, trajectory);
  cv::imwrite((dir / "trajectory.png").string(), trajectory);
}

}  // namespace

Metrics run(Kind kind, const Options& options) {
  Runner runner(kind, options);
  Metrics m = runner.run();
  if (!options.out_dir.empty()) {
    const fs::path dir = fs::path(options.out_dir) / name(kind);
    writeResults(m, dir, options.write_figures);
    std::ostringstream log;
    log.setf(std::ios::fixed);
    log.precision(3);
    for (const runtime::RecordEvent& e : runner.events()) log << e.time_s << '\t' << e.text.data() << '\n';
    writeText(dir / "events.log", log.str());
  }
  return m;
}

std::string summaryTable(const std::vector<Metrics>& runs) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(2);
  s << "| scenario | success | RCM dev. (model, paper) max / mean ± std [mm] | RCM dev. (true) max / mean ± std [mm] | "
       "wall force max / mean [N] | final MPD [px] | MPD over a breath, median [px] | tip dev. [mm] | "
       "tip dev. at the view's breathing phase [mm] | joints Δq [°] | "
       "camera Δx [mm] | α [°] | time [s] | path | limit viol. |\n";
  s << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const Metrics& m : runs) {
    s << "| " << m.scenario << " | " << (m.success ? "yes" : "NO") << " | " << std::setprecision(3) << m.rcm_max_mm
      << " / " << m.rcm_mean_mm << " ± " << m.rcm_std_mm << " | " << m.rcm_true_max_mm << " / " << m.rcm_true_mean_mm
      << " ± " << m.rcm_true_std_mm << " | " << m.wall_force_max_n << " / " << m.wall_force_mean_n << std::setprecision(2)
      << " | " << m.final_mpd_mean_px << " ± " << m.final_mpd_std_px << " | "
      << (m.final_mpd_breath_median_px >= 0 ? fixed(m.final_mpd_breath_median_px, 2) : std::string("–")) << " | "
      << m.tip_deviation_mm << " | "
      << (m.tip_deviation_phase_mm >= 0 ? fixed(m.tip_deviation_phase_mm, 2) : std::string("–")) << " | "
      << m.joint_deviation_mean_deg << " ± " << m.joint_deviation_std_deg << " | "
      << m.camera_motion_mm << " | " << m.camera_rotation_deg << " | " << m.execution_time_s << " | " << m.path_length
      << " | " << m.limit_violations << " |\n";
  }
  s << "\nRCM deviation (model): the controller's model shaft to its x_trocar, as the paper computed it; (true): the "
       "true shaft to the true, moving port. Trocar following: "
    << (!runs.empty() && runs.front().trocar_following ? "on" : "off (the paper's fixed RCM)") << ".\n";
  s << "\nThe paper (hardware, Huber et al. §clin_res): any-to-any RCM deviation < 4.6 mm, mean 0.8 ± 0.8 mm, "
       "tip deviation 0.4 mm, joints 8.2 ± 6.0°; tool motion: camera deviation 1.4 mm, joints 1.1 ± 1.1°; "
       "repositioning CW / CCW / tilt: Δx 10.4 / 6.7 / 4.7 mm, α 16.6 / 10.2 / 4.8°, Δq 20.5 ± 12.0 / 17.4 ± 13.4 / "
       "2.6 ± 2.3°, e_RCM 0.1 / 0.2 / 0.07 mm, MPD 3.2 ± 2.5 / 2.0 ± 1.0 / 1.4 ± 1.2 px.\n";
  for (const Metrics& m : runs) {
    if (!m.success) s << "\n" << m.scenario << " failed: " << m.failure << "\n";
  }
  return s.str();
}

}  // namespace pivot::scenario
