#include "evaluation.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

namespace pivot::evaluation {
namespace fs = std::filesystem;

Interval wilsonInterval(int successes, int trials, double z) {
  if (trials < 0 || successes < 0 || successes > trials || !(z > 0.0) || !std::isfinite(z)) {
    throw std::invalid_argument("wilsonInterval: need 0 <= successes <= trials and z > 0");
  }
  if (trials == 0) return {0.0, 1.0};
  const double n = trials, p = successes / n, z2 = z * z;
  const double centre = (p + z2 / (2 * n)) / (1 + z2 / n);
  const double half = z / (1 + z2 / n) * std::sqrt(p * (1 - p) / n + z2 / (4 * n * n));
  // In exact arithmetic low = 0 at k = 0 and high = 1 at k = n; rounding would leave ±1e-17 there.
  return {successes == 0 ? 0.0 : std::clamp(centre - half, 0.0, 1.0),
          successes == trials ? 1.0 : std::clamp(centre + half, 0.0, 1.0)};
}

double percentile(std::vector<double> values, double p) {
  if (!(p >= 0.0 && p <= 100.0)) throw std::invalid_argument("percentile: p must be in [0, 100]");
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return std::isnan(v); }), values.end());
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const double rank = (static_cast<double>(values.size()) - 1.0) * p / 100.0;
  const auto lo = static_cast<std::size_t>(std::floor(rank));
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (rank - static_cast<double>(lo)) * (values[hi] - values[lo]);
}

namespace {

void flatten(const nlohmann::json& j, const std::string& prefix, std::map<std::string, double>& out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it->is_object()) {
      flatten(*it, key, out);
    } else if (it->is_number() && key != "seed") {
      out[key] = it->get<double>();
    }
  }
}

std::vector<std::string> scenariosOf(const std::vector<Trial>& trials) {
  std::vector<std::string> names;
  for (const Trial& t : trials) {
    if (std::find(names.begin(), names.end(), t.scenario) == names.end()) names.push_back(t.scenario);
  }
  return names;
}

std::set<std::string> metricKeys(const std::vector<Trial>& trials) {
  std::set<std::string> keys;
  for (const Trial& t : trials) {
    for (const auto& [k, v] : t.metrics) keys.insert(k);
  }
  return keys;
}

std::vector<double> valuesOf(const std::vector<Trial>& trials, const std::string& scenario, const std::string& key) {
  std::vector<double> v;
  for (const Trial& t : trials) {
    if (!scenario.empty() && t.scenario != scenario) continue;
    if (const auto it = t.metrics.find(key); it != t.metrics.end()) v.push_back(it->second);
  }
  return v;
}

// JSON has no NaN: a percentile of no values is null.
nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

std::string fmt(double v, int precision = 2) {
  if (!std::isfinite(v)) return "–";
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(precision);
  s << v;
  return s.str();
}

std::string csvField(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) quoted += (c == '"') ? std::string("\"\"") : std::string(1, c == '\n' ? ' ' : c);
  return quoted + "\"";
}

std::string histogramFile(const std::string& key) {
  std::string name = key;
  std::replace(name.begin(), name.end(), '.', '_');
  return "hist_" + name + ".png";
}

// A histogram of @p key over all trials, stacked by scenario (colour per scenario), drawn with OpenCV.
cv::Mat histogram(const std::vector<Trial>& trials, const ReportedMetric& metric) {
  const cv::Size size(900, 380);
  const int left = 70, right = 200, top = 40, bottom = 50;
  cv::Mat img(size, CV_8UC3, cv::Scalar(255, 255, 255));
  const auto text = [&](const std::string& s, cv::Point at, double scale = 0.45, cv::Scalar c = {0, 0, 0}) {
    cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, c, 1, cv::LINE_AA);
  };
  text(metric.title + " [" + metric.unit + "], " + std::to_string(valuesOf(trials, "", metric.key).size()) + " trials",
       {left, 24}, 0.55);
  const std::vector<double> all = valuesOf(trials, "", metric.key);
  const cv::Rect area(left, top, size.width - left - right, size.height - top - bottom);
  cv::rectangle(img, area, cv::Scalar(120, 120, 120));
  if (all.empty()) {
    text("no values", {area.x + 20, area.y + area.height / 2});
    return img;
  }
  double lo = *std::min_element(all.begin(), all.end()), hi = *std::max_element(all.begin(), all.end());
  lo = std::min(lo, 0.0);
  if (hi - lo < 1e-12) hi = lo + 1.0;
  constexpr int kBins = 20;
  const std::vector<std::string> names = scenariosOf(trials);
  std::vector<std::vector<int>> counts(names.size(), std::vector<int>(kBins, 0));
  for (std::size_t s = 0; s < names.size(); ++s) {
    for (double v : valuesOf(trials, names[s], metric.key)) {
      const int bin = std::clamp(static_cast<int>((v - lo) / (hi - lo) * kBins), 0, kBins - 1);
      ++counts[s][static_cast<std::size_t>(bin)];
    }
  }
  int peak = 1;
  for (int b = 0; b < kBins; ++b) {
    int total = 0;
    for (const auto& c : counts) total += c[static_cast<std::size_t>(b)];
    peak = std::max(peak, total);
  }
  static const std::vector<cv::Scalar> colours{{200, 120, 40}, {40, 160, 40}, {40, 40, 200}, {160, 40, 160}, {20, 140, 200},
                                               {120, 120, 120}};
  const double bin_w = static_cast<double>(area.width) / kBins;
  for (int b = 0; b < kBins; ++b) {
    int stacked = 0;
    for (std::size_t s = 0; s < names.size(); ++s) {
      const int c = counts[s][static_cast<std::size_t>(b)];
      if (c == 0) continue;
      const int y0 = area.y + area.height - stacked * area.height / peak;
      const int y1 = area.y + area.height - (stacked + c) * area.height / peak;
      cv::rectangle(img, cv::Point(area.x + static_cast<int>(b * bin_w) + 1, y1),
                    cv::Point(area.x + static_cast<int>((b + 1) * bin_w) - 1, y0 - 1), colours[s % colours.size()], cv::FILLED);
      stacked += c;
    }
  }
  for (int k = 0; k <= 4; ++k) {  // x ticks
    const double v = lo + (hi - lo) * k / 4.0;
    const int x = area.x + area.width * k / 4;
    cv::line(img, {x, area.y + area.height}, {x, area.y + area.height + 5}, cv::Scalar(0, 0, 0));
    text(fmt(v, hi - lo < 0.1 ? 4 : (hi - lo < 10 ? 2 : 1)), {x - 20, area.y + area.height + 22});
  }
  text(metric.unit, {area.x + area.width / 2 - 10, size.height - 8});
  text(std::to_string(peak), {left - 30, area.y + 10});
  text("0", {left - 20, area.y + area.height});
  text("trials", {8, area.y + area.height / 2}, 0.4);
  // p95 marker over all trials.
  const double p95 = percentile(all, 95.0);
  const int x95 = area.x + static_cast<int>((p95 - lo) / (hi - lo) * area.width);
  cv::line(img, {x95, area.y}, {x95, area.y + area.height}, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  text("p95 " + fmt(p95, 3), {std::min(x95 + 4, area.x + area.width - 80), area.y + 14}, 0.4);
  for (std::size_t s = 0; s < names.size(); ++s) {  // legend
    const int y = top + 10 + static_cast<int>(s) * 22;
    cv::rectangle(img, cv::Point(size.width - right + 15, y - 10), cv::Point(size.width - right + 27, y + 2),
                  colours[s % colours.size()], cv::FILLED);
    text(names[s], {size.width - right + 34, y});
  }
  return img;
}

void writeText(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out) throw std::runtime_error("cannot write '" + path.string() + "'");
}

}  // namespace

std::map<std::string, double> flattenMetrics(const std::string& json_text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(json_text);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(std::string("metrics.json is not JSON: ") + e.what());
  }
  if (!j.is_object()) throw std::runtime_error("metrics.json is not a JSON object");
  std::map<std::string, double> out;
  flatten(j, "", out);
  return out;
}

const std::vector<ReportedMetric>& reportedMetrics() {
  static const std::vector<ReportedMetric> metrics{
      {"rcm_deviation_true_mm.max", "true RCM deviation, max per trial", "mm"},
      {"rcm_deviation_true_mm.p95", "true RCM deviation, p95 over the servo per trial", "mm"},
      {"rcm_deviation_mm.max", "RCM deviation (model, paper), max per trial", "mm"},
      {"wall_force_n.max", "wall force, max per trial", "N"},
      {"final_mpd_px.mean", "final MPD (confirming frames)", "px"},
      {"final_mpd_breath_px.median", "MPD over one breath after convergence, median", "px"},
      {"tip_deviation_mm", "tip deviation", "mm"},
      {"tip_deviation_image_mm", "tip deviation at the converging image", "mm"},
      {"tip_deviation_phase_mm", "tip deviation at the view's breathing phase", "mm"},
      {"execution_time_s", "execution time", "s"},
  };
  return metrics;
}

std::string summaryJson(const std::vector<Trial>& trials, const EvaluationSetup& setup) {
  nlohmann::json scenarios = nlohmann::json::object();
  const std::set<std::string> keys = metricKeys(trials);
  for (const std::string& name : scenariosOf(trials)) {
    int n = 0, ok = 0;
    nlohmann::json failures = nlohmann::json::array();
    for (const Trial& t : trials) {
      if (t.scenario != name) continue;
      ++n;
      if (t.success) {
        ++ok;
      } else {
        failures.push_back({{"seed", t.seed}, {"reason", t.reason}, {"command", t.command}});
      }
    }
    const Interval ci = wilsonInterval(ok, n);
    nlohmann::json metrics = nlohmann::json::object();
    for (const std::string& key : keys) {
      const std::vector<double> v = valuesOf(trials, name, key);
      if (v.empty()) continue;
      metrics[key] = {{"p50", number(percentile(v, 50))}, {"p95", number(percentile(v, 95))},
                      {"max", number(*std::max_element(v.begin(), v.end()))}, {"n", v.size()}};
    }
    scenarios[name] = {{"trials", n},
                       {"successes", ok},
                       {"success_rate", n > 0 ? static_cast<double>(ok) / n : 0.0},
                       {"success_rate_ci95", {ci.low, ci.high}},
                       {"metrics", metrics},
                       {"failures", failures}};
  }
  const double minutes = setup.wall_time_s / 60.0;
  nlohmann::json j = {{"conditions", setup.conditions},
                      {"trocar_following", setup.trocar_following},
                      {"breathing_compensation", setup.breathing_compensation},
                      {"trials_per_scenario", setup.trials_per_scenario},
                      {"seed0", setup.seed0},
                      {"jobs", setup.jobs},
                      {"overrides", setup.overrides},
                      {"servo_overrides", setup.servo_overrides},
                      {"servo_params", setup.servo_params_yaml},
                      {"vision_pipeline_depth", setup.vision_pipeline_depth},
                      {"servo_mpd_frame", setup.servo_mpd_frame},
                      {"command", setup.command_line},
                      {"wall_time_s", setup.wall_time_s},
                      {"resumed_trials", setup.resumed_trials},
                      {"pooled_from", setup.pooled_from},
                      {"duplicates_dropped", setup.duplicates_dropped},
                      {"trials_per_minute",
                       minutes > 0 ? number(static_cast<double>(trials.size() - static_cast<std::size_t>(setup.resumed_trials)) / minutes)
                                   : nullptr},
                      {"scenarios", scenarios}};
  return j.dump(2) + "\n";
}

std::string trialsCsv(const std::vector<Trial>& trials) {
  const std::set<std::string> keys = metricKeys(trials);
  std::ostringstream csv;
  csv << "scenario,seed,success,exit_code,wall_time_s,reason";
  for (const std::string& k : keys) csv << ',' << k;
  csv << '\n';
  csv.precision(9);
  for (const Trial& t : trials) {
    csv << t.scenario << ',' << t.seed << ',' << (t.success ? 1 : 0) << ',' << t.exit_code << ',' << t.wall_time_s << ','
        << csvField(t.reason);
    for (const std::string& k : keys) {
      csv << ',';
      if (const auto it = t.metrics.find(k); it != t.metrics.end()) csv << it->second;
    }
    csv << '\n';
  }
  return csv.str();
}

namespace {

/// The fields of one trials.csv line (RFC 4180 quoting as csvField writes it; no line breaks in fields).
std::vector<std::string> csvFields(const std::string& line, std::size_t line_number) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        fields.back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        fields.back() += c;
      }
    } else if (c == '"' && fields.back().empty()) {
      quoted = true;
    } else if (c == ',') {
      fields.emplace_back();
    } else {
      fields.back() += c;
    }
  }
  if (quoted) throw std::runtime_error("trials.csv line " + std::to_string(line_number) + ": unterminated quote");
  return fields;
}

/// The whole field as a number (NaN and inf included: trialsCsv writes a NaN metric as "nan").
double csvNumber(const std::string& field, std::size_t line_number, const std::string& column) {
  double v = 0.0;
  const char* end = field.data() + field.size();
  const auto [stop, error] = std::from_chars(field.data(), end, v);
  if (field.empty() || error != std::errc() || stop != end) {
    throw std::runtime_error("trials.csv line " + std::to_string(line_number) + ": " + column + " '" + field +
                             "' is not a number");
  }
  return v;
}

}  // namespace

std::vector<Trial> parseTrialsCsv(const std::string& text) {
  static const std::vector<std::string> kFixed{"scenario", "seed", "success", "exit_code", "wall_time_s", "reason"};
  std::istringstream in(text);
  std::string line;
  std::size_t line_number = 0;
  std::vector<std::string> header;
  std::vector<Trial> trials;
  while (std::getline(in, line)) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    std::vector<std::string> fields = csvFields(line, line_number);
    if (header.empty()) {
      if (fields.size() < kFixed.size() || !std::equal(kFixed.begin(), kFixed.end(), fields.begin())) {
        throw std::runtime_error("trials.csv line 1: not a pivot evaluate trials.csv (the header starts "
                                 "scenario,seed,success,exit_code,wall_time_s,reason)");
      }
      header = std::move(fields);
      continue;
    }
    if (fields.size() != header.size()) {
      throw std::runtime_error("trials.csv line " + std::to_string(line_number) + ": " + std::to_string(fields.size()) +
                               " fields, the header has " + std::to_string(header.size()));
    }
    Trial t;
    t.scenario = fields[0];
    if (t.scenario.empty()) throw std::runtime_error("trials.csv line " + std::to_string(line_number) + ": no scenario");
    const double seed = csvNumber(fields[1], line_number, "seed");
    if (!(seed >= 0.0) || seed != std::floor(seed) || seed > 9.007199254740992e15) {
      throw std::runtime_error("trials.csv line " + std::to_string(line_number) + ": seed '" + fields[1] +
                               "' is not a non-negative integer");
    }
    t.seed = static_cast<std::uint64_t>(seed);
    const double success = csvNumber(fields[2], line_number, "success");
    if (success != 0.0 && success != 1.0) {
      throw std::runtime_error("trials.csv line " + std::to_string(line_number) + ": success must be 0 or 1");
    }
    t.success = success == 1.0;
    t.exit_code = static_cast<int>(csvNumber(fields[3], line_number, "exit_code"));
    t.wall_time_s = csvNumber(fields[4], line_number, "wall_time_s");
    t.reason = fields[5];
    for (std::size_t k = kFixed.size(); k < fields.size(); ++k) {
      if (!fields[k].empty()) t.metrics[header[k]] = csvNumber(fields[k], line_number, header[k]);
    }
    trials.push_back(std::move(t));
  }
  if (header.empty()) throw std::runtime_error("trials.csv is empty");
  return trials;
}

std::string reportMarkdown(const std::vector<Trial>& trials, const EvaluationSetup& setup) {
  std::ostringstream s;
  s << "# pivot evaluate: " << setup.trials_per_scenario << " trials per scenario, conditions `" << setup.conditions
    << "`, trocar following " << (setup.trocar_following ? "on" : "off") << ", breathing compensation "
    << (setup.breathing_compensation ? "on" : "off") << ", " << setup.vision_pipeline_depth
    << (setup.vision_pipeline_depth == 1 ? " frame" : " frames") << " in flight";
  for (const std::string& a : setup.servo_overrides) s << ", `" << a << "`";
  s << "\n\n";
  if (!setup.pooled_from.empty()) {
    std::uint64_t lo = trials.empty() ? 0 : trials.front().seed, hi = lo;
    for (const Trial& t : trials) {
      lo = std::min(lo, t.seed);
      hi = std::max(hi, t.seed);
    }
    s << "Pooled from " << setup.pooled_from.size() << " runs (";
    for (std::size_t k = 0; k < setup.pooled_from.size(); ++k) s << (k ? ", " : "") << '`' << setup.pooled_from[k] << '`';
    s << "), seeds " << lo << " … " << hi << ", each (scenario, seed) once";
    if (setup.duplicates_dropped > 0) s << " (" << setup.duplicates_dropped << " repeated trials left out)";
    s << ". Command: `" << setup.command_line << "`\n\n";
  } else {
    s << "Seeds " << setup.seed0 << " … " << setup.seed0 + static_cast<std::uint64_t>(std::max(0, setup.trials_per_scenario - 1))
      << ", " << setup.jobs << " jobs, " << fmt(setup.wall_time_s / 60.0, 1) << " min";
    if (setup.wall_time_s > 0) s << " (" << fmt(static_cast<double>(trials.size()) / (setup.wall_time_s / 60.0), 2) << " trials/min)";
    s << ". Command: `" << setup.command_line << "`\n\n";
  }
  s << "Percentiles (p50 / p95 / max) over the trials that wrote metrics (failed ones included); the success "
       "interval is Wilson's 95 % score interval.\n\n";
  s << "| scenario | success | 95 % CI |";
  for (const ReportedMetric& m : reportedMetrics()) s << ' ' << m.title << " [" << m.unit << "] |";
  s << " limit violations (max) |\n|---|---|---|";
  for (std::size_t k = 0; k < reportedMetrics().size(); ++k) s << "---|";
  s << "---|\n";
  for (const std::string& name : scenariosOf(trials)) {
    int n = 0, ok = 0;
    for (const Trial& t : trials) {
      if (t.scenario == name) {
        ++n;
        ok += t.success ? 1 : 0;
      }
    }
    const Interval ci = wilsonInterval(ok, n);
    s << "| " << name << " | " << ok << " / " << n << " | " << fmt(100 * ci.low, 0) << "–" << fmt(100 * ci.high, 0) << " % |";
    for (const ReportedMetric& m : reportedMetrics()) {
      const std::vector<double> v = valuesOf(trials, name, m.key);
      s << ' ' << fmt(percentile(v, 50)) << " / " << fmt(percentile(v, 95)) << " / "
        << fmt(v.empty() ? NAN : *std::max_element(v.begin(), v.end())) << " |";
    }
    const std::vector<double> lv = valuesOf(trials, name, "limit_violations");
    s << ' ' << (lv.empty() ? std::string("–") : fmt(*std::max_element(lv.begin(), lv.end()), 0)) << " |\n";
  }
  s << "\n## Failures\n\n";
  bool any = false;
  for (const Trial& t : trials) {
    if (t.success) continue;
    any = true;
    s << "- " << t.scenario << ", seed " << t.seed << ": " << t.reason << "  \n  `" << t.command << "`\n";
  }
  if (!any) s << "None.\n";
  s << "\n## Distributions\n\n";
  for (const ReportedMetric& m : reportedMetrics()) s << "![" << m.title << "](" << histogramFile(m.key) << ")\n\n";
  return s.str();
}

std::string shellQuoted(const std::string& s) {
  if (!s.empty() && s.find_first_of(" \t'\"\\$;&|<>()*?") == std::string::npos) return s;
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string reproduceCommand(const std::string& scenario, std::uint64_t seed, const std::string& conditions,
                             bool trocar_following, bool breathing_compensation,
                             const std::vector<std::string>& overrides,
                             const std::vector<std::string>& servo_overrides, int vision_pipeline) {
  std::string c = "pivot scenario " + scenario + " --seed " + std::to_string(seed) + " --conditions " + shellQuoted(conditions);
  if (vision_pipeline != 1) c += " --vision-pipeline " + std::to_string(vision_pipeline);
  if (trocar_following) c += " --trocar-following";
  if (breathing_compensation) c += " --breathing-compensation";
  for (const std::string& a : overrides) c += " --set " + shellQuoted(a);
  for (const std::string& a : servo_overrides) c += " --servo-set " + shellQuoted(a);
  return c + " --out results/";
}

std::vector<Trial> poolTrials(const std::vector<std::vector<Trial>>& runs, int& duplicates) {
  duplicates = 0;
  std::set<std::pair<std::string, std::uint64_t>> seen;
  std::vector<Trial> pooled;
  for (const std::vector<Trial>& run : runs) {
    for (const Trial& t : run) {
      if (seen.insert({t.scenario, t.seed}).second) {
        pooled.push_back(t);
      } else {
        ++duplicates;
      }
    }
  }
  return pooled;
}

void writeOutputs(const std::vector<Trial>& trials, const EvaluationSetup& setup, const std::string& dir) {
  const fs::path d(dir);
  writeText(d / "summary.json", summaryJson(trials, setup));
  writeText(d / "trials.csv", trialsCsv(trials));
  writeText(d / "report.md", reportMarkdown(trials, setup));
  for (const ReportedMetric& m : reportedMetrics()) {
    const fs::path file = d / histogramFile(m.key);
    if (!cv::imwrite(file.string(), histogram(trials, m))) throw std::runtime_error("cannot write '" + file.string() + "'");
  }
}

}  // namespace pivot::evaluation
