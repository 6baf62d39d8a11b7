#include <pivot/servo/session_config.hpp>

#include "../common/param_table.hpp"

#include <fstream>
#include <sstream>

namespace pivot::servo {
namespace {

using ::pivot::detail::ParamField;
using ::pivot::detail::VectorRef;

template <typename Vector>
VectorRef ref(Vector& v) {
  return {v.data(), static_cast<int>(v.size())};
}

/// The enums of SessionParams as the table's strings, while the table is in use.
struct EnumNames {
  std::string projection;  ///< controller.projection
  std::string detector;    ///< homography.detector
  explicit EnumNames(const SessionParams& p)
      : projection(control::toString(p.controller.projection)), detector(vision::toString(p.homography.detector)) {}
  void applyTo(SessionParams& p) const {
    p.controller.projection = projection == "Pa" ? control::Projection::Pa : control::Projection::Pb;
    p.homography.detector = vision::detectorFromName(detector);
  }
};

/// The configurable parameters and their ranges, top level first.
std::vector<ParamField> fields(SessionParams& p, EnumNames& names) {
  auto& c = p.controller;
  auto& f = p.trocar_follower;
  auto& b = p.breathing_compensation;
  auto& h = p.homography;
  auto& pre = p.preprocess;
  return {
      {"", "moving_average_length", &p.moving_average_length, 1, 100},
      {"", "mpd_intermediate_px", &p.mpd_intermediate_px, 0.1, 100},
      {"", "mpd_final_px", &p.mpd_final_px, 0.1, 50},
      {"", "final_confirm_frames", &p.final_confirm_frames, 1, 100},
      {"", "hold_after_s", &p.hold_after_s, 0.01, 10},
      {"", "abort_after_s", &p.abort_after_s, 0.01, 60},
      {"", "rcm_fault_bound_m", &p.rcm_fault_bound_m, 1e-4, 0.02},
      {"", "edge_min_inliers", &p.edge_min_inliers, 4, 10000},
      {"", "unverified_edge_cost", &p.unverified_edge_cost, 1, 1e9},
      {"", "manual_twist_timeout_s", &p.manual_twist_timeout_s, 0.01, 5},
      {"", "refused_steps_abort_s", &p.refused_steps_abort_s, 0.01, 10},
      {"", "divergence_rise_px", &p.divergence_rise_px, 0.1, 1000},
      {"", "divergence_ratio", &p.divergence_ratio, 1, 100},
      {"", "divergence_frames", &p.divergence_frames, 0, 1000},
      {"", "task_gain_scale", ref(p.task_gain_scale), 0, 10},
      {"", "trocar_following", &p.trocar_following},
      {"", "ventilator_timeout_periods", &p.ventilator_timeout_periods, 0.1, 100},
      {"controller", "Kp", ref(c.Kp), 0, 1e4},
      {"controller", "Ki", ref(c.Ki), 0, 1e4},
      {"controller", "Kd", ref(c.Kd), 0, 1e4},
      {"controller", "derivative_filter_time_constant", &c.derivative_filter_time_constant, 0, 1},
      {"controller", "integral_limit", ref(c.integral_limit), 0, 1e3},
      {"controller", "damping", &c.damping, 0, 1},
      {"controller", "projection", &names.projection, 0, 0, {"Pa", "Pb"}},
      {"controller", "rcm_priority", &c.rcm_priority},
      {"controller", "lambda_feedback", &c.lambda_feedback},
      {"controller", "nullspace_gain", &c.nullspace_gain, 0, 100},
      {"controller", "joint_position_margin", &c.joint_position_margin, 0, 0.5},
      {"controller", "velocity_limit_fraction", &c.velocity_limit_fraction, 0.01, 1},
      {"controller", "max_predicted_rcm_error", &c.max_predicted_rcm_error, 1e-4, 0.05},
      {"controller", "max_task_error", &c.max_task_error, 1e-3, 100},
      {"controller", "max_task_velocity", &c.max_task_velocity, 1e-3, 100},
      {"controller", "max_dt", &c.max_dt, 1e-3, 1},
      {"trocar_follower", "admittance_m_per_n_s", &f.admittance_m_per_n_s, 0, 1},
      {"trocar_follower", "dead_band_n", &f.dead_band_n, 0, 10},
      {"trocar_follower", "filter_time_constant_s", &f.filter_time_constant_s, 0, 10},
      {"trocar_follower", "max_speed_m_per_s", &f.max_speed_m_per_s, 0, 0.1},
      {"trocar_follower", "max_offset_m", &f.max_offset_m, 0, 0.05},
      {"trocar_follower", "regularisation", &f.regularisation, 1e-15, 1},
      {"breathing_compensation", "enabled", &b.enabled},
      {"breathing_compensation", "harmonics", &b.harmonics, 1, 3},
      {"breathing_compensation", "memory_s", &b.memory_s, 0.1, 600},
      {"breathing_compensation", "robust_scale", &b.robust_scale, 0, 1},
      {"breathing_compensation", "approach_decay_periods", &b.approach_decay_periods, 0, 100},
      {"breathing_compensation", "min_fit_periods", &b.min_fit_periods, 0, 100},
      {"breathing_compensation", "settle_periods", &b.settle_periods, 0, 100},
      {"breathing_compensation", "gate_fraction", &b.gate_fraction, 0.01, 1},
      {"breathing_compensation", "gate_timeout_periods", &b.gate_timeout_periods, 0, 100},
      {"breathing_compensation", "max_correction", &b.max_correction, 1e-3, 1},
      {"breathing_compensation", "gate_integral_gain", &b.gate_integral_gain, 0, 1},
      {"breathing_compensation", "mpd_final_px", &b.mpd_final_px, 0.1, 50},
      // The image pipeline (docs/method.md §pipeline). The working image's size is not configurable: the servo's
      // thresholds are in its pixels.
      {"preprocess", "undistort", &pre.undistort},
      {"preprocess", "alpha", &pre.alpha, 0, 1},
      {"preprocess", "margin_px", &pre.margin_px, 0, 200},
      {"homography", "detector", &names.detector, 0, 0, {"sift", "orb", "akaze"}},
      {"homography", "max_features", &h.max_features, 20, 20000},
      {"homography", "ratio", &h.ratio, 0.3, 1},
      {"homography", "ransac_threshold_px", &h.ransac_threshold_px, 0.1, 50},
      {"homography", "use_magsac", &h.use_magsac},
      {"homography", "min_matches", &h.min_matches, 4, 10000},
      {"homography", "min_inliers", &h.min_inliers, 4, 10000},
      {"homography", "min_inlier_ratio", &h.min_inlier_ratio, 0, 1},
      {"homography", "min_coverage", &h.min_coverage, 0, 1},
      {"homography", "max_condition", &h.max_condition, 1, 1e6},
      {"homography", "max_scale_change", &h.max_scale_change, 1, 100},
  };
}

/// Runs @p change on a copy of @p params through the table; @p params gets the result only if it is valid.
template <typename Change>
void transact(SessionParams& params, Change&& change) {
  SessionParams result = params;
  EnumNames names(result);
  std::vector<ParamField> table = fields(result, names);
  try {
    change(table);
  } catch (const ::pivot::detail::ParamError& e) {
    throw SessionConfigError(std::string("servo parameters: ") + e.what());
  }
  names.applyTo(result);
  if (const std::string error = validateSessionParams(result); !error.empty()) {
    throw SessionConfigError("servo parameters: " + error);
  }
  params = std::move(result);
}

}  // namespace

void applySessionParamsYaml(SessionParams& params, const std::string& yaml_text) {
  transact(params, [&](std::vector<ParamField>& table) {
    ::pivot::detail::applyYaml(table, yaml_text, "top-level keys and sections controller, trocar_follower, breathing_compensation, preprocess, homography");
  });
}

void applySessionParamOverride(SessionParams& params, const std::string& assignment) {
  transact(params, [&](std::vector<ParamField>& table) { ::pivot::detail::applyOverride(table, assignment); });
}

void applySessionParamsFile(SessionParams& params, const std::string& path) {
  std::ifstream in(path);
  if (!in) throw SessionConfigError("servo parameters: cannot read " + path);
  std::stringstream text;
  text << in.rdbuf();
  try {
    applySessionParamsYaml(params, text.str());
  } catch (const SessionConfigError& e) {
    throw SessionConfigError(path + ": " + e.what());
  }
}

void applySessionParamsConfig(SessionParams& params, const std::string& file, const std::vector<std::string>& overrides) {
  if (!file.empty()) applySessionParamsFile(params, file);
  for (const std::string& assignment : overrides) applySessionParamOverride(params, assignment);
}

std::string toYaml(const SessionParams& params) {
  SessionParams copy = params;
  EnumNames names(copy);
  return ::pivot::detail::tableYaml(fields(copy, names));
}

std::vector<std::string> sessionParamNames() {
  SessionParams p;
  EnumNames enum_names(p);
  std::vector<std::string> names;
  for (const auto& f : fields(p, enum_names)) names.push_back(::pivot::detail::fullName(f));
  return names;
}

}  // namespace pivot::servo
