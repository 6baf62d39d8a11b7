#include "scenario.hpp"

#include "plot.hpp"

#include <pivot/robot/endoscope.hpp>
#include <pivot/sim/simulation.hpp>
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
#include <numbers>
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
constexpr double kControlPeriod_s = 0.005;  // 200 Hz (ARCHITECTURE.md)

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

class Runner {
 public:
  Runner(Kind kind, const Options& options)
      : kind_(kind),
        options_(options),
        sim_(simOptions(options)),
        model_(robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope())),
        session_(model_, robot::tiltEndoscope(), sim::toVisionCameraModel(sim_.endoscopeCameraModel()), sessionParams(options)) {}

  Metrics run() {
    const auto wall_start = std::chrono::steady_clock::now();
    Metrics m;
    m.scenario = name(kind_);
    m.seed = options_.seed;

    // The paper's protocol: the robot holds the scope tip at the trocar, λ = 1 …
    step(0.05);
    if (!session_.initialiseRcm(sim_.robot().readJointState())) throw std::runtime_error("RCM initialisation refused");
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
          m.failure = std::string("return to the overview failed: ") + servo::describe(back.reason);
        }
        sim::PhantomPose pose;
        if (kind_ == Kind::RepositionCw) pose.rotation_rad = -15.0 * kDeg;  // clockwise seen from above
        if (kind_ == Kind::RepositionCcw) pose.rotation_rad = 10.0 * kDeg;
        if (kind_ == Kind::RepositionTilt) pose.tilt_rad = 5.0 * kDeg;
        sim_.movePhantomTo(pose, 2.0);
        hold(2.2);
        say("phantom repositioned");
        target = overview;
        break;
      }
    }

    sim_.resetLimitViolations();
    snapshots_.emplace_back("servo_start.png", sim_.renderEndoscope());
    const ServoOutcome outcome = servo(target, true);
    snapshots_.emplace_back("servo_end.png", sim_.renderEndoscope());
    const sim::LimitViolations violations = sim_.limitViolations();
    m.limit_violations = violations.position + violations.velocity + violations.rejected;

    // Metrics, as in the paper.
    const servo::ViewGraph graph = session_.graphSnapshot();
    const servo::View& goal = graph.view(target);
    const sim::GroundTruth end = sim_.groundTruth();
    const Eigen::Isometry3d T_target = end.T_world_phantom * *goal.ground_truth_camera_phantom;
    m.tip_deviation_mm = 1e3 * (end.T_world_camera.translation() - T_target.translation()).norm();
    const Eigen::VectorXd dq_deg = (end.q - goal.joint_positions).cwiseAbs() / kDeg;
    m.joint_deviation_mean_deg = dq_deg.mean();
    m.joint_deviation_std_deg = std::sqrt((dq_deg.array() - dq_deg.mean()).square().mean());
    m.camera_motion_mm = 1e3 * (end.T_world_camera.translation() - outcome.start_camera.translation()).norm();
    m.camera_rotation_deg = angleBetween(outcome.start_camera.linear(), end.T_world_camera.linear()) / kDeg;
    m.execution_time_s = outcome.duration_s;
    m.path_length = static_cast<int>(outcome.path.size());
    std::tie(m.final_mpd_mean_px, m.final_mpd_std_px) = session_.finalMpd();
    double sum = 0, sum_sq = 0, worst = 0;
    for (const Sample& s : samples_) {
      sum += s.rcm_deviation_m;
      sum_sq += s.rcm_deviation_m * s.rcm_deviation_m;
      worst = std::max(worst, s.rcm_deviation_m);
    }
    const double n = std::max<std::size_t>(1, samples_.size());
    m.rcm_max_mm = 1e3 * worst;
    m.rcm_mean_mm = 1e3 * sum / n;
    m.rcm_std_mm = 1e3 * std::sqrt(std::max(0.0, sum_sq / n - (sum / n) * (sum / n)));
    m.vertex_switch_times_s = switch_times_;
    m.samples = std::move(samples_);
    m.snapshots = std::move(snapshots_);
    m.graph = std::make_shared<servo::ViewGraph>(graph);
    m.simulated_time_s = sim_.time();
    if (outcome.state != SessionState::Converged) {
      m.failure = std::string("servo ended ") + servo::toString(outcome.state) +
                  (outcome.reason != servo::Reason::None ? std::string(": ") + servo::describe(outcome.reason) : "");
    }
    m.success = outcome.state == SessionState::Converged && m.limit_violations == 0 && m.failure.empty();
    m.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
    say(std::string(m.success ? "converged" : "FAILED: " + m.failure) + " in " + std::to_string(m.execution_time_s) +
        " s, tip deviation " + std::to_string(m.tip_deviation_mm) + " mm");
    return m;
  }

 private:
  struct ServoOutcome {
    SessionState state = SessionState::Idle;
    servo::Reason reason = servo::Reason::None;
    double duration_s = 0;
    std::vector<int> path;
    Eigen::Isometry3d start_camera = Eigen::Isometry3d::Identity();
  };

  static sim::Options simOptions(const Options& o) {
    sim::Options s;
    s.noise_seed = o.seed;
    return s;
  }


  static servo::SessionParams sessionParams(const Options& o) {
    servo::SessionParams p;
    p.homography.detector = vision::detectorFromName(o.detector);
    return p;
  }

  void say(const std::string& line) {
    if (options_.progress) options_.progress(std::string(name(kind_)) + " [t=" + fmt(sim_.time()) + " s] " + line);
  }
  static std::string fmt(double v) {
    std::ostringstream s;
    s.setf(std::ios::fixed);
    s.precision(2);
    s << v;
    return s.str();
  }

  // One control period: physics, camera, session, command.
  void tick(bool with_vision) {
    sim_.advanceTo(sim_.time() + kControlPeriod_s);
    const servo::JointState js = sim_.robot().readJointState();
    if (with_vision) {
      // One vision worker that needs vision_latency_s per frame: it takes the newest frame when idle and
      // its result reaches the session that much later (older frames are skipped, as on a real machine).
      if (processing_ && sim_.time() + 1e-9 >= processing_done_s_) {
        session_.processFrame(in_process_);
        processing_ = false;
      }
      servo::Frame frame;
      if (!processing_ && sim_.endoscopeCamera().latestFrame(frame) && frame.sequence != last_sequence_) {
        last_sequence_ = frame.sequence;
        if (options_.vision_latency_s <= 0.0) {
          session_.processFrame(frame);
        } else {
          in_process_ = frame;
          processing_ = true;
          processing_done_s_ = sim_.time() + options_.vision_latency_s;
        }
      }
    } else {
      processing_ = false;
    }
    const servo::ControlCommand cmd = session_.controlStep(js);
    sim_.robot().commandJointPositions(cmd.q_command);
  }

  void step(double seconds) {
    for (double t = 0; t < seconds; t += kControlPeriod_s) tick(false);
  }

  void drive(const Move& move) {
    const Vector6d twist = twistOf(move);
    for (double t = 0; t < move.duration_s; t += kControlPeriod_s) {
      session_.setManualTwist(twist, sim_.time());
      tick(false);
    }
    session_.setManualTwist(Vector6d::Zero(), sim_.time());  // key released
    step(0.1);
  }

  void hold(double seconds) {
    session_.cancel();
    step(seconds);
  }

  int capture(const std::string& label) {
    step(2.0 / sim_.options().camera_rate_hz);  // a frame taken after the arm came to rest
    servo::Frame frame;
    if (!sim_.endoscopeCamera().latestFrame(frame)) throw std::runtime_error("no endoscope frame to capture");
    const servo::Response r = session_.capture(frame, sim_.robot().readJointState());
    if (!r) throw std::runtime_error("capture of the " + label + " view refused: " + servo::describe(r.reason));
    const sim::GroundTruth gt = sim_.groundTruth();
    session_.annotateView(r.vertex, gt.T_world_camera, gt.T_world_phantom.inverse() * gt.T_world_camera);
    std::string links;
    for (const servo::Edge& e : session_.graphSnapshot().edges()) {
      if (e.b == r.vertex) links += " " + std::to_string(e.a) + "(" + std::to_string(e.inliers) + " inliers)";
    }
    say("captured view " + std::to_string(r.vertex) + ": " + label + "; linked to" + (links.empty() ? " nothing" : links));
    return r.vertex;
  }

  void startInstruments() {
    std::mt19937_64 rng(options_.seed);
    std::uniform_real_distribution<double> jitter(-0.05, 0.05);
    const double t0 = sim_.time();
    for (int i = 0; i < 2; ++i) {
      std::vector<sim::InstrumentWaypoint> path;
      path.push_back({t0, {0.0, 0.0, 0.0}});
      path.push_back({t0 + 1.5, {jitter(rng), jitter(rng), 0.15}});  // inserted down to the organs
      for (int k = 1; k <= 30; ++k) {  // "moving rings": the tips wander over the organ surface
        const double phase = k * 0.9 + 2.0 * i + jitter(rng);
        path.push_back({t0 + 1.5 + k * 0.8, {0.10 * std::sin(phase), 0.06 * std::cos(phase), 0.145 + 0.015 * std::sin(2 * phase)}});
      }
      sim_.setInstrumentPath(i, std::move(path));
    }
    step(1.5);  // the tools are in before the servo starts
    say("instruments inserted and moving");
  }

  ServoOutcome servo(int target, bool record) {
    ServoOutcome out;
    out.start_camera = sim_.groundTruth().T_world_camera;
    const servo::Response r = session_.execute(target);
    if (!r) {
      out.state = SessionState::Aborted;
      out.reason = r.reason;
      return out;
    }
    out.path = session_.feedback().path;
    std::string path_text;
    for (int v : out.path) path_text += (path_text.empty() ? "" : " -> ") + std::to_string(v);
    say("servo to view " + std::to_string(target) + " along " + path_text);
    const double t0 = sim_.time();
    int last_index = 0;
    double last_report = t0;
    while (sim_.time() - t0 < options_.servo_timeout_s) {
      tick(true);
      const servo::Feedback f = session_.feedback();
      if (record) {
        Sample s;
        const sim::GroundTruth gt = sim_.groundTruth();
        s.time_s = sim_.time() - t0;
        s.rcm_deviation_m = gt.rcm_deviation_m;
        s.task_error = f.task_error;
        s.mpd_px = f.mpd_px;
        s.current_vertex = f.current_vertex;
        s.target_vertex = f.target_vertex;
        s.next_vertex = f.path_index < static_cast<int>(f.path.size()) ? f.path[static_cast<std::size_t>(f.path_index)] : -1;
        s.q = gt.q;
        s.camera_position = gt.T_world_camera.translation();
        samples_.push_back(std::move(s));
        if (f.path_index != last_index) switch_times_.push_back(sim_.time() - t0);
      }
      if (f.path_index != last_index) {
        say("reached view " + std::to_string(f.current_vertex) + " (early convergence, MPD " + fmt(f.mpd_px) + " px)");
        last_index = f.path_index;
      }
      if (sim_.time() - last_report >= 2.0) {
        say("servoing: MPD " + fmt(f.mpd_px) + " px, RCM deviation " + fmt(1e3 * f.rcm_deviation_m) + " mm");
        last_report = sim_.time();
      }
      if (f.state != SessionState::Servoing) {
        out.state = f.state;
        out.reason = f.reason;
        break;
      }
    }
    out.duration_s = sim_.time() - t0;
    if (out.state == SessionState::Idle) {  // timed out while still servoing
      session_.cancel();
      out.state = SessionState::Aborted;
      out.reason = servo::Reason::None;
    }
    if (record && out.state == SessionState::Converged) switch_times_.push_back(out.duration_s);
    step(0.1);
    return out;
  }

  Kind kind_;
  Options options_;
  sim::Simulation sim_;
  robot::RobotModel model_;
  servo::ServoSession session_;
  std::uint64_t last_sequence_ = 0;
  bool processing_ = false;
  double processing_done_s_ = 0.0;
  servo::Frame in_process_;
  std::vector<Sample> samples_;
  std::vector<double> switch_times_;
  std::vector<std::pair<std::string, cv::Mat>> snapshots_;
};

nlohmann::json metricsJson(const Metrics& m) {
  return {
      {"scenario", m.scenario},
      {"success", m.success},
      {"rcm_deviation_mm", {{"max", m.rcm_max_mm}, {"mean", m.rcm_mean_mm}, {"std", m.rcm_std_mm}}},
      {"final_mpd_px", {{"mean", m.final_mpd_mean_px}, {"std", m.final_mpd_std_px}}},
      {"tip_deviation_mm", m.tip_deviation_mm},
      {"joint_deviation_deg", {{"mean", m.joint_deviation_mean_deg}, {"std", m.joint_deviation_std_deg}}},
      {"camera_motion_mm", m.camera_motion_mm},
      {"camera_rotation_deg", m.camera_rotation_deg},
      {"execution_time_s", m.execution_time_s},
      {"limit_violations", m.limit_violations},
      {"seed", m.seed},
  };
}

void writeText(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out) throw std::runtime_error("cannot write '" + path.string() + "'");
}

void writeResults(const Metrics& m, const fs::path& dir, bool figures) {
  fs::create_directories(dir);
  writeText(dir / "metrics.json", metricsJson(m).dump(2) + "\n");
  nlohmann::json run = {{"failure", m.failure},
                        {"path_length", m.path_length},
                        {"wall_time_s", m.wall_time_s},
                        {"simulated_time_s", m.simulated_time_s},
                        {"vertex_switch_times_s", m.vertex_switch_times_s}};
  writeText(dir / "run.json", run.dump(2) + "\n");

  std::ostringstream csv;
  csv << "time_s,rcm_deviation_mm,e_vx,e_vy,e_vz,e_wx,e_wy,e_wz,mpd_px,current_vertex,target_vertex,next_vertex";
  for (int j = 1; j <= 7; ++j) csv << ",q" << j;
  csv << ",camera_x,camera_y,camera_z\n";
  csv.precision(9);
  for (const Sample& s : m.samples) {
    csv << s.time_s << ',' << 1e3 * s.rcm_deviation_m;
    for (int k = 0; k < 6; ++k) csv << ',' << s.task_error[k];
    csv << ',' << s.mpd_px << ',' << s.current_vertex << ',' << s.target_vertex << ',' << s.next_vertex;
    for (int j = 0; j < s.q.size(); ++j) csv << ',' << s.q[j];
    csv << ',' << s.camera_position.x() << ',' << s.camera_position.y() << ',' << s.camera_position.z() << '\n';
  }
  writeText(dir / "timeseries.csv", csv.str());
  for (const auto& [file, image] : m.snapshots) {
    if (!image.empty()) cv::imwrite((dir / file).string(), image);
  }
  if (m.graph) m.graph->save((dir / "graph").string());
  if (!figures || m.samples.empty()) return;

  std::vector<double> t, rcm, mpd;
  std::array<std::vector<double>, 6> e;
  std::vector<double> cx, cy, cz;
  for (const Sample& s : m.samples) {
    t.push_back(s.time_s);
    rcm.push_back(1e3 * s.rcm_deviation_m);
    mpd.push_back(s.mpd_px >= 0 ? s.mpd_px : NAN);
    for (int k = 0; k < 6; ++k) e[static_cast<std::size_t>(k)].push_back(s.task_error[k]);
    cx.push_back(1e3 * s.camera_position.x());
    cy.push_back(1e3 * s.camera_position.y());
    cz.push_back(1e3 * s.camera_position.z());
  }
  PlotSpec rcm_spec{"RCM deviation from the trocar (" + m.scenario + ")", "time [s]", "mm", m.vertex_switch_times_s};
  cv::Mat rcm_plot = plot({{"|e_RCM| [mm]", t, rcm, {40, 40, 200}}}, rcm_spec);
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
  if (!options.out_dir.empty()) writeResults(m, fs::path(options.out_dir) / name(kind), options.write_figures);
  return m;
}

std::string summaryTable(const std::vector<Metrics>& runs) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(2);
  s << "| scenario | success | RCM dev. max / mean ± std [mm] | final MPD [px] | tip dev. [mm] | joints Δq [°] | "
       "camera Δx [mm] | α [°] | time [s] | path | limit viol. |\n";
  s << "|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const Metrics& m : runs) {
    s << "| " << m.scenario << " | " << (m.success ? "yes" : "NO") << " | " << std::setprecision(3) << m.rcm_max_mm
      << " / " << m.rcm_mean_mm << " ± " << m.rcm_std_mm << std::setprecision(2) << " | " << m.final_mpd_mean_px << " ± " << m.final_mpd_std_px << " | "
      << m.tip_deviation_mm << " | " << m.joint_deviation_mean_deg << " ± " << m.joint_deviation_std_deg << " | "
      << m.camera_motion_mm << " | " << m.camera_rotation_deg << " | " << m.execution_time_s << " | " << m.path_length
      << " | " << m.limit_violations << " |\n";
  }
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
