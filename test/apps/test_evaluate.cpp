// `pivot evaluate` end to end: the real binary runs seeded trials as child processes and writes
// summary.json, trials.csv, report.md and the histograms; a child that hangs is a failed trial, not a
// crash of evaluate.
#include "cli_run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace {
namespace fs = std::filesystem;

using pivot::test::CliRun;
using pivot::test::pivot;

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("pivot-evaluate-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(d);
  return d;
}

TEST(Evaluate, TwoTrialsOfTheShortestScenarioWriteEveryOutput) {
  const fs::path dir = tempDir("two");
  // The ideal world renders and analyses fastest; the files and keys do not depend on the conditions.
  const CliRun r = pivot("evaluate --trials 2 --jobs 2 --scenarios any-to-any --seed0 3 --conditions ideal --out '" + dir.string() + "'");
  std::fprintf(stderr, "%s", r.output.c_str());
  ASSERT_TRUE(r.exit_code == 0 || r.exit_code == 2) << r.output;
  EXPECT_NE(r.output.find("ETA"), std::string::npos);
  const nlohmann::json summary = nlohmann::json::parse(read(dir / "summary.json"));
  EXPECT_EQ(summary["conditions"], "ideal");
  EXPECT_EQ(summary["trocar_following"], false);
  EXPECT_EQ(summary["breathing_compensation"], false);
  const nlohmann::json& s = summary["scenarios"]["any-to-any"];
  EXPECT_EQ(s["trials"], 2);
  EXPECT_EQ(s["successes"].get<int>() == 2, r.exit_code == 0);
  EXPECT_EQ(s["success_rate_ci95"].size(), 2u);
  EXPECT_EQ(s["failures"].size(), 2u - s["successes"].get<std::size_t>());
  for (const char* key : {"rcm_deviation_true_mm.max", "rcm_deviation_mm.max", "wall_force_n.max", "final_mpd_px.mean",
                          "tip_deviation_mm", "tip_deviation_image_mm", "execution_time_s", "limit_violations"}) {
    ASSERT_TRUE(s["metrics"].contains(key)) << key;
    for (const char* p : {"p50", "p95", "max"}) EXPECT_TRUE(s["metrics"][key][p].is_number()) << key << " " << p;
  }
  const std::string csv = read(dir / "trials.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 3);
  EXPECT_NE(csv.find("any-to-any,3,"), std::string::npos);
  EXPECT_NE(csv.find("any-to-any,4,"), std::string::npos);
  const std::string report = read(dir / "report.md");
  EXPECT_NE(report.find("| any-to-any |"), std::string::npos);
  for (const char* png : {"hist_rcm_deviation_true_mm_max.png", "hist_wall_force_n_max.png", "hist_final_mpd_px_mean.png",
                          "hist_tip_deviation_mm.png", "hist_tip_deviation_image_mm.png", "hist_execution_time_s.png"}) {
    EXPECT_GT(fs::file_size(dir / png), 1000u) << png;
  }
  EXPECT_TRUE(fs::exists(dir / "trials" / "any-to-any_3" / "any-to-any" / "metrics.json"));
  // The servo's parameters of the trial, beside its metrics (the defaults here).
  EXPECT_NE(read(dir / "trials" / "any-to-any_3" / "any-to-any" / "servo_params.yaml").find("mpd_final_px: 1.5\n"), std::string::npos);
  EXPECT_EQ(summary["servo_overrides"], nlohmann::json::array());
  // … and the effective parameters in summary.json, which --resume compares.
  const std::string servo_params = summary["servo_params"].get<std::string>();
  EXPECT_NE(servo_params.find("trocar_follower:\n"), std::string::npos) << servo_params;
  EXPECT_NE(servo_params.find("\n  dead_band_n: 0.15\n"), std::string::npos) << servo_params;

  // --resume with nothing left to run keeps every trial as it was; another world is refused, nothing lost.
  const std::string again = "evaluate --trials 2 --jobs 2 --scenarios any-to-any --seed0 3 --resume --out '" + dir.string() + "'";
  // Another world: refused (exit 1) with the first difference named, trials.csv untouched.
  const auto expectRefused = [&](const std::string& args, const std::string& message) {
    const CliRun run = pivot(again + args);
    EXPECT_EQ(run.exit_code, 1) << args;
    EXPECT_NE(run.output.find(message), std::string::npos) << run.output;
    EXPECT_EQ(read(dir / "trials.csv"), csv) << args;
  };
  const CliRun resumed = pivot(again + " --conditions ideal");
  EXPECT_EQ(resumed.exit_code, r.exit_code) << resumed.output;
  EXPECT_NE(resumed.output.find("resuming: 2 of 2 trials already done"), std::string::npos) << resumed.output;
  EXPECT_EQ(read(dir / "trials.csv"), csv);
  EXPECT_EQ(nlohmann::json::parse(read(dir / "summary.json"))["resumed_trials"], 2);
  expectRefused(" --conditions realistic", "was run with conditions ideal, this run has realistic");
  expectRefused(" --conditions ideal --breathing-compensation",
                "was run with breathing compensation off, this run has on");
  expectRefused(" --conditions ideal --servo-set trocar_follower.dead_band_n=0.1",
                "was run with servo overrides [], this run has [\"trocar_follower.dead_band_n=0.1\"]");
  // A record whose effective parameters differ (a default changed between builds) is refused by the first that
  // differs; one made before summary.json kept them is resumed with a warning.
  {
    const std::string kept = read(dir / "summary.json");
    nlohmann::json edited = nlohmann::json::parse(kept);
    std::string changed = servo_params;
    changed.replace(changed.find("  dead_band_n: 0.15\n"), 20, "  dead_band_n: 0\n");
    edited["servo_params"] = changed;
    std::ofstream(dir / "summary.json") << edited.dump(2);
    expectRefused(" --conditions ideal",
                  "was run with servo parameters `trocar_follower.dead_band_n: 0`, this run has "
                  "`trocar_follower.dead_band_n: 0.15`");
    // One whose trials analysed every frame (three in flight) is another world too; a record made before
    // summary.json kept the frames in flight has no key, and ran one at a time: this run's default.
    nlohmann::json pipelined = nlohmann::json::parse(kept);
    EXPECT_EQ(pipelined["vision_pipeline_depth"], 1);
    pipelined["vision_pipeline_depth"] = 3;
    std::ofstream(dir / "summary.json") << pipelined.dump(2);
    expectRefused(" --conditions ideal", "was run with frames in flight (vision pipeline) 3, this run has 1");
    // A record made before summary.json kept the servo MPD's frame measured it in the live image's pixels
    // (docs/method.md §mpd): another world.
    nlohmann::json live_pixels = nlohmann::json::parse(kept);
    EXPECT_EQ(live_pixels["servo_mpd_frame"], "target_pixels");
    live_pixels.erase("servo_mpd_frame");
    std::ofstream(dir / "summary.json") << live_pixels.dump(2);
    expectRefused(" --conditions ideal", "was run with the servo's MPD in live_pixels, this run has target_pixels");
    std::ofstream(dir / "summary.json") << pipelined.dump(2);
    const CliRun every_frame_too = pivot(again + " --conditions ideal --vision-pipeline 0");  // 0 = ⌈2⌉ + 1 = 3
    EXPECT_EQ(every_frame_too.exit_code, r.exit_code) << every_frame_too.output;
    EXPECT_NE(every_frame_too.output.find("resuming: 2 of 2 trials already done"), std::string::npos) << every_frame_too.output;
    EXPECT_EQ(read(dir / "trials.csv"), csv);
    edited.erase("servo_params");
    std::ofstream(dir / "summary.json") << edited.dump(2);
    const CliRun legacy = pivot(again + " --conditions ideal");
    EXPECT_EQ(legacy.exit_code, r.exit_code) << legacy.output;
    EXPECT_NE(legacy.output.find("summary.json does not record the servo's parameters"), std::string::npos) << legacy.output;
    EXPECT_EQ(read(dir / "trials.csv"), csv);
    EXPECT_EQ(nlohmann::json::parse(read(dir / "summary.json"))["servo_params"], servo_params);
  }
  // A narrower run would rewrite the outputs without the trials it leaves out: refused, nothing lost.
  const CliRun narrower = pivot("evaluate --trials 1 --jobs 2 --scenarios any-to-any --seed0 3 --resume --conditions ideal --out '" +
                                dir.string() + "'");
  EXPECT_EQ(narrower.exit_code, 1);
  EXPECT_NE(narrower.output.find("holds 1 trial outside this run's scenarios and seeds (e.g. any-to-any seed 4)"),
            std::string::npos)
      << narrower.output;
  EXPECT_EQ(read(dir / "trials.csv"), csv);
  fs::remove_all(dir);
}

TEST(Evaluate, AHungTrialIsAFailedTrialWithItsReason) {
  const fs::path dir = tempDir("hung");
  const CliRun r = pivot("evaluate --trials 1 --scenarios reposition-tilt --trial-timeout 1 --out '" + dir.string() + "'");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  const nlohmann::json summary = nlohmann::json::parse(read(dir / "summary.json"));
  const nlohmann::json& s = summary["scenarios"]["reposition-tilt"];
  EXPECT_EQ(s["trials"], 1);
  EXPECT_EQ(s["successes"], 0);
  ASSERT_EQ(s["failures"].size(), 1u);
  EXPECT_NE(s["failures"][0]["reason"].get<std::string>().find("timed out"), std::string::npos);
  EXPECT_NE(s["failures"][0]["command"].get<std::string>().find("pivot scenario reposition-tilt --seed 1 --conditions realistic"),
            std::string::npos);
  EXPECT_NE(read(dir / "report.md").find("reposition-tilt, seed 1: timed out"), std::string::npos);

  // --resume with one more seed runs only that one (it hangs too) and keeps the first.
  const CliRun more =
      pivot("evaluate --trials 2 --scenarios reposition-tilt --trial-timeout 1 --resume --out '" + dir.string() + "'");
  EXPECT_EQ(more.exit_code, 2) << more.output;
  EXPECT_NE(more.output.find("resuming: 1 of 2 trials already done"), std::string::npos) << more.output;
  EXPECT_NE(more.output.find("[2/2] reposition-tilt seed 2"), std::string::npos) << more.output;
  EXPECT_EQ(more.output.find("[1/2]"), std::string::npos) << more.output;  // seed 1 did not run again
  const nlohmann::json resumed = nlohmann::json::parse(read(dir / "summary.json"));
  EXPECT_EQ(resumed["resumed_trials"], 1);
  EXPECT_EQ(resumed["scenarios"]["reposition-tilt"]["trials"], 2);
  EXPECT_EQ(resumed["scenarios"]["reposition-tilt"]["failures"].size(), 2u);
  fs::remove_all(dir);
}

// Writes a run folder as pivot evaluate leaves it (summary.json's world, trials.csv) without running trials.
void fakeRun(const fs::path& dir, const std::string& conditions, const std::string& csv_rows) {
  fs::create_directories(dir);
  std::ofstream(dir / "summary.json") << nlohmann::json{{"conditions", conditions}, {"trocar_following", true},
                                                        {"overrides", nlohmann::json::array()}}
                                             .dump();
  std::ofstream(dir / "trials.csv") << "scenario,seed,success,exit_code,wall_time_s,reason,final_mpd_px\n" << csv_rows;
}

TEST(Evaluate, PoolCountsEachScenarioSeedOnceAndRefusesMixedWorlds) {
  const fs::path dir = tempDir("pool");
  const fs::path a = dir / "a", b = dir / "b", h = dir / "harsh", out = dir / "pooled";
  fakeRun(a, "realistic", "any-to-any,1,1,0,30,,1.2\nany-to-any,2,1,0,31,,1.4\n");
  fakeRun(b, "realistic", "any-to-any,2,0,2,40,no convergence,2.5\nany-to-any,3,1,0,29,,1.0\ntool-motion,3,1,0,20,,1.1\n");
  fakeRun(h, "harsh", "any-to-any,4,1,0,30,,1.3\n");
  CliRun r = pivot("evaluate-pool '" + a.string() + "' '" + b.string() + "' --out '" + out.string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("1 repeated"), std::string::npos) << r.output;
  const nlohmann::json s = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_EQ(s["conditions"], "realistic");
  EXPECT_EQ(s["trocar_following"], true);
  EXPECT_EQ(s["duplicates_dropped"], 1);
  EXPECT_EQ(s["pooled_from"].size(), 2u);
  EXPECT_EQ(s["scenarios"]["any-to-any"]["trials"], 3);  // seeds 1, 2 (from the first run), 3
  EXPECT_EQ(s["scenarios"]["any-to-any"]["successes"], 3);
  EXPECT_EQ(s["scenarios"]["tool-motion"]["trials"], 1);
  EXPECT_DOUBLE_EQ(s["scenarios"]["any-to-any"]["metrics"]["final_mpd_px"]["max"].get<double>(), 1.4);
  const std::string report = read(out / "report.md");
  EXPECT_NE(report.find("Pooled from 2 runs"), std::string::npos) << report;
  EXPECT_NE(report.find("seeds 1 … 3"), std::string::npos) << report;
  const std::string csv = read(out / "trials.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5);  // header + 4 trials

  // Another world, an existing output, a folder that is not a run: clear errors, nothing written or changed.
  r = pivot("evaluate-pool '" + a.string() + "' '" + h.string() + "' --out '" + (dir / "mixed").string() + "'");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("was run with conditions harsh, " + a.string() + " with realistic"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "mixed"));
  r = pivot("evaluate-pool '" + a.string() + "' --out '" + out.string() + "'");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("already holds"), std::string::npos) << r.output;
  EXPECT_EQ(read(out / "trials.csv"), csv);
  r = pivot("evaluate-pool '" + (dir / "none").string() + "' --out '" + (dir / "x").string() + "'");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("not a folder"), std::string::npos) << r.output;
  std::ofstream(b / "trials.csv") << "scenario,seed\n";
  r = pivot("evaluate-pool '" + b.string() + "' --out '" + (dir / "y").string() + "'");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("trials.csv"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "y" / "summary.json"));
  fs::remove_all(dir);
}

TEST(Evaluate, BadInputIsAClearError) {
  const fs::path dir = tempDir("bad");
  CliRun r = pivot("evaluate --trials 1 --conditions no-such-world --out '" + dir.string() + "'");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("no-such-world"), std::string::npos) << r.output;
  r = pivot("evaluate --trials 1 --scenarios any-to-any,nope --out '" + dir.string() + "'");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("unknown scenario 'nope'"), std::string::npos) << r.output;
  r = pivot("evaluate --trials 0 --out '" + dir.string() + "'");
  EXPECT_NE(r.exit_code, 0);
  fs::remove_all(dir);
}

}  // namespace
