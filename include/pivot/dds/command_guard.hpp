#pragma once
/// @file
/// The rule lbr_fri_ros2_stack's CommandGuard enforces on every joint position command, applied by pivot
/// before a command is published so that the stack's guard never cuts the connection:
///   q_lower ≤ q_cmd ≤ q_upper   and   |q_cmd − q_measured| ≤ q̇_max · sample_time   (per joint).
/// pivot keeps a margin inside the velocity bound (the state the arm checks against may be one period
/// newer than the one the command was computed from).

#include <pivot/robot/joint_vector.hpp>

#include <string>

namespace pivot::dds {

using robot::JointVector;

struct GuardLimits {
  JointVector position_lower;  ///< rad
  JointVector position_upper;  ///< rad
  JointVector velocity;        ///< rad/s, > 0
};

enum class GuardResult {
  kAccepted,     ///< published as computed
  kScaled,       ///< the step to it was shortened (same direction) to stay within the velocity bound
  kWrongSize,    ///< refused: size differs from the limits'
  kNonFinite,    ///< refused: NaN or infinity in the command or the measured state
  kOutsideLimits,///< refused: a joint outside [lower, upper]
  kNoState,      ///< refused: no measured state to check against
};

/// "accepted", "scaled", "wrong size", …
std::string toString(GuardResult result);
/// true for kAccepted and kScaled (something is published).
inline bool published(GuardResult result) { return result == GuardResult::kAccepted || result == GuardResult::kScaled; }

/// The stack's rule itself, without margin: true when @p q_command passes it against @p q_measured.
bool satisfiesCommandGuard(const JointVector& q_command, const JointVector& q_measured, const GuardLimits& limits,
                           double sample_time_s);

class CommandGuard {
 public:
  /// @param velocity_margin fraction of q̇_max · sample_time a step may use (0 < margin ≤ 1).
  explicit CommandGuard(GuardLimits limits, double velocity_margin = 0.9);
  /// Checks @p q_command against @p q_measured and writes what may be published into @p q_out: the
  /// command itself, or the step from q_measured scaled uniformly so that every joint stays within
  /// velocity_margin · q̇_max · sample_time. Refusals leave @p q_out untouched. No allocation.
  GuardResult apply(const JointVector& q_command, const JointVector& q_measured, double sample_time_s,
                    JointVector& q_out) const;
  const GuardLimits& limits() const { return limits_; }
  double velocityMargin() const { return margin_; }

 private:
  GuardLimits limits_;
  double margin_;
};

}  // namespace pivot::dds
