#pragma once
/// @file
/// Robot backends over ROS 2 topics (runtime::RobotPort):
///   - lbr[:NS] (NS default "lbr"): lbr_fri_ros2_stack. Reads rt/NS/state (lbr_fri_idl/LBRState:
///     measured_joint_position; sample_time is the period), publishes rt/NS/command/joint_position
///     (lbr_fri_idl/LBRJointPositionCommand), one command per state the runtime answers.
///   - ros2-control[:NS] (NS default ""): reads rt/NS/joint_states (sensor_msgs/JointState, joints matched
///     by name to the URDF's), publishes rt/NS/forward_position_controller/commands
///     (std_msgs/Float64MultiArray in URDF joint order).
/// Every published command passes the CommandGuard rule (command_guard.hpp) against the newest measured
/// state. A state with NaN, the wrong length, unknown joint names or a time stamp going backwards is
/// refused and counted (stats()). Commands are refused while the newest state is stale
/// (RobotBackendOptions::stale_state_periods).
///
/// Threads: states arrive on Cyclone's receive thread and are stored as the latest value;
/// latestJointState and commandJointPositions take a short lock, do no I/O wait and no allocation on
/// the caller's side (dds_write serialises into Cyclone's own buffers).

#include <pivot/dds/command_guard.hpp>
#include <pivot/dds/domain.hpp>
#include <pivot/robot/robot_model.hpp>
#include <pivot/runtime/ports.hpp>

#include <cstdint>
#include <memory>
#include <string>

namespace pivot::dds {

/// What a robot backend received, refused and published so far.
struct RobotBackendStats {
  std::uint64_t states_received = 0;     ///< accepted states
  std::uint64_t states_refused = 0;      ///< refused states (all reasons)
  std::uint64_t refused_non_finite = 0;
  std::uint64_t refused_wrong_length = 0;
  std::uint64_t refused_time_backwards = 0;
  std::uint64_t refused_joint_names = 0; ///< ros2-control: a URDF joint missing from the message
  std::string last_refusal;              ///< reason of the latest refused state, "" when none
  std::uint64_t commands_published = 0;
  std::uint64_t commands_scaled = 0;     ///< published after shortening the step (CommandGuard)
  std::uint64_t commands_refused = 0;
  std::string last_command_refusal;
  double last_state_age_s = -1.0;        ///< wall time since the newest accepted state, −1 before the first
};

struct RobotBackendOptions {
  /// ROS namespace: "lbr" → topics rt/lbr/…; "" → rt/… (ros2-control default).
  std::string ns = "lbr";
  /// Period before the first state arrives, and for ros2-control (which sends no sample time) (s).
  double default_period_s = 0.005;
  /// Fraction of q̇_max · sample_time a command step may use.
  double velocity_margin = 0.9;
  /// Commands are refused once the newest state is older than this many periods (wall time): the guard
  /// has nothing current to check against, and the arm is not answering.
  double stale_state_periods = 3.0;
};

class DdsRobot : public runtime::RobotPort {
 public:
  virtual RobotBackendStats stats() const = 0;
  /// Blocks until the first accepted state, at most @p timeout_s. @return false on time-out.
  virtual bool waitForFirstState(double timeout_s) = 0;
  /// Blocks until a state with sequence > @p after_sequence arrives, at most @p timeout_s (a loop that
  /// answers each measurement as it comes, like FRI's). @return false on time-out.
  virtual bool waitForNewState(std::uint64_t after_sequence, double timeout_s) = 0;
  /// The newest accepted measured position and the sample time the guard uses (for tests).
  virtual CommandGuard guard() const = 0;
};

/// @param clock the runtime's clock: JointState::time_s is the arrival time on it.
/// @throws DdsError, std::invalid_argument (model with ≠ 7 joints for lbr)
std::unique_ptr<DdsRobot> makeLbrRobot(std::shared_ptr<Domain> domain, const robot::RobotModel& model,
                                       std::shared_ptr<const runtime::Clock> clock,
                                       const RobotBackendOptions& options = {});
std::unique_ptr<DdsRobot> makeRos2ControlRobot(std::shared_ptr<Domain> domain, const robot::RobotModel& model,
                                               std::shared_ptr<const runtime::Clock> clock,
                                               RobotBackendOptions options = {.ns = "", .default_period_s = 0.01});

/// The joint limits of @p model as the guard and the RobotPort state them.
GuardLimits guardLimits(const robot::RobotModel& model);

}  // namespace pivot::dds
