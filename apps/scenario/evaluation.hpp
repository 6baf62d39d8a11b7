#pragma once
/// @file
/// `pivot evaluate`'s statistics and outputs: N seeded trials per scenario (each one `pivot scenario`
/// child process) summarised as success rates with Wilson intervals and percentiles of every metric,
/// written as summary.json, trials.csv, report.md and histogram PNGs.
///
///   std::vector<evaluation::Trial> trials = …;          // one per child, metrics from its metrics.json
///   evaluation::writeOutputs(trials, setup, "results/eval");

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace pivot::evaluation {

/// A two-sided confidence interval of a proportion.
struct Interval {
  double low = 0.0, high = 1.0;
};

/// Wilson score interval of @p successes out of @p trials at the normal quantile @p z (1.96: 95 %).
/// trials = 0 gives [0, 1]. @throws std::invalid_argument when successes ∉ [0, trials] or z ≤ 0.
Interval wilsonInterval(int successes, int trials, double z = 1.959963984540054);

/// The @p p-th percentile (p ∈ [0, 100]) by linear interpolation between closest ranks (the
/// "type 7" definition of R and NumPy's default): rank (n − 1) p / 100. NaN for no values; NaNs in
/// @p values are ignored. @throws std::invalid_argument for p outside [0, 100].
double percentile(std::vector<double> values, double p);

/// The numeric leaves of a metrics.json, flattened with dots ("rcm_deviation_true_mm.max"); booleans,
/// strings, arrays and the seed are left out. @throws std::runtime_error when @p json_text is not JSON.
std::map<std::string, double> flattenMetrics(const std::string& json_text);

/// One trial: a child process `pivot scenario SCENARIO --seed SEED …`.
struct Trial {
  std::string scenario;
  std::uint64_t seed = 0;
  bool success = false;
  std::string reason;          ///< why it failed (the scenario's failure, an exit status, a signal); "" on success
  int exit_code = -1;          ///< the child's exit status (−1 when killed by a signal)
  double wall_time_s = 0.0;
  std::string command;         ///< the command that reproduces it
  std::map<std::string, double> metrics;  ///< flattened metrics.json (empty when the child wrote none)
};

/// The frame of the servo's MPD in this build's trials (summary.json `servo_mpd_frame`; docs/method.md §mpd): the
/// target's processed pixels. Records without the key were made before, when the MPD was in the live image's own
/// pixels and counted the two crops' difference (kLegacyServoMpdFrame); their MPDs do not pool with these.
inline constexpr const char* kServoMpdFrame = "target_pixels";
inline constexpr const char* kLegacyServoMpdFrame = "live_pixels";

/// What was run, for the outputs' headers.
struct EvaluationSetup {
  std::string conditions = "realistic";
  bool trocar_following = false;
  bool breathing_compensation = false;  ///< pivot scenario --breathing-compensation
  int trials_per_scenario = 0;
  std::uint64_t seed0 = 1;
  int jobs = 1;
  std::vector<std::string> scenarios;
  std::vector<std::string> overrides;  ///< the --set overrides every trial ran with
  std::vector<std::string> servo_overrides;  ///< the --servo-set overrides every trial ran with
  /// The servo's effective parameters every trial ran with (servo::toYaml: defaults, options and overrides); empty
  /// for records made before summary.json kept them.
  std::string servo_params_yaml;
  /// Frames in flight in every trial's runtime (scenario::visionPipelineDepth; 1 in records made before it was kept).
  int vision_pipeline_depth = 1;
  std::string servo_mpd_frame = kServoMpdFrame;  ///< kServoMpdFrame, or a pooled record's own
  std::string command_line;    ///< how evaluate was called
  double wall_time_s = 0.0;    ///< this run of the evaluation
  int resumed_trials = 0;      ///< trials taken over from an earlier run of the same folder (--resume)
  std::vector<std::string> pooled_from;  ///< the run folders `pivot evaluate-pool` merged (empty for a run)
  int duplicates_dropped = 0;  ///< pooled: trials whose (scenario, seed) an earlier folder already had
};

/// @p s quoted for a POSIX shell when it needs it (spaces, quotes, metacharacters).
std::string shellQuoted(const std::string& s);
/// The command that reproduces one trial: `pivot scenario NAME --seed S --conditions C [--trocar-following]
/// [--breathing-compensation] [--set A]… [--servo-set B]… --out results/`.
/// @param vision_pipeline pivot scenario --vision-pipeline (named only when not 1, the default)
std::string reproduceCommand(const std::string& scenario, std::uint64_t seed, const std::string& conditions,
                             bool trocar_following, bool breathing_compensation,
                             const std::vector<std::string>& overrides,
                             const std::vector<std::string>& servo_overrides = {}, int vision_pipeline = 1);
/// Pools the trials of several runs of the same world: each (scenario, seed) once, from the first run that has
/// it (runs in the order given, each in its own order); @p duplicates counts the ones left out.
std::vector<Trial> poolTrials(const std::vector<std::vector<Trial>>& runs, int& duplicates);

/// The metrics that get a histogram and a column in report.md's table: key, title, unit.
struct ReportedMetric {
  std::string key, title, unit;
};
const std::vector<ReportedMetric>& reportedMetrics();

/// summary.json's text: per scenario trials, successes, success_rate, success_rate_ci95 [low, high],
/// failures [{seed, reason, command}] and, per metric, {p50, p95, max} over the trials that wrote metrics.
std::string summaryJson(const std::vector<Trial>& trials, const EvaluationSetup& setup);
/// trials.csv: one row per trial, one column per metric (the union over trials; empty when missing).
std::string trialsCsv(const std::vector<Trial>& trials);
/// The trials of a trials.csv written by trialsCsv (Trial::command is not in the file and stays empty).
/// @throws std::runtime_error naming the line when the text is not such a file (header, field count, numbers).
std::vector<Trial> parseTrialsCsv(const std::string& text);
/// report.md: the table, every failure with its seed, reason and reproducing command, the figures.
std::string reportMarkdown(const std::vector<Trial>& trials, const EvaluationSetup& setup);
/// Writes summary.json, trials.csv, report.md and hist_<metric>.png (OpenCV drawing) into @p dir.
/// @throws std::runtime_error when a file cannot be written.
void writeOutputs(const std::vector<Trial>& trials, const EvaluationSetup& setup, const std::string& dir);

}  // namespace pivot::evaluation
