#pragma once
// The servo's parameters as configuration: a YAML file and `section.key=value` overrides over
// servo::SessionParams, every parameter named as in the code (the paper's where it has one), with units.

#include <pivot/servo/session.hpp>

#include <stdexcept>
#include <string>
#include <vector>

namespace pivot::servo {

/// A bad servo parameter file, name or value; the message names the parameter. Nothing was changed.
class SessionConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Applies a YAML map to @p params: top-level keys, and the sections `controller`, `trocar_follower`,
/// `breathing_compensation`. Vectors (Kp, Ki, Kd, integral_limit: 7 values for the arm's 4 task rows and
/// 3 RCM rows; task_gain_scale: 6) as sequences. All or nothing: on error @p params is unchanged.
/// @throws SessionConfigError for invalid YAML, an unknown key, a value out of range or parameters that
///         fail validateSessionParams.
void applySessionParamsYaml(SessionParams& params, const std::string& yaml_text);

/// One override, `key=value` or `section.key=value`, e.g. `trocar_follower.dead_band_n=0.1`; a vector as
/// comma-separated values. All or nothing, validated. @throws SessionConfigError
void applySessionParamOverride(SessionParams& params, const std::string& assignment);

/// Reads @p path and applies it to @p params (applySessionParamsYaml). @throws SessionConfigError, the
/// message starting with the path.
void applySessionParamsFile(SessionParams& params, const std::string& path);

/// What the programs' `--servo FILE` and `--servo-set KEY=VALUE` give: @p file (if not empty), then each of
/// @p overrides in order. @throws SessionConfigError; @p params then holds the steps before the bad one.
void applySessionParamsConfig(SessionParams& params, const std::string& file, const std::vector<std::string>& overrides);

/// Every configurable parameter of @p params as YAML (loads back to the same values).
std::string toYaml(const SessionParams& params);

/// The configurable parameters' full names (`key` or `section.key`), in the YAML's order.
std::vector<std::string> sessionParamNames();

}  // namespace pivot::servo
