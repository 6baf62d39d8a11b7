#include <pivot/robot/endoscope.hpp>
#include <pivot/sim/conditions.hpp>

#include "../common/param_table.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <sstream>

namespace pivot::sim {
namespace {

using ::pivot::detail::ParamField;

/// The one table of fields: loading, overriding and printing all go through it.
std::vector<ParamField> fields(Conditions& c) {
  const double inf = std::numeric_limits<double>::infinity();
  auto& a = c.arm;
  auto& p = c.patient;
  auto& i = c.image;
  return {
      {"", "name", &c.name},
      {"", "seed", &c.seed},
      {"arm", "joint_offset_sigma_rad", &a.joint_offset_sigma_rad, 0, 0.1},
      {"arm", "link_length_sigma_m", &a.link_length_sigma_m, 0, 0.01},
      {"arm", "hand_eye_translation_sigma_m", &a.hand_eye_translation_sigma_m, 0, 0.02},
      {"arm", "hand_eye_rotation_sigma_rad", &a.hand_eye_rotation_sigma_rad, 0, 0.1},
      {"arm", "dead_time_s", &a.dead_time_s, 0, 0.5},
      {"arm", "servo_natural_frequency_hz", &a.servo_natural_frequency_hz, 0, 200},
      {"arm", "servo_damping_ratio", &a.servo_damping_ratio, 0.05, 10},
      {"arm", "measurement_period_s", &a.measurement_period_s, 0, 0.1},
      {"arm", "encoder_resolution_rad", &a.encoder_resolution_rad, 0, 0.01},
      {"arm", "encoder_noise_sigma_rad", &a.encoder_noise_sigma_rad, 0, 0.01},
      {"arm", "measure_external_torque", &a.measure_external_torque},
      {"arm", "torque_noise_sigma_nm", &a.torque_noise_sigma_nm, 0, 10},
      {"arm", "command_guard", &a.command_guard},
      {"patient", "breathing_rate_per_min", &p.breathing_rate_per_min, 0, 60},
      {"patient", "port_amplitude_m", &p.port_amplitude_m, 0, 0.02},
      {"patient", "organ_amplitude_m", &p.organ_amplitude_m, 0, 0.02},
      {"patient", "breathing_phase_rad", &p.breathing_phase_rad, -inf, inf},
      {"patient", "wall_stiffness_n_per_m", &p.wall_stiffness_n_per_m, 0, 1e5},
      {"patient", "ventilator_sync_jitter_s", &p.ventilator_sync_jitter_s, 0, 1.0},
      {"image", "specular", &i.specular, 0, 100},
      {"image", "specular_exponent", &i.specular_exponent, 1, 10000},
      {"image", "exposure_time_s", &i.exposure_time_s, 0, 0.1},
      {"image", "black_level", &i.black_level, 0, 100},
      {"image", "ae_target", &i.ae_target, 1, 250},
      {"image", "ae_rate", &i.ae_rate, 0, 1},
      {"image", "ae_max_gain", &i.ae_max_gain, 1, 20},
      {"image", "fov_radius_scale", &i.fov_radius_scale, 0.5, 2},
      {"image", "fov_centre_shift_x", &i.fov_centre_shift_x, -0.3, 0.3},
      {"image", "jpeg_quality", &i.jpeg_quality, 0, 100},
      {"image", "texture_blur_px", &i.texture_blur_px, 0, 20},
      {"image", "texture_path", &i.texture_path},
      {"image", "haze", &i.haze, 0, 0.9},
      {"image", "texture_filter", &i.texture_filter, 0, 0, {"trilinear", "bilinear"}},
  };
}

/// Runs @p f, turning a parameter error into a ConditionsError.
template <typename F>
void guarded(F&& f) {
  try {
    f();
  } catch (const ::pivot::detail::ParamError& e) {
    throw ConditionsError(std::string("conditions: ") + e.what());
  }
}

std::string conditionsDirectory() { return robot::modelsDirectory() + "/conditions"; }

}  // namespace

void applyConditionsYaml(Conditions& conditions, const std::string& yaml_text) {
  Conditions result = conditions;  // all or nothing
  std::vector<ParamField> table = fields(result);
  guarded([&] { ::pivot::detail::applyYaml(table, yaml_text, "sections arm, patient, image"); });
  conditions = std::move(result);
}

void applyConditionOverride(Conditions& conditions, const std::string& assignment) {
  Conditions result = conditions;
  std::vector<ParamField> table = fields(result);
  guarded([&] { ::pivot::detail::applyOverride(table, assignment); });
  conditions = std::move(result);
}

Conditions loadConditions(const std::string& name_or_path) {
  const bool is_path = name_or_path.find('/') != std::string::npos ||
                       (name_or_path.size() > 5 && name_or_path.substr(name_or_path.size() - 5) == ".yaml");
  const std::string path = is_path ? name_or_path : conditionsDirectory() + "/" + name_or_path + ".yaml";
  std::ifstream in(path);
  if (!in) {
    std::string known;
    for (const auto& n : conditionNames()) known += (known.empty() ? "" : ", ") + n;
    throw ConditionsError("conditions '" + name_or_path + "': cannot read " + path + (is_path ? "" : " (known: " + known + ")"));
  }
  std::stringstream text;
  text << in.rdbuf();
  Conditions c;
  c.name = is_path ? std::filesystem::path(path).stem().string() : name_or_path;
  try {
    applyConditionsYaml(c, text.str());
  } catch (const ConditionsError& e) {
    throw ConditionsError(path + ": " + e.what());
  }
  return c;
}

std::string toYaml(const Conditions& conditions) {
  Conditions copy = conditions;
  return ::pivot::detail::tableYaml(fields(copy));
}

std::vector<std::string> conditionNames() {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(conditionsDirectory(), ec)) {
    if (entry.path().extension() == ".yaml") names.push_back(entry.path().stem().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

double breathingAngle(const PatientConditions& patient, double time_s) {
  return 2.0 * std::numbers::pi * patient.breathing_rate_per_min / 60.0 * time_s + patient.breathing_phase_rad;
}

servo::VentilatorSync ventilatorSyncAt(const PatientConditions& patient, std::uint64_t seed, double time_s) {
  servo::VentilatorSync sync;
  const double f = patient.breathing_rate_per_min / 60.0;
  if (!(f > 0) || !std::isfinite(time_s)) return sync;
  const double period = 1.0 / f;
  // Deterministic N(0, 1) per (seed, cycle): splitmix64 → two uniforms → Box–Muller.
  const auto jitter = [&](std::int64_t n) {
    if (patient.ventilator_sync_jitter_s <= 0) return 0.0;
    const auto mix = [](std::uint64_t x) {
      x += 0x9e3779b97f4a7c15ULL;
      x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
      x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
      return x ^ (x >> 31);
    };
    const std::uint64_t a = mix(seed * 0x632be59bd9b4e019ULL ^ static_cast<std::uint64_t>(n));
    const std::uint64_t b = mix(a);
    const double u1 = (static_cast<double>(a >> 11) + 0.5) * 0x1.0p-53;
    const double u2 = static_cast<double>(b >> 11) * 0x1.0p-53;
    return patient.ventilator_sync_jitter_s * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  };
  const double offset = patient.breathing_phase_rad / (2.0 * std::numbers::pi * f);  // onset n at n T − offset
  auto n = static_cast<std::int64_t>(std::floor((time_s + offset) / period)) + 1;
  double onset = 0.0;
  for (int k = 0; k < 4; ++k, --n) {  // the newest onset whose (jittered) trigger has arrived by time_s
    onset = static_cast<double>(n) * period - offset + jitter(n);
    if (onset <= time_s) break;
  }
  sync.cycle_start_s = onset;
  sync.period_s = period;
  sync.sequence = static_cast<std::uint64_t>(n + (std::int64_t{1} << 40));
  sync.valid = true;
  return sync;
}

}  // namespace pivot::sim
