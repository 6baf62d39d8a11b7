#include <pivot/dds/command_guard.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pivot::dds {

std::string toString(GuardResult result) {
  switch (result) {
    case GuardResult::kAccepted: return "accepted";
    case GuardResult::kScaled: return "scaled";
    case GuardResult::kWrongSize: return "wrong size";
    case GuardResult::kNonFinite: return "non-finite";
    case GuardResult::kOutsideLimits: return "outside the position limits";
    case GuardResult::kNoState: return "no measured state";
  }
  return "unknown";
}

bool satisfiesCommandGuard(const JointVector& q_command, const JointVector& q_measured, const GuardLimits& limits,
                           double sample_time_s) {
  if (q_command.size() != limits.velocity.size() || q_measured.size() != q_command.size()) return false;
  for (Eigen::Index j = 0; j < q_command.size(); ++j) {
    if (!std::isfinite(q_command[j])) return false;
    if (q_command[j] < limits.position_lower[j] || q_command[j] > limits.position_upper[j]) return false;
    if (std::abs(q_command[j] - q_measured[j]) > limits.velocity[j] * sample_time_s) return false;
  }
  return true;
}

CommandGuard::CommandGuard(GuardLimits limits, double velocity_margin)
    : limits_(std::move(limits)), margin_(velocity_margin) {
  const Eigen::Index n = limits_.velocity.size();
  if (limits_.position_lower.size() != n || limits_.position_upper.size() != n) {
    throw std::invalid_argument("CommandGuard: limit vectors differ in size");
  }
  if (!(margin_ > 0.0 && margin_ <= 1.0)) throw std::invalid_argument("CommandGuard: velocity_margin must be in (0, 1]");
  if ((limits_.velocity.array() <= 0.0).any()) throw std::invalid_argument("CommandGuard: velocity limits must be > 0");
}

GuardResult CommandGuard::apply(const JointVector& q_command, const JointVector& q_measured, double sample_time_s,
                                JointVector& q_out) const {
  const Eigen::Index n = limits_.velocity.size();
  if (q_command.size() != n) return GuardResult::kWrongSize;
  if (q_measured.size() != n) return GuardResult::kNoState;
  if (!q_command.allFinite() || !q_measured.allFinite() || !std::isfinite(sample_time_s) || sample_time_s <= 0.0) {
    return GuardResult::kNonFinite;
  }
  for (Eigen::Index j = 0; j < n; ++j) {
    if (q_command[j] < limits_.position_lower[j] || q_command[j] > limits_.position_upper[j]) {
      return GuardResult::kOutsideLimits;
    }
  }
  // Largest ratio of a joint's step to its allowed step; > 1 means the step must shrink.
  double ratio = 0.0;
  for (Eigen::Index j = 0; j < n; ++j) {
    const double allowed = margin_ * limits_.velocity[j] * sample_time_s;
    ratio = std::max(ratio, std::abs(q_command[j] - q_measured[j]) / allowed);
  }
  if (ratio <= 1.0) {
    q_out = q_command;
    return GuardResult::kAccepted;
  }
  // Between q_measured and q_command: inside the position limits when both are (convexity); the
  // measured state may itself be outside after a disturbance, then clamp towards the box (refused if
  // that step would break the velocity bound).
  JointVector q_scaled = q_measured + (q_command - q_measured) / ratio;
  for (Eigen::Index j = 0; j < n; ++j) {
    q_scaled[j] = std::clamp(q_scaled[j], limits_.position_lower[j], limits_.position_upper[j]);
    if (std::abs(q_scaled[j] - q_measured[j]) > limits_.velocity[j] * sample_time_s) return GuardResult::kOutsideLimits;
  }
  q_out = q_scaled;
  return GuardResult::kScaled;
}

}  // namespace pivot::dds
