// `pivot evaluate`'s statistics (apps/scenario/evaluation.hpp): the Wilson score interval against
// published values, percentiles against NumPy's default definition, metrics.json flattening and the
// outputs' keys.
#include "evaluation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

namespace pivot::evaluation {
namespace {

TEST(EvaluationWilson, MatchesNewcombesWorkedExamples) {
  // Newcombe (1998), Statistics in Medicine 17:857, Table I, method 3 (score interval without continuity
  // correction).
  Interval ci = wilsonInterval(81, 263);
  EXPECT_NEAR(ci.low, 0.2553, 1e-4);
  EXPECT_NEAR(ci.high, 0.3662, 1e-4);
  ci = wilsonInterval(15, 148);
  EXPECT_NEAR(ci.low, 0.0624, 1e-4);
  EXPECT_NEAR(ci.high, 0.1605, 1e-4);
  ci = wilsonInterval(0, 20);
  EXPECT_EQ(ci.low, 0.0);
  EXPECT_NEAR(ci.high, 0.1611, 1e-4);
}

TEST(EvaluationWilson, EdgesAndSymmetry) {
  const Interval all = wilsonInterval(20, 20);
  EXPECT_NEAR(all.low, 0.8389, 1e-4);  // 1 − Newcombe's 0/20 upper bound
  EXPECT_EQ(all.high, 1.0);
  const Interval none = wilsonInterval(0, 0);
  EXPECT_EQ(none.low, 0.0);
  EXPECT_EQ(none.high, 1.0);
  // k/n and (n−k)/n mirror each other; the interval contains the point estimate and narrows with n.
  std::mt19937 rng(7);  // seed 7
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 1 + static_cast<int>(rng() % 200), k = static_cast<int>(rng() % static_cast<unsigned>(n + 1));
    const Interval a = wilsonInterval(k, n), b = wilsonInterval(n - k, n);
    EXPECT_NEAR(a.low, 1.0 - b.high, 1e-12);
    EXPECT_LE(a.low, static_cast<double>(k) / n);
    EXPECT_GE(a.high, static_cast<double>(k) / n);
    const Interval wider = wilsonInterval(k, n, 2.576);  // 99 %
    EXPECT_LE(wider.low, a.low);
    EXPECT_GE(wider.high, a.high);
  }
  EXPECT_LT(wilsonInterval(95, 100).high - wilsonInterval(95, 100).low, wilsonInterval(19, 20).high - wilsonInterval(19, 20).low);
  EXPECT_THROW(wilsonInterval(3, 2), std::invalid_argument);
  EXPECT_THROW(wilsonInterval(-1, 2), std::invalid_argument);
  EXPECT_THROW(wilsonInterval(1, 2, 0.0), std::invalid_argument);
}

TEST(EvaluationPercentile, LinearBetweenClosestRanksAsNumPy) {
  EXPECT_DOUBLE_EQ(percentile({1, 2, 3, 4, 5}, 95), 4.8);  // numpy.percentile([1,2,3,4,5], 95)
  EXPECT_DOUBLE_EQ(percentile({5, 1, 4, 2, 3}, 50), 3.0);  // order does not matter
  EXPECT_DOUBLE_EQ(percentile({1, 2, 3, 4}, 25), 1.75);
  EXPECT_DOUBLE_EQ(percentile({10, 20}, 50), 15.0);
  EXPECT_DOUBLE_EQ(percentile({7}, 95), 7.0);
  EXPECT_DOUBLE_EQ(percentile({1, 2, 3}, 0), 1.0);
  EXPECT_DOUBLE_EQ(percentile({1, 2, 3}, 100), 3.0);
  EXPECT_DOUBLE_EQ(percentile({1, NAN, 3}, 50), 2.0);  // NaN ignored
  EXPECT_TRUE(std::isnan(percentile({}, 50)));
  EXPECT_THROW(percentile({1}, 101), std::invalid_argument);
  EXPECT_THROW(percentile({1}, NAN), std::invalid_argument);
  // Monotone in p, within [min, max] (seed 11).
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  std::vector<double> v(37);
  for (double& x : v) x = normal(rng);
  double previous = -INFINITY;
  for (double p = 0; p <= 100; p += 2.5) {
    const double q = percentile(v, p);
    EXPECT_GE(q, previous);
    previous = q;
  }
}

TEST(EvaluationMetrics, FlattensNumericLeavesOnly) {
  const auto m = flattenMetrics(R"({"scenario": "any-to-any", "success": true, "seed": 4,
      "rcm_deviation_true_mm": {"max": 1.5, "mean": 0.5}, "tip_deviation_mm": null,
      "final_mpd_breath_px": {"median": 2, "period_s": 5}, "limit_violations": 0})");
  EXPECT_EQ(m.size(), 5u);
  EXPECT_DOUBLE_EQ(m.at("rcm_deviation_true_mm.max"), 1.5);
  EXPECT_DOUBLE_EQ(m.at("final_mpd_breath_px.median"), 2.0);
  EXPECT_EQ(m.count("seed"), 0u);
  EXPECT_EQ(m.count("success"), 0u);
  EXPECT_EQ(m.count("tip_deviation_mm"), 0u);  // null = not measured
  EXPECT_THROW(flattenMetrics("{not json"), std::runtime_error);
  EXPECT_THROW(flattenMetrics("[1, 2]"), std::runtime_error);
}

TEST(EvaluationOutputs, SummaryAndCsvCarryEveryTrial) {
  std::vector<Trial> trials;
  for (int k = 0; k < 4; ++k) {
    Trial t;
    t.scenario = "any-to-any";
    t.seed = 1 + static_cast<std::uint64_t>(k);
    t.success = k != 2;
    t.reason = t.success ? "" : "servo ended aborted: view lost, \"quoted\"";
    t.command = "pivot scenario any-to-any --seed " + std::to_string(t.seed);
    t.metrics["tip_deviation_mm"] = 0.1 * (k + 1);
    trials.push_back(t);
  }
  EvaluationSetup setup;
  setup.trials_per_scenario = 4;
  setup.wall_time_s = 120;
  const std::string json = summaryJson(trials, setup);
  for (const char* key : {"\"trials\": 4", "\"successes\": 3", "\"success_rate\": 0.75", "\"success_rate_ci95\"", "\"p50\"",
                          "\"p95\"", "\"max\"", "\"seed\": 3", "\"trials_per_minute\": 2.0"}) {
    EXPECT_NE(json.find(key), std::string::npos) << key << " missing from\n" << json;
  }
  const std::string csv = trialsCsv(trials);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5);
  EXPECT_NE(csv.find("\"servo ended aborted: view lost, \"\"quoted\"\"\""), std::string::npos) << csv;
  const std::string report = reportMarkdown(trials, setup);
  EXPECT_NE(report.find("| any-to-any | 3 / 4 |"), std::string::npos) << report;
  EXPECT_NE(report.find("pivot scenario any-to-any --seed 3"), std::string::npos);
}

// --resume reads trials.csv back: every field survives the round trip (quotes, commas, a metric missing in one
// trial, NaN), and text that is not such a file is refused with its line.
TEST(EvaluationOutputs, TrialsCsvReadsBackWhatItWrote) {
  std::vector<Trial> trials;
  for (int k = 0; k < 3; ++k) {
    Trial t;
    t.scenario = k == 1 ? "tool-motion" : "any-to-any";
    t.seed = 40 + static_cast<std::uint64_t>(k);
    t.success = k != 1;
    t.exit_code = k == 1 ? 2 : 0;
    t.wall_time_s = 31.25 + k;
    t.reason = t.success ? "" : "servo ended aborted: view lost, \"quoted\"";
    t.metrics["tip_deviation_mm"] = 0.123456789 * (k + 1);
    if (k != 2) t.metrics["rcm_deviation_true_mm.max"] = 0.5 + k;
    if (k == 0) t.metrics["final_mpd_px.mean"] = std::nan("");
    trials.push_back(t);
  }
  const std::string csv = trialsCsv(trials);
  const std::vector<Trial> back = parseTrialsCsv(csv);
  ASSERT_EQ(back.size(), trials.size());
  for (std::size_t k = 0; k < trials.size(); ++k) {
    EXPECT_EQ(back[k].scenario, trials[k].scenario);
    EXPECT_EQ(back[k].seed, trials[k].seed);
    EXPECT_EQ(back[k].success, trials[k].success);
    EXPECT_EQ(back[k].exit_code, trials[k].exit_code);
    EXPECT_DOUBLE_EQ(back[k].wall_time_s, trials[k].wall_time_s);
    EXPECT_EQ(back[k].reason, trials[k].reason);
    ASSERT_EQ(back[k].metrics.size(), trials[k].metrics.size()) << k;
    for (const auto& [key, v] : trials[k].metrics) {
      ASSERT_TRUE(back[k].metrics.count(key)) << key;
      if (std::isnan(v)) {
        EXPECT_TRUE(std::isnan(back[k].metrics.at(key)));
      } else {
        EXPECT_NEAR(back[k].metrics.at(key), v, 1e-8 * std::abs(v)) << key;
      }
    }
  }
  EXPECT_EQ(trialsCsv(back), csv);

  const auto refused = [](const std::string& text, const std::string& message) {
    try {
      parseTrialsCsv(text);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  };
  refused("", "empty");
  refused("a,b,c\n", "line 1: not a pivot evaluate trials.csv");
  const std::string header = "scenario,seed,success,exit_code,wall_time_s,reason,tip_deviation_mm\n";
  refused(header + "any-to-any,1,1,0,3.5,\n", "line 2: 6 fields, the header has 7");
  refused(header + "any-to-any,x,1,0,3.5,,0.2\n", "line 2: seed 'x' is not a number");
  refused(header + "any-to-any,-1,1,0,3.5,,0.2\n", "line 2: seed '-1' is not a non-negative integer");
  refused(header + "any-to-any,1,2,0,3.5,,0.2\n", "line 2: success must be 0 or 1");
  refused(header + "any-to-any,1,1,0,3.5,,0.2mm\n", "line 2: tip_deviation_mm '0.2mm' is not a number");
  refused(header + "any-to-any,1,0,1,3.5,\"open,0.2\n", "line 2: unterminated quote");
}

}  // namespace
TEST(EvaluationOutputs, PoolingKeepsTheFirstRunsTrialOfEachScenarioSeed) {
  auto trial = [](const std::string& scenario, std::uint64_t seed, bool success) {
    Trial t;
    t.scenario = scenario;
    t.seed = seed;
    t.success = success;
    return t;
  };
  const std::vector<std::vector<Trial>> runs = {
      {trial("any-to-any", 1, true), trial("tool-motion", 1, true)},
      {trial("any-to-any", 1, false), trial("any-to-any", 2, false)},
      {},
      {trial("tool-motion", 1, false), trial("tool-motion", 2, true), trial("any-to-any", 2, true)}};
  int duplicates = -1;
  const std::vector<Trial> pooled = poolTrials(runs, duplicates);
  EXPECT_EQ(duplicates, 3);
  ASSERT_EQ(pooled.size(), 4u);
  EXPECT_EQ(pooled[0].scenario, "any-to-any");
  EXPECT_TRUE(pooled[0].success);  // the first run's seed 1, not the second's
  EXPECT_EQ(pooled[1].scenario, "tool-motion");
  EXPECT_TRUE(pooled[1].success);
  EXPECT_EQ(pooled[2].seed, 2u);
  EXPECT_FALSE(pooled[2].success);  // any-to-any seed 2 from the second run
  EXPECT_EQ(pooled[3].scenario, "tool-motion");
  EXPECT_EQ(pooled[3].seed, 2u);
  EXPECT_TRUE(poolTrials({}, duplicates).empty());
  EXPECT_EQ(duplicates, 0);
}

TEST(EvaluationOutputs, ReproducingCommandQuotesWhatTheShellWouldSplit) {
  EXPECT_EQ(reproduceCommand("any-to-any", 4, "realistic", false, false, {}),
            "pivot scenario any-to-any --seed 4 --conditions realistic --out results/");
  EXPECT_EQ(reproduceCommand("tool-motion", 12, "my world.yaml", true, true, {"arm.dead_time_s=0.03", "a=it's"}),
            "pivot scenario tool-motion --seed 12 --conditions 'my world.yaml' --trocar-following --breathing-compensation --set arm.dead_time_s=0.03 "
            "--set 'a=it'\\''s' --out results/");
  // The frames in flight are named only when not the default one.
  EXPECT_EQ(reproduceCommand("any-to-any", 4, "realistic", false, false, {}, {}, 3),
            "pivot scenario any-to-any --seed 4 --conditions realistic --vision-pipeline 3 --out results/");
  EXPECT_EQ(reproduceCommand("any-to-any", 4, "realistic", false, false, {}, {}, 1),
            "pivot scenario any-to-any --seed 4 --conditions realistic --out results/");
  EXPECT_EQ(shellQuoted(""), "''");
}

}  // namespace pivot::evaluation
