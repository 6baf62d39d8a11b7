#pragma once
/// @file
/// The ports that a real arm, a real camera and the simulator implement (docs/CONVENTIONS.md §layers, servo layer).
/// Nothing above the servo layer knows who implements them.

#include <pivot/robot/joint_vector.hpp>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <string>

namespace pivot::servo {

/// Joint state of the arm at one instant.
/// Joint vectors are stored inline (robot::JointVector): copying a state never allocates.
struct JointState {
  double time_s = 0.0;          ///< on the clock of the implementation (simulated or wall-clock)
  robot::JointVector position;  ///< rad
  robot::JointVector velocity;  ///< rad/s (may be estimated)
  /// External joint torques (N·m) as the arm estimates them (KUKA: LBRState.external_torque); size 0
  /// when the arm does not measure them.
  robot::JointVector external_torque;
  std::uint64_t sequence = 0;   ///< increases by one per new measurement
  bool valid = false;
};

/// The arm: read joint state, command joint positions (KUKA FRI position mode).
class RobotInterface {
 public:
  virtual ~RobotInterface() = default;
  /// The latest joint state; `valid` false when none is available (e.g. link lost).
  virtual JointState readJointState() = 0;
  /// Commands the next joint positions (rad). Returns false when the command is refused (wrong size,
  /// non-finite, outside the limits); a refused command leaves the arm holding its position.
  virtual bool commandJointPositions(const Eigen::Ref<const Eigen::VectorXd>& q_command) = 0;
  /// Number of joints.
  virtual int numJoints() const = 0;
};

/// One camera frame.
struct Frame {
  cv::Mat image;            ///< BGR, 8 bit, as the camera gives it (raw endoscope frame)
  double time_s = 0.0;      ///< capture time, same clock as the robot
  std::uint64_t sequence = 0; ///< increases by one per new frame; equal sequence = same frame
};

/// A camera: frames with their time.
class CameraSource {
 public:
  virtual ~CameraSource() = default;
  /// The newest frame; returns false when no frame is available (e.g. signal lost).
  virtual bool latestFrame(Frame& frame) = 0;
  /// Camera name (for logs).
  virtual std::string name() const = 0;
};

/// A ventilator's synchronisation output (beyond the paper, docs/method.md §respiratory-compensation): the
/// start of its latest cycle (inspiration onset) and its cycle period, on the robot's clock. A mechanical
/// ventilator's cycle is set by its rate; anaesthesia ventilators export the onset as a trigger.
struct VentilatorSync {
  double cycle_start_s = 0.0;  ///< onset of the latest cycle
  double period_s = 0.0;       ///< cycle period (60 / rate)
  std::uint64_t sequence = 0;  ///< increases by one per new cycle
  bool valid = false;
};

/// Phase in [0, 2π) at @p time_s of a ventilator whose cycle started at @p cycle_start_s with period
/// @p period_s (> 0); also for times before that onset.
inline double ventilatorPhase(double cycle_start_s, double period_s, double time_s) {
  const double cycles = (time_s - cycle_start_s) / period_s;
  const double phase = 2.0 * std::numbers::pi * (cycles - std::floor(cycles));
  return phase >= 2.0 * std::numbers::pi ? 0.0 : phase;
}

/// The time base of the control loop: simulated time in the simulator, wall clock on a real robot.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual double now() const = 0;
  /// Waits until @p time_s on this clock (the simulator advances its physics instead of sleeping).
  virtual void sleepUntil(double time_s) = 0;
};

}  // namespace pivot::servo
