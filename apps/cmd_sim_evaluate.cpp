// `pivot evaluate`: Monte-Carlo evaluation of the clinical scenarios. N seeded trials per scenario, each a
// child process `pivot scenario NAME --seed S …` (J at a time), summarised with Wilson intervals and
// percentiles (apps/scenario/evaluation.hpp). A child that fails, crashes or hangs is a failed trial.
#include "cli_checks.hpp"
#include "command.hpp"

#include "evaluation.hpp"
#include "scenario.hpp"

#include <pivot/runtime/runtime.hpp>
#include <pivot/servo/session_config.hpp>
#include <pivot/sim/conditions.hpp>

#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <utility>

extern char** environ;

namespace pivot::apps {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct EvaluateOptions {
  int trials = 0;
  int jobs = 2;
  std::string conditions = "realistic";
  std::string scenarios;  // comma list; empty = all
  std::uint64_t seed0 = 1;
  std::string out;
  bool trocar_following = false;
  bool breathing_compensation = false;
  std::vector<std::string> overrides;
  std::vector<std::string> servo_overrides;  ///< --servo-set, passed to every trial
  double trial_timeout_s = 900.0;
  bool resume = false;
  int vision_pipeline = scenario::Options{}.vision_pipeline_depth;  ///< --vision-pipeline, passed to every trial
};

/// The frames in flight @p o's trials run with (0 resolved).
int pipelineDepthOf(const EvaluateOptions& o) {
  scenario::Options trial;
  trial.vision_pipeline_depth = o.vision_pipeline;
  return scenario::visionPipelineDepth(trial);
}

std::string readFile(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string lastLine(const fs::path& log) {
  std::ifstream in(log);
  std::string line, last;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") != std::string::npos) last = line;
  }
  return last;
}

std::string clockText(double seconds) {
  const int s = static_cast<int>(seconds + 0.5);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%d:%02d:%02d", s / 3600, s / 60 % 60, s % 60);
  return buf;
}

// SIGINT / SIGTERM: stop starting trials, kill the running ones, write the outputs of those done.
volatile std::sig_atomic_t g_stop = 0;
extern "C" void onEvaluateStopSignal(int) { g_stop = 1; }

struct Job {
  evaluation::Trial trial;
  std::vector<std::string> argv;  // of the child, argv[0] = "pivot"
  fs::path trial_dir, log;
};

struct Running {
  pid_t pid = -1;
  std::size_t job = 0;
  Clock::time_point start;
  bool timed_out = false;
};

pid_t spawn(const std::string& exe, const Job& job) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, job.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  posix_spawn_file_actions_addclose(&actions, STDIN_FILENO);
  std::vector<char*> argv;
  for (const std::string& a : job.argv) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, exe.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw std::runtime_error("cannot start '" + exe + "': " + std::strerror(rc));
  return pid;
}

// The trial's result from the child's exit status and what it wrote.
void finish(Job& job, int status, bool timed_out, double wall_s, double timeout_s) {
  evaluation::Trial& t = job.trial;
  t.wall_time_s = wall_s;
  const fs::path metrics = job.trial_dir / t.scenario / "metrics.json";
  bool reported_success = false;
  if (fs::exists(metrics)) {
    try {
      const std::string text = readFile(metrics);
      t.metrics = evaluation::flattenMetrics(text);
      reported_success = nlohmann::json::parse(text).value("success", false);
    } catch (const std::exception& e) {
      t.reason = std::string("unreadable metrics.json: ") + e.what();
    }
  }
  std::string failure;
  if (fs::exists(job.trial_dir / t.scenario / "run.json")) {
    try {
      failure = nlohmann::json::parse(readFile(job.trial_dir / t.scenario / "run.json")).value("failure", "");
    } catch (const std::exception&) {
    }
  }
  if (timed_out) {
    t.exit_code = -1;
    t.reason = "timed out after " + std::to_string(static_cast<int>(timeout_s)) + " s (killed)";
  } else if (WIFSIGNALED(status)) {
    t.exit_code = -1;
    t.reason = std::string("crashed: signal ") + std::to_string(WTERMSIG(status)) + " (" + strsignal(WTERMSIG(status)) + ")";
  } else {
    t.exit_code = WEXITSTATUS(status);
    if (t.exit_code == 0 && reported_success) {
      t.success = true;
      t.reason.clear();
    } else if (t.reason.empty()) {
      if (!failure.empty()) {
        t.reason = failure;
      } else if (t.exit_code == 2 && !t.metrics.empty()) {
        t.reason = "limit violations: " + std::to_string(static_cast<int>(t.metrics["limit_violations"]));
      } else {
        const std::string last = lastLine(job.log);
        t.reason = "exit status " + std::to_string(t.exit_code) + (last.empty() ? "" : ": " + last);
      }
    }
  }
}

// The world a run's trials ran in, from its summary.json: what must agree for trials to be pooled or resumed.
struct World {
  std::string conditions;
  bool trocar_following = false;
  bool breathing_compensation = false;
  std::string overrides;  // JSON array text
  std::string servo_overrides;  // JSON array text
  /// The servo's effective parameters (servo::toYaml); empty in records made before summary.json kept them, which
  /// then cannot be compared (a default changed since is not noticed: legacyWarning).
  std::string servo_params;
  /// Frames in flight in every trial's runtime (scenario::visionPipelineDepth); 1 in records made before
  /// summary.json kept it, which ran one frame at a time.
  int vision_pipeline_depth = 1;
  /// The servo MPD's frame (evaluation::kServoMpdFrame); evaluation::kLegacyServoMpdFrame in records made before
  /// summary.json kept it, whose MPDs counted the two crops' difference.
  std::string servo_mpd_frame = evaluation::kLegacyServoMpdFrame;
  /// The first setting in which this and @p other differ: {what, this one's, the other's}; none when the same.
  std::optional<std::array<std::string, 3>> difference(const World& other) const {
    const auto onOff = [](bool b) { return std::string(b ? "on" : "off"); };
    if (conditions != other.conditions) return std::array<std::string, 3>{"conditions", conditions, other.conditions};
    if (trocar_following != other.trocar_following) {
      return std::array<std::string, 3>{"trocar following", onOff(trocar_following), onOff(other.trocar_following)};
    }
    if (breathing_compensation != other.breathing_compensation) {
      return std::array<std::string, 3>{"breathing compensation", onOff(breathing_compensation),
                                        onOff(other.breathing_compensation)};
    }
    if (overrides != other.overrides) return std::array<std::string, 3>{"overrides", overrides, other.overrides};
    if (servo_overrides != other.servo_overrides) {
      return std::array<std::string, 3>{"servo overrides", servo_overrides, other.servo_overrides};
    }
    if (vision_pipeline_depth != other.vision_pipeline_depth) {
      return std::array<std::string, 3>{"frames in flight (vision pipeline)", std::to_string(vision_pipeline_depth),
                                        std::to_string(other.vision_pipeline_depth)};
    }
    if (servo_mpd_frame != other.servo_mpd_frame) {
      return std::array<std::string, 3>{"the servo's MPD in", servo_mpd_frame, other.servo_mpd_frame};
    }
    if (!servo_params.empty() && !other.servo_params.empty() && servo_params != other.servo_params) {
      const auto [mine, theirs] = firstDifferentLine(servo_params, other.servo_params);
      return std::array<std::string, 3>{"servo parameters", "`" + mine + "`", "`" + theirs + "`"};
    }
    return std::nullopt;
  }
  /// Said (stderr) when @p folder's record cannot be compared with this run's servo parameters.
  static void legacyWarning(const World& earlier, const World& now, const std::string& context, const std::string& folder) {
    if (earlier.servo_params.empty() != now.servo_params.empty()) {
      std::cerr << context << ": " << folder << "'s summary.json does not record the servo's parameters (made before "
                << "it kept them): make sure they are this run's (docs/evaluations/README.md)\n";
    }
  }

 private:
  // The first line in which two YAML texts of servo::toYaml differ, as "section.key: value" ("(none)" past the end).
  static std::pair<std::string, std::string> firstDifferentLine(const std::string& a, const std::string& b) {
    std::istringstream sa(a), sb(b);
    std::string la, lb, section;
    while (true) {
      const bool ga = static_cast<bool>(std::getline(sa, la)), gb = static_cast<bool>(std::getline(sb, lb));
      if (!ga && !gb) return {"(none)", "(none)"};
      if (!ga || !gb || la != lb) {
        const auto named = [&](const std::string& l) {
          if (l.empty()) return std::string("(none)");
          return l[0] == ' ' ? section + "." + l.substr(l.find_first_not_of(' ')) : l;
        };
        return {ga ? named(la) : "(none)", gb ? named(lb) : "(none)"};
      }
      if (!la.empty() && la[0] != ' ' && la.back() == ':') section = la.substr(0, la.size() - 1);
    }
  }
};

World worldOf(const fs::path& summary, const std::string& context) {
  nlohmann::json s;
  try {
    s = nlohmann::json::parse(readFile(summary));
  } catch (const std::exception& e) {
    throw std::runtime_error(context + ": " + summary.string() + " is not JSON: " + e.what());
  }
  if (!s.is_object() || !s.contains("conditions")) {
    throw std::runtime_error(context + ": " + summary.string() + " is not a pivot evaluate summary (no \"conditions\")");
  }
  return {s.value("conditions", std::string("?")), s.value("trocar_following", false),
          s.value("breathing_compensation", false), s.value("overrides", nlohmann::json::array()).dump(),
          s.value("servo_overrides", nlohmann::json::array()).dump(), s.value("servo_params", std::string()),
          s.value("vision_pipeline_depth", 1), s.value("servo_mpd_frame", std::string(evaluation::kLegacyServoMpdFrame))};
}

using TrialKey = std::pair<std::string, std::uint64_t>;  // (scenario, seed): one trial
TrialKey keyOf(const evaluation::Trial& t) { return {t.scenario, t.seed}; }

// --resume: the trials of an earlier run into the same folder (its trials.csv) that this run would repeat, when
// that run had the same conditions, trocar following and overrides; a trial cut short is not in trials.csv and
// runs again. Each one's folder under trials/ is kept. Nothing to resume from is not an error.
std::vector<evaluation::Trial> resumedTrials(const EvaluateOptions& o, const std::string& servo_params_yaml, const fs::path& out,
                                             const std::vector<Job>& jobs) {
  const fs::path csv = out / "trials.csv", summary = out / "summary.json";
  if (!fs::exists(csv)) return {};
  if (!fs::exists(summary)) throw std::runtime_error("--resume: " + csv.string() + " has no summary.json beside it");
  const World earlier_world = worldOf(summary, "--resume");
  const World now{o.conditions, o.trocar_following, o.breathing_compensation, nlohmann::json(o.overrides).dump(),
                  nlohmann::json(o.servo_overrides).dump(), servo_params_yaml, pipelineDepthOf(o),
                  evaluation::kServoMpdFrame};
  if (const auto d = earlier_world.difference(now)) {
    throw std::runtime_error("--resume: " + out.string() + " was run with " + (*d)[0] + " " + (*d)[1] + ", this run has " +
                             (*d)[2] + ": use another --out");
  }
  World::legacyWarning(earlier_world, now, "--resume", out.string());
  std::vector<evaluation::Trial> earlier;
  try {
    earlier = evaluation::parseTrialsCsv(readFile(csv));
  } catch (const std::exception& e) {
    throw std::runtime_error("--resume: " + std::string(e.what()));
  }
  std::map<TrialKey, const Job*> wanted;
  for (const Job& j : jobs) wanted[keyOf(j.trial)] = &j;
  std::vector<evaluation::Trial> kept;  // in the file's order (the order they finished in), each trial once
  std::set<TrialKey> seen;
  std::vector<TrialKey> outside;  // trials of the earlier run this run would not keep
  for (evaluation::Trial& t : earlier) {
    if (!seen.insert(keyOf(t)).second) continue;
    const auto job = wanted.find(keyOf(t));
    if (job == wanted.end()) {
      outside.push_back(keyOf(t));
      continue;
    }
    t.command = job->second->trial.command;
    kept.push_back(t);
    wanted.erase(job);
  }
  // The outputs are rewritten from this run's trials: a narrower run would drop the others from trials.csv.
  if (!outside.empty()) {
    throw std::runtime_error("--resume: " + csv.string() + " holds " + std::to_string(outside.size()) +
                             (outside.size() == 1 ? " trial" : " trials") + " outside this run's scenarios and seeds (e.g. " + outside.front().first + " seed " +
                             std::to_string(outside.front().second) +
                             "); resuming would drop them: name --scenarios, --seed0 and --trials that cover them, or "
                             "use another --out (nothing was changed)");
  }
  return kept;
}

int runEvaluate(const EvaluateOptions& o) {
  std::vector<std::string> names;
  if (o.scenarios.empty() || o.scenarios == "all") {
    for (scenario::Kind k : scenario::allKinds()) names.emplace_back(scenario::name(k));
  } else {
    std::stringstream in(o.scenarios);
    for (std::string n; std::getline(in, n, ',');) {
      if (n.empty()) continue;
      scenario::kindFromName(n);  // throws with the list of names
      names.push_back(n);
    }
    if (names.empty()) throw std::invalid_argument("--scenarios: no scenario named");
  }
  // Bad conditions would fail every child: refuse them here, with the simulator's message.
  std::string servo_params_yaml;  // the trials' effective servo parameters (summary.json servo_params)
  {
    sim::Conditions c = sim::loadConditions(o.conditions);
    for (const std::string& a : o.overrides) sim::applyConditionOverride(c, a);
    // … and so would bad servo parameters.
    scenario::Options trial;
    trial.trocar_following = o.trocar_following;
    trial.breathing_compensation = o.breathing_compensation;
    trial.servo_overrides = o.servo_overrides;
    servo_params_yaml = servo::toYaml(scenario::sessionParams(trial));
  }
  const fs::path out(o.out);
  fs::create_directories(out / "trials");
  const std::string exe = fs::read_symlink("/proc/self/exe").string();

  evaluation::EvaluationSetup setup;
  setup.conditions = o.conditions;
  setup.trocar_following = o.trocar_following;
  setup.breathing_compensation = o.breathing_compensation;
  setup.trials_per_scenario = o.trials;
  setup.seed0 = o.seed0;
  setup.jobs = o.jobs;
  setup.scenarios = names;
  setup.overrides = o.overrides;
  setup.servo_overrides = o.servo_overrides;
  setup.servo_params_yaml = servo_params_yaml;
  setup.vision_pipeline_depth = pipelineDepthOf(o);
  std::string common;  // the options every trial shares, as typed
  common += " --conditions " + evaluation::shellQuoted(o.conditions);
  if (o.trocar_following) common += " --trocar-following";
  if (o.breathing_compensation) common += " --breathing-compensation";
  for (const std::string& a : o.overrides) common += " --set " + evaluation::shellQuoted(a);
  for (const std::string& a : o.servo_overrides) common += " --servo-set " + evaluation::shellQuoted(a);
  if (o.vision_pipeline != 1) common += " --vision-pipeline " + std::to_string(o.vision_pipeline);
  setup.command_line = "pivot evaluate --trials " + std::to_string(o.trials) + " --jobs " + std::to_string(o.jobs) +
                       " --scenarios " + [&] {
                         std::string l;
                         for (const std::string& n : names) l += (l.empty() ? "" : ",") + n;
                         return l;
                       }() + " --seed0 " + std::to_string(o.seed0) + common + " --out " + evaluation::shellQuoted(o.out);

  // Seed-major order: a cut-short run still covers every scenario evenly.
  std::vector<Job> jobs;
  for (int k = 0; k < o.trials; ++k) {
    const std::uint64_t seed = o.seed0 + static_cast<std::uint64_t>(k);
    for (const std::string& name : names) {
      Job j;
      j.trial.scenario = name;
      j.trial.seed = seed;
      j.trial_dir = out / "trials" / (name + "_" + std::to_string(seed));
      j.log = out / "trials" / (name + "_" + std::to_string(seed) + ".log");
      j.argv = {"pivot", "scenario", name, "--seed", std::to_string(seed), "--conditions", o.conditions, "--out",
                j.trial_dir.string(), "--quiet", "--no-figures", "--vision-pipeline", std::to_string(o.vision_pipeline)};
      if (o.trocar_following) j.argv.emplace_back("--trocar-following");
      if (o.breathing_compensation) j.argv.emplace_back("--breathing-compensation");
      for (const std::string& a : o.overrides) {
        j.argv.emplace_back("--set");
        j.argv.push_back(a);
      }
      for (const std::string& a : o.servo_overrides) {
        j.argv.emplace_back("--servo-set");
        j.argv.push_back(a);
      }
      j.trial.command = evaluation::reproduceCommand(name, seed, o.conditions, o.trocar_following,
                                                     o.breathing_compensation, o.overrides, o.servo_overrides,
                                                     o.vision_pipeline);
      jobs.push_back(std::move(j));
    }
  }

  std::vector<evaluation::Trial> done;
  if (o.resume) {
    done = resumedTrials(o, setup.servo_params_yaml, out, jobs);
    setup.resumed_trials = static_cast<int>(done.size());
    std::set<TrialKey> finished;
    for (const evaluation::Trial& t : done) finished.insert(keyOf(t));
    std::erase_if(jobs, [&](const Job& j) { return finished.count(keyOf(j.trial)) > 0; });
  }
  const std::size_t total = done.size() + jobs.size();

  const auto t0 = Clock::now();
  const auto seconds = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
  std::vector<Running> running;
  std::size_t next = 0;
  std::fprintf(stderr, "pivot evaluate: %zu trials (%zu scenarios x %d seeds from %llu), %d at a time -> %s\n", total,
               names.size(), o.trials, static_cast<unsigned long long>(o.seed0), o.jobs, o.out.c_str());
  if (o.resume) {
    std::fprintf(stderr, "pivot evaluate: resuming: %d of %zu trials already done in %s, %zu to run\n", setup.resumed_trials,
                 total, o.out.c_str(), jobs.size());
  }
  struct sigaction stop_action {};
  stop_action.sa_handler = onEvaluateStopSignal;
  sigemptyset(&stop_action.sa_mask);
  sigaction(SIGINT, &stop_action, nullptr);
  sigaction(SIGTERM, &stop_action, nullptr);
  bool cut_short = false;
  while (next < jobs.size() || !running.empty()) {
    if (g_stop && !cut_short) {  // killed trials are not counted: the summary holds the finished ones
      cut_short = true;
      std::fprintf(stderr, "pivot evaluate: stopped; killing %zu running trials\n", running.size());
      for (const Running& r : running) kill(r.pid, SIGKILL);
      for (const Running& r : running) waitpid(r.pid, nullptr, 0);
      running.clear();
      break;
    }
    while (!g_stop && running.size() < static_cast<std::size_t>(o.jobs) && next < jobs.size()) {
      fs::remove_all(jobs[next].trial_dir);
      running.push_back({spawn(exe, jobs[next]), next, Clock::now(), false});
      ++next;
    }
    bool reaped = false;
    for (auto it = running.begin(); it != running.end();) {
      int status = 0;
      const pid_t r = waitpid(it->pid, &status, WNOHANG);
      if (r == 0) {
        if (!it->timed_out && seconds(it->start, Clock::now()) > o.trial_timeout_s) {
          kill(it->pid, SIGKILL);
          it->timed_out = true;
        }
        ++it;
        continue;
      }
      Job& job = jobs[it->job];
      if (r < 0) status = 0x7f00;  // cannot happen for our own child; recorded as a failure
      finish(job, status, it->timed_out, seconds(it->start, Clock::now()), o.trial_timeout_s);
      done.push_back(job.trial);
      const double elapsed = seconds(t0, Clock::now());
      const auto ran = static_cast<double>(done.size() - static_cast<std::size_t>(setup.resumed_trials));
      const double eta = elapsed / ran * static_cast<double>(total - done.size());
      std::fprintf(stderr, "[%zu/%zu] %s seed %llu: %s (%.1f s)  elapsed %s, ETA %s\n", done.size(), total,
                   job.trial.scenario.c_str(), static_cast<unsigned long long>(job.trial.seed),
                   job.trial.success ? "success" : ("FAILED: " + job.trial.reason).c_str(), job.trial.wall_time_s,
                   clockText(elapsed).c_str(), clockText(eta).c_str());
      it = running.erase(it);
      reaped = true;
    }
    if (reaped) {  // the outputs are current after every trial: a run cut short still has its summary
      setup.wall_time_s = seconds(t0, Clock::now());
      evaluation::writeOutputs(done, setup, out.string());
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  setup.wall_time_s = seconds(t0, Clock::now());
  evaluation::writeOutputs(done, setup, out.string());
  int ok = 0;
  for (const evaluation::Trial& t : done) ok += t.success ? 1 : 0;
  if (cut_short) {
    std::fprintf(stderr, "pivot evaluate: cut short after %zu of %zu trials (outputs cover those; --resume runs the rest)\n",
                 done.size(), total);
    return 130;
  }
  const std::size_t ran = done.size() - static_cast<std::size_t>(setup.resumed_trials);
  std::fprintf(stderr, "%d of %zu trials succeeded; %zu run in %s (%.2f trials/min) -> %s/summary.json, trials.csv, report.md\n",
               ok, done.size(), ran, clockText(setup.wall_time_s).c_str(),
               setup.wall_time_s > 0 ? static_cast<double>(ran) / (setup.wall_time_s / 60.0) : 0.0, o.out.c_str());
  std::printf("%s", evaluation::reportMarkdown(done, setup).c_str());
  return ok == static_cast<int>(done.size()) ? 0 : 2;
}

struct PoolOptions {
  std::vector<std::string> runs;
  std::string out;
};

// `pivot evaluate-pool RUN… --out DIR`: one summary, trials.csv, report and figures over several runs of the same
// world (seed ranges run apart, on other machines, or resumed), each (scenario, seed) counted once.
int runPool(const PoolOptions& o) {
  const fs::path out(o.out);
  for (const char* f : {"summary.json", "trials.csv", "report.md"}) {
    if (fs::exists(out / f)) {
      throw std::runtime_error("--out " + o.out + " already holds " + f + ": pool into a new folder (nothing was overwritten)");
    }
  }
  std::vector<std::vector<evaluation::Trial>> runs;
  std::optional<World> world;
  std::string first;
  std::set<std::string> names;
  for (const std::string& run : o.runs) {
    const fs::path dir(run), summary = dir / "summary.json", csv = dir / "trials.csv";
    if (!fs::is_directory(dir)) throw std::runtime_error(run + ": not a folder");
    if (!fs::exists(summary) || !fs::exists(csv)) {
      throw std::runtime_error(run + ": not a pivot evaluate folder (needs summary.json and trials.csv)");
    }
    const World w = worldOf(summary, run);
    if (!world) {
      world = w;
      first = run;
    } else if (const auto d = w.difference(*world)) {
      throw std::runtime_error(run + " was run with " + (*d)[0] + " " + (*d)[1] + ", " + first + " with " + (*d)[2] +
                               ": runs of different worlds are not pooled");
    } else {
      World::legacyWarning(*world, w, "evaluate-pool", world->servo_params.empty() ? first : run);
      if (world->servo_params.empty()) world->servo_params = w.servo_params;
    }
    std::vector<evaluation::Trial> trials;
    try {
      trials = evaluation::parseTrialsCsv(readFile(csv));
    } catch (const std::exception& e) {
      throw std::runtime_error(csv.string() + ": " + e.what());
    }
    for (evaluation::Trial& t : trials) names.insert(t.scenario);
    runs.push_back(std::move(trials));
  }
  evaluation::EvaluationSetup setup;
  setup.conditions = world->conditions;
  setup.trocar_following = world->trocar_following;
  setup.breathing_compensation = world->breathing_compensation;
  setup.overrides = nlohmann::json::parse(world->overrides).get<std::vector<std::string>>();
  setup.servo_overrides = nlohmann::json::parse(world->servo_overrides).get<std::vector<std::string>>();
  setup.servo_params_yaml = world->servo_params;
  setup.vision_pipeline_depth = world->vision_pipeline_depth;
  setup.servo_mpd_frame = world->servo_mpd_frame;
  setup.pooled_from = o.runs;
  std::vector<evaluation::Trial> pooled = evaluation::poolTrials(runs, setup.duplicates_dropped);
  for (evaluation::Trial& t : pooled) {
    t.command = evaluation::reproduceCommand(t.scenario, t.seed, setup.conditions, setup.trocar_following,
                                             setup.breathing_compensation, setup.overrides, setup.servo_overrides,
                                             setup.vision_pipeline_depth);
  }
  for (scenario::Kind k : scenario::allKinds()) {  // the scenarios' own order, then any other names
    if (names.erase(std::string(scenario::name(k)))) setup.scenarios.emplace_back(scenario::name(k));
  }
  setup.scenarios.insert(setup.scenarios.end(), names.begin(), names.end());
  std::map<std::string, int> per_scenario;
  for (const evaluation::Trial& t : pooled) setup.trials_per_scenario = std::max(setup.trials_per_scenario, ++per_scenario[t.scenario]);
  setup.seed0 = 0;
  setup.jobs = 0;
  setup.command_line = "pivot evaluate-pool";
  for (const std::string& r : o.runs) setup.command_line += " " + evaluation::shellQuoted(r);
  setup.command_line += " --out " + evaluation::shellQuoted(o.out);
  fs::create_directories(out);
  evaluation::writeOutputs(pooled, setup, out.string());
  int ok = 0;
  for (const evaluation::Trial& t : pooled) ok += t.success ? 1 : 0;
  std::fprintf(stderr, "pivot evaluate-pool: %zu runs, %zu trials (%d repeated ones left out), %d succeeded -> %s/summary.json, trials.csv, report.md\n",
               o.runs.size(), pooled.size(), setup.duplicates_dropped, ok, o.out.c_str());
  std::printf("%s", evaluation::reportMarkdown(pooled, setup).c_str());
  return 0;
}

const Command evaluate_command{
    "evaluate", "Monte-Carlo evaluation: N seeded trials per scenario in worker processes, success rates and metric percentiles",
    [](CLI::App& app) -> RunFunction {
      auto o = std::make_shared<EvaluateOptions>();
      app.add_option("--trials", o->trials, "trials (seeds) per scenario")->required()->check(CLI::Range(1, 100000));
      app.add_option("--jobs", o->jobs, "trials run at a time (child processes)")->check(CLI::Range(1, 256))->capture_default_str();
      app.add_option("--conditions", o->conditions, "the simulated world: ideal, realistic, harsh, or a conditions YAML file")
          ->capture_default_str();
      app.add_option("--scenarios", o->scenarios,
                     "comma-separated scenarios (any-to-any, tool-motion, reposition-cw, reposition-ccw, reposition-tilt; default all)");
      app.add_option("--seed0", o->seed0, "first seed; trial k runs seed seed0 + k")->capture_default_str();
      app.add_option("--out", o->out, "results folder: summary.json, trials.csv, report.md, hist_*.png, trials/")->required();
      app.add_flag("--trocar-following", o->trocar_following, "run every trial with trocar following (pivot scenario --trocar-following)");
      app.add_flag("--breathing-compensation", o->breathing_compensation,
                   "run every trial with respiratory compensation (pivot scenario --breathing-compensation)");
      app.add_option("--set", o->overrides, "override one condition in every trial, e.g. --set patient.port_amplitude_m=0.003 (repeatable)");
      app.add_option("--servo-set", o->servo_overrides,
                     "override one servo parameter in every trial (pivot scenario --servo-set), e.g. --servo-set "
                     "trocar_follower.dead_band_n=0.1 (repeatable)");
      app.add_option("--vision-pipeline", o->vision_pipeline,
                     "frames in flight in every trial (pivot scenario --vision-pipeline): 1 = one at a time, 0 = every frame")
          ->check(CLI::Range(0, runtime::kMaxVisionPipelineDepth))
          ->capture_default_str();
      app.add_flag("--resume", o->resume,
                   "keep the trials an earlier run into --out already finished (same conditions, following, compensation, "
                   "overrides, servo parameters, frames in flight) "
                   "and run only the rest");
      app.add_option("--trial-timeout", o->trial_timeout_s, "wall-clock seconds before a trial is killed and counted as failed")
          ->check(finiteIn(1.0, 86400.0))
          ->capture_default_str();
      app.footer(
          "Each trial is reproducible with the command listed in report.md (pivot scenario NAME --seed S --conditions C).\n"
          "Exit status: 0 when every trial succeeded, 2 when one failed, 1 on an error.");
      return [o] { return runEvaluate(*o); };
    }};

const Command pool_command{
    "evaluate-pool", "Pool several pivot evaluate runs of the same world into one summary, trials.csv and report",
    [](CLI::App& app) -> RunFunction {
      auto o = std::make_shared<PoolOptions>();
      app.add_option("runs", o->runs, "pivot evaluate output folders (summary.json + trials.csv), in order of precedence")
          ->required()
          ->expected(1, -1);
      app.add_option("--out", o->out, "new folder for the pooled summary.json, trials.csv, report.md, hist_*.png")->required();
      app.footer(
          "Runs must share conditions, trocar following and --set overrides. A (scenario, seed) in several runs counts once,\n"
          "from the first run listed. Percentiles and Wilson intervals as pivot evaluate computes them. Exit status 0, 1 on an error.");
      return [o] { return runPool(*o); };
    }};

}  // namespace
}  // namespace pivot::apps
