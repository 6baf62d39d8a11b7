#pragma once
/// @file
/// The paper's clinical scenario protocol (§Clinical Scenario Evaluation Protocol) run in the simulator:
/// start at the trocar, insert, build the graph of four views by scripted teleoperation through the
/// session's manual mode, then servo as the protocol says, measuring as the paper measured.
/// Deterministic: runs on simulated time, seeded.

#include <pivot/runtime/backend_factory.hpp>
#include <pivot/servo/session.hpp>
#include <pivot/sim/simulation.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <utility>
#include <string>
#include <vector>

namespace pivot::scenario {

enum class Kind { AnyToAny, ToolMotion, RepositionCw, RepositionCcw, RepositionTilt };
/// "any-to-any", "tool-motion", "reposition-cw", "reposition-ccw", "reposition-tilt".
const char* name(Kind kind);
/// @throws std::invalid_argument for an unknown name.
Kind kindFromName(const std::string& name);
std::vector<Kind> allKinds();

struct Options {
  /// Randomises a trial: sensor noise, the conditions' draws (kinematic errors, encoder and torque noise),
  /// the breathing phase, the tissue texture, the captured views (the scripted teleoperation's speeds
  /// jittered by ±view_jitter) and the instrument paths. Seed 1 keeps the texture of earlier releases.
  std::uint64_t seed = 1;
  double view_jitter = 0.1;           ///< relative jitter of each scripted teleoperation move (0 = none)
  /// Trocar following (servo::SessionParams::trocar_following; docs/method.md §trocar-following). Off: the
  /// paper's fixed RCM.
  bool trocar_following = false;
  /// Respiratory compensation from the simulated ventilator's sync signal
  /// (servo::SessionParams::breathing_compensation; docs/method.md §respiratory-compensation). Off: the paper's servo.
  bool breathing_compensation = false;
  /// The simulated world's conditions: ideal, realistic (default), harsh, or a conditions YAML file.
  std::string conditions = "realistic";
  std::vector<std::string> condition_overrides;  ///< "section.field=value"
  std::string detector = "sift";      ///< sift | orb | akaze
  /// The servo's parameters (servo/session_config.hpp): a YAML file, then `key=value` overrides, applied
  /// over the options of this struct (so they win over trocar_following, breathing_compensation,
  /// mpd_final_px and detector). Empty: the defaults.
  std::string servo_params_file;
  std::vector<std::string> servo_overrides;
  std::string out_dir;                ///< results go to out_dir/<name>/; empty: nothing written
  bool write_figures = true;
  double servo_timeout_s = 40.0;      ///< simulated seconds before a servo counts as failed
  /// Final-convergence threshold on the servo's MPD (servo::SessionParams::mpd_final_px, docs/method.md §D20).
  double mpd_final_px = servo::SessionParams{}.mpd_final_px;
  /// Time from a frame's capture to its task error reaching the controller. Simulated, so results do not
  /// depend on this machine. Two camera periods: one for the capture chain (camera head → capture card →
  /// memory: one to two frames on clinical video hardware; the simulator delivers a frame at its capture
  /// time) and one for pivot's own vision, which keeps up with the 30 Hz camera (16 ms CPU per frame on
  /// average, 34 ms on the 7 % of frames that re-detect; bench_vision BM_RealSequenceVsBaseline). The
  /// authors' pipeline gave them about 7 Hz (docs/method.md §rates); `--vision-latency 0.14
  /// --vision-pipeline 1` models that.
  double vision_latency_s = 2.0 / sim::Options{}.camera_rate_hz;
  /// Frames in flight at once (runtime::RuntimeOptions::vision_pipeline_depth). 1, the default: one at a
  /// time, the frames that arrive meanwhile skipped (at the default latency one frame in three is analysed).
  /// 0: every frame, ⌈vision_latency_s × camera rate⌉ + 1 in flight — the capture chain delivers every frame
  /// and pivot's vision keeps up with it, as above; measured over 150 trials and not the default
  /// (docs/method.md §rates).
  int vision_pipeline_depth = 1;
  std::function<void(const std::string&)> progress;  ///< one line per protocol step
  /// The arm: a URDF carrying the tilt scope; empty = the default (LBR Med 7). The simulated world and the
  /// controller are built from the same file.
  std::string urdf_path;
  /// Builds the ports instead of the in-process simulator (e.g. the simulator in a child process over DDS);
  /// it must provide a world (ground truth, scene controls). Empty: sim::makeBackends on simulated time.
  std::function<runtime::Backends(const runtime::BackendRequest&)> make_backends;
};

/// One row of the time series (every control period while servoing).
struct Sample {
  double time_s = 0.0;
  double rcm_deviation_m = 0.0;      ///< the paper's: the model's shaft to the controller's x_trocar
  double rcm_deviation_true_m = 0.0; ///< ground truth: the true shaft to the true, moving port
  double wall_force_n = 0.0;         ///< ground truth: force of the shaft on the abdominal wall
  servo::Vector6d task_error = servo::Vector6d::Zero();
  double mpd_px = -1.0;
  /// Age of the frame mpd_px is from: time_s minus its capture time (s, ≥ the image latency); −1 when none
  /// (Feedback::mpd_frame_time_s).
  double mpd_frame_age_s = -1.0;
  int current_vertex = -1, target_vertex = -1, next_vertex = -1;
  robot::JointVector q;
  Eigen::Vector3d camera_position = Eigen::Vector3d::Zero();
  /// Ground truth: the camera's distance from the pose that gives the target view, in the tissue frame
  /// (as Metrics::tip_deviation_mm); −1 when the target view has no ground truth.
  double tip_deviation_m = -1.0;
  /// Ground truth: the camera's rotation from that pose, in the camera frame (rotation vector, rad; x, y:
  /// the view direction, z: roll about the optical axis); zero when the target view has no ground truth.
  Eigen::Vector3d rotation_deviation = Eigen::Vector3d::Zero();
  Eigen::Vector3d rcm_target = Eigen::Vector3d::Zero();    ///< the controller's x_trocar (world, m)
  Eigen::Vector3d port = Eigen::Vector3d::Zero();          ///< ground truth: the true port (world, m)
  Eigen::Vector3d lateral_force_estimate = Eigen::Vector3d::Zero();  ///< trocar following's estimate (N)
};

/// The metrics of one scenario, defined as in the paper (§clin_res, Tab. repositioning).
struct Metrics {
  std::string scenario;
  bool success = false;
  std::string failure;                 ///< why not, when success is false
  /// RCM deviation as the paper computed it, from the controller's model: the model's shaft (forward
  /// kinematics of the measured q) to the controller's x_trocar; during the servo.
  double rcm_max_mm = 0, rcm_mean_mm = 0, rcm_std_mm = 0;
  /// RCM deviation as the truth is: the true shaft to the true, moving port (simulator); during the servo.
  double rcm_true_max_mm = 0, rcm_true_mean_mm = 0, rcm_true_std_mm = 0;
  double rcm_p95_mm = 0, rcm_true_p95_mm = 0;               ///< 95th percentile over the servo's control steps
  double wall_force_max_n = 0, wall_force_mean_n = 0;       ///< force on the abdominal wall, during the servo
  bool trocar_following = false;
  bool breathing_compensation = false;
  /// The servo's parameters of the run (servo::toYaml), written to servo_params.yaml beside metrics.json.
  std::string servo_params_yaml;
  double final_mpd_mean_px = -1, final_mpd_std_px = 0;      ///< over the frames confirming convergence
  double final_paper_mpd_mean_px = -1, final_paper_mpd_std_px = 0;  ///< the paper's MPD, same frames
  /// Convergence over a breath (docs/method.md §periodic-convergence): the MPD to the target view of the
  /// frames of one breathing period after convergence, the arm holding still; −1 without breathing or
  /// convergence (then only final_mpd_mean_px applies).
  double final_mpd_breath_median_px = -1, final_mpd_breath_max_px = -1;
  int final_mpd_breath_frames = 0;     ///< frames with a valid homography over that breath
  double breath_period_s = 0;          ///< the breathing period of the world (0: no breathing)
  /// Camera position 0.1 s after convergence vs. the pose that gives the target view there (relative to the
  /// tissue, which moves with repositioning and breathing; docs/method.md §periodic-convergence).
  double tip_deviation_mm = -1;
  /// The same at the capture of the frame that completed convergence (its time: convergence − the vision
  /// latency): how well the servo reproduced the view, without the patient's motion during the image
  /// latency and the 0.1 s after (docs/method.md §periodic-convergence). −1 without convergence.
  double tip_deviation_image_mm = -1;
  /// The same at the first instant after convergence when the breathing is back at its phase at the view's
  /// capture, the arm holding still (docs/method.md §respiratory-compensation): how far the camera is from
  /// where the view was captured, without the organs' displacement between two phases of the breath.
  /// −1 without breathing or convergence.
  double tip_deviation_phase_mm = -1;
  double joint_deviation_mean_deg = 0, joint_deviation_std_deg = 0;  ///< final q vs. q at the target view
  double camera_motion_mm = 0;         ///< ‖Δx_{i+1}‖ from servo start to end
  double camera_rotation_deg = 0;      ///< angle-axis angle from servo start to end
  double execution_time_s = 0;         ///< servo start to convergence (simulated)
  int path_length = 0;                 ///< vertices on the executed path
  int limit_violations = 0;            ///< commanded steps past a joint position or velocity limit
  std::uint64_t seed = 0;
  std::string conditions;
  double wall_time_s = 0;              ///< how long the run took on this machine
  double simulated_time_s = 0;         ///< total simulated time of the run
  std::vector<double> vertex_switch_times_s;
  std::vector<Sample> samples;
  /// The servo before the measured one, when there was one: the repositioning scenarios' return to the overview
  /// (written as timeseries_return.csv; in no metric).
  std::vector<Sample> earlier_samples;
  std::vector<std::pair<std::string, cv::Mat>> snapshots;  ///< endoscope frames at servo start and end
  std::shared_ptr<servo::ViewGraph> graph;                 ///< the graph built (saved to DIR/NAME/graph)
};

/// metrics.json's content (the keys documented in the README).
std::string metricsJsonText(const Metrics& m);
/// timeseries.csv: a header, then one row per Sample (a servo's control steps; columns in README §"The clinical
/// scenarios").
std::string timeseriesCsvText(const std::vector<Sample>& samples);

/// Runs one scenario; writes metrics.json, timeseries.csv and figures when options.out_dir is set.
/// @throws std::runtime_error if the simulator cannot be built or results cannot be written.
/// The servo's parameters a run of @p options uses. @throws servo::SessionConfigError for a bad file or
/// override, vision::… for an unknown detector.
servo::SessionParams sessionParams(const Options& options);

/// The frames in flight @p options asks for (Options::vision_pipeline_depth, 0 resolved), 1…16.
int visionPipelineDepth(const Options& options);

Metrics run(Kind kind, const Options& options);

/// The summary table (Markdown) of several runs next to the paper's figures.
std::string summaryTable(const std::vector<Metrics>& runs);

}  // namespace pivot::scenario
