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
  std::uint64_t seed = 1;             ///< sensor noise, the conditions' draws and instrument paths; the texture is fixed
  /// The simulated world's conditions: ideal, realistic (default), harsh, or a conditions YAML file.
  std::string conditions = "realistic";
  std::vector<std::string> condition_overrides;  ///< "section.field=value"
  std::string detector = "sift";      ///< sift | orb | akaze
  std::string out_dir;                ///< results go to out_dir/<name>/; empty: nothing written
  bool write_figures = true;
  double servo_timeout_s = 40.0;      ///< simulated seconds before a servo counts as failed
  /// Time from a frame's capture to its task error reaching the controller (image processing on one
  /// worker; frames arriving meanwhile are skipped). Simulated, so results do not depend on this machine.
  /// Two camera periods: one for the capture chain (camera head → capture card → memory: one to two frames
  /// on clinical video hardware; the simulator delivers a frame at its capture time) and one for pivot's
  /// own vision, which keeps up with the 30 Hz camera (16 ms CPU per frame on average, 34 ms on the 7 % of
  /// frames that re-detect; bench_vision BM_RealSequenceVsBaseline). The authors' pipeline gave them about
  /// 7 Hz (docs/method.md §rates); `--vision-latency 0.14` models that.
  double vision_latency_s = 2.0 / sim::Options{}.camera_rate_hz;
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
  double rcm_deviation_m = 0.0;      ///< ground truth
  servo::Vector6d task_error = servo::Vector6d::Zero();
  double mpd_px = -1.0;
  int current_vertex = -1, target_vertex = -1, next_vertex = -1;
  robot::JointVector q;
  Eigen::Vector3d camera_position = Eigen::Vector3d::Zero();
};

/// The metrics of one scenario, defined as in the paper (§clin_res, Tab. repositioning).
struct Metrics {
  std::string scenario;
  bool success = false;
  std::string failure;                 ///< why not, when success is false
  double rcm_max_mm = 0, rcm_mean_mm = 0, rcm_std_mm = 0;   ///< during the servo
  double final_mpd_mean_px = -1, final_mpd_std_px = 0;      ///< over the frames confirming convergence
  double final_paper_mpd_mean_px = -1, final_paper_mpd_std_px = 0;  ///< the paper's MPD, same frames
  double tip_deviation_mm = -1;        ///< final camera position vs. the pose that gives the target view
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
  std::vector<std::pair<std::string, cv::Mat>> snapshots;  ///< endoscope frames at servo start and end
  std::shared_ptr<servo::ViewGraph> graph;                 ///< the graph built (saved to DIR/NAME/graph)
};

/// Runs one scenario; writes metrics.json, timeseries.csv and figures when options.out_dir is set.
/// @throws std::runtime_error if the simulator cannot be built or results cannot be written.
Metrics run(Kind kind, const Options& options);

/// The summary table (Markdown) of several runs next to the paper's figures.
std::string summaryTable(const std::vector<Metrics>& runs);

}  // namespace pivot::scenario
