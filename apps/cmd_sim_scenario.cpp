// `pivot scenario`: the paper's clinical protocol in the simulator, measured as the paper measured it.
#include "cli_checks.hpp"
#include "command.hpp"

#include "scenario.hpp"

#include <pivot/runtime/runtime.hpp>
#include <pivot/servo/session_config.hpp>

#if PIVOT_HAVE_DDS
#include <pivot/dds/backends.hpp>
#endif

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

namespace pivot::apps {
namespace {

struct ScenarioOptions {
  std::string name;
  std::string out = "results";
  std::uint64_t seed = 1;
  std::string detector = "sift";
  bool no_figures = false;
  double latency_s = scenario::Options{}.vision_latency_s;
  int pipeline_depth = scenario::Options{}.vision_pipeline_depth;
  bool quiet = false;
  std::string robot;
  std::string conditions = "realistic";
  std::vector<std::string> overrides;
  bool trocar_following = false;
  bool breathing_compensation = false;
  double view_jitter = scenario::Options{}.view_jitter;
  double mpd_final_px = scenario::Options{}.mpd_final_px;
  std::string servo_file;
  std::vector<std::string> servo_overrides;
  bool print_servo_params = false;
  bool dds = false;      ///< the simulator in a child process (pivot sim-serve), reached only through DDS
  int dds_domain = -1;   ///< its DDS domain (default ROS_DOMAIN_ID or 0)
};

int runScenario(const ScenarioOptions& o) {
  std::vector<scenario::Kind> kinds;
  if (o.name == "all") {
    kinds = scenario::allKinds();
  } else {
    kinds = {scenario::kindFromName(o.name)};
  }
  scenario::Options options;
  options.seed = o.seed;
  options.detector = o.detector;
  options.out_dir = o.out;
  options.write_figures = !o.no_figures;
  options.vision_latency_s = o.latency_s;
  options.vision_pipeline_depth = o.pipeline_depth;
  options.urdf_path = o.robot;
  options.conditions = o.conditions;
  options.condition_overrides = o.overrides;
  options.trocar_following = o.trocar_following;
  options.breathing_compensation = o.breathing_compensation;
  options.view_jitter = o.view_jitter;
  options.mpd_final_px = o.mpd_final_px;
  options.servo_params_file = o.servo_file;
  options.servo_overrides = o.servo_overrides;
  // A bad servo parameter is an error before anything runs.
  const servo::SessionParams session = scenario::sessionParams(options);
  if (o.print_servo_params) {
    std::cout << servo::toYaml(session);
    return 0;
  }
#if PIVOT_HAVE_DDS
  if (o.dds) {
    options.make_backends = [o](const runtime::BackendRequest& request) {
      dds::SimServeOptions serve;
      serve.pivot_executable = std::filesystem::read_symlink("/proc/self/exe").string();
      serve.domain = o.dds_domain >= 0 ? o.dds_domain : dds::domainIdFromEnvironment();
      serve.extra_arguments = {"--insert", "0"};  // the scenario starts at the arm's start pose (URDF passed by the request)
      return dds::makeSimServeBackends(request, serve);
    };
  }
#endif
  if (!o.quiet) options.progress = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };

  std::vector<scenario::Metrics> runs;
  bool all_ok = true;
  for (const scenario::Kind kind : kinds) {
    runs.push_back(scenario::run(kind, options));
    all_ok = all_ok && runs.back().success;
    std::fprintf(stderr, "%s: %s -> %s/%s/metrics.json\n", scenario::name(kind), runs.back().success ? "success" : "FAILED",
                 o.out.c_str(), scenario::name(kind));
  }
  const std::string table = scenario::summaryTable(runs);
  std::cout << table;
  if (o.name == "all") {
    std::ofstream out(std::filesystem::path(o.out) / "summary.md");
    out << "# pivot scenario all (seed " << o.seed << ", " << o.detector << ", conditions " << o.conditions
        << (o.trocar_following ? ", trocar following" : "") << (o.breathing_compensation ? ", breathing compensation" : "")
        << ")\n\n" << table;
    if (!out) throw std::runtime_error("cannot write " + o.out + "/summary.md");
  }
  return all_ok ? 0 : 2;
}

const Command scenario_command{
    "scenario", "Run the paper's clinical scenarios in the simulator and measure them",
    [](CLI::App& app) -> RunFunction {
      auto o = std::make_shared<ScenarioOptions>();
      app.add_option("NAME", o->name, "any-to-any | tool-motion | reposition-cw | reposition-ccw | reposition-tilt | all")
          ->required()
          ->check(CLI::IsMember({"any-to-any", "tool-motion", "reposition-cw", "reposition-ccw", "reposition-tilt", "all"}));
      app.add_option("--out", o->out, "results folder (DIR/NAME/metrics.json, timeseries.csv, figures)")->capture_default_str();
      app.add_option("--seed", o->seed,
                     "seed of the trial: sensor noise, the conditions' error draws, breathing phase, tissue texture, "
                     "view positions (teleoperation jitter), instrument paths")
          ->capture_default_str();
      app.add_option("--view-jitter", o->view_jitter, "relative jitter of the scripted teleoperation that places the views (0 = none)")
          ->check(finiteIn(0.0, 0.5))
          ->capture_default_str();
      app.add_flag("--trocar-following", o->trocar_following, kTrocarFollowingHelp);
      app.add_flag("--breathing-compensation", o->breathing_compensation, kBreathingCompensationHelp);
      app.add_option("--mpd-final", o->mpd_final_px,
                     "final convergence: the servo's MPD below this on 5 consecutive frames (px; the paper's 1.5, at most the "
                     "intermediate vertices' 5; docs/method.md §D20)")
          ->check(finiteIn(0.1, 5.0))
          ->capture_default_str();
      app.add_option("--detector", o->detector, "feature detector")->check(CLI::IsMember({"sift", "orb", "akaze"}))->capture_default_str();
      app.add_option("--vision-latency", o->latency_s, "simulated image-to-task-error latency (s)")
          ->check(finiteIn(0.0, 1.0))
          ->capture_default_str();
      app.add_option("--vision-pipeline", o->pipeline_depth,
                     "frames in flight at once: 1 = one at a time, the frames arriving meanwhile skipped (one frame in three at "
                     "the default latency); 0 = every frame is analysed (latency × 30 Hz + 1 in flight); N = N in flight")
          ->check(CLI::Range(0, runtime::kMaxVisionPipelineDepth))
          ->capture_default_str();
      app.add_option("--robot", o->robot,
                     "URDF of the arm carrying the tilt scope (default: the LBR Med 7, models/lbr_med7_r800_storz.urdf); "
                     "the world and the controller are built from it, the start pose by robot::startConfiguration")
          ->check(CLI::ExistingFile);
      app.add_option("--conditions", o->conditions, "the simulated world: ideal, realistic (default), harsh, or a conditions YAML file")
          ->capture_default_str();
      app.add_option("--set", o->overrides, "override one condition, e.g. --set patient.breathing_rate_per_min=15 (repeatable)");
      addServoParamOptions(app, o->servo_file, o->servo_overrides);
      app.add_flag("--print-servo-params", o->print_servo_params,
                   "print the servo's parameters (YAML, every key --servo and --servo-set take) with the options given, and exit");
      app.add_flag("--no-figures", o->no_figures, "skip the PNG figures");
      app.add_flag("--quiet", o->quiet, "no progress lines");
#if PIVOT_HAVE_DDS
      app.add_flag("--dds", o->dds,
                   "run the simulator as `pivot sim-serve` in a child process and reach it only through DDS (wall-clock time)");
      app.add_option("--dds-domain", o->dds_domain, "DDS domain id for --dds (default: ROS_DOMAIN_ID or 0)");
#endif
      app.footer("Exit status: 0 when every scenario succeeded, 2 when one failed, 1 on an error.");
      return [o] { return runScenario(*o); };
    }};

}  // namespace
}  // namespace pivot::apps
