#pragma once
/// @file
/// The runtime's ports: what a robot, a camera, a clock and (only in a simulator) a world offer to the
/// one servo loop (runtime.hpp). Backends — the MuJoCo simulator, ROS 2 topics over DDS, video files and
/// V4L2 — implement them; the runtime owns the threads and calls them as documented per method.
///
/// Real-time rule: RobotPort::latestJointState, RobotPort::commandJointPositions, Clock::now and
/// CameraPort::latestFrame are called from the control thread at the robot's period. They must not
/// block on I/O and must not allocate (a cv::Mat copy shares its pixels: no allocation).

#include <pivot/robot/joint_vector.hpp>
#include <pivot/servo/ports.hpp>
#include <pivot/vision/camera_model.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace pivot::runtime {

using robot::JointVector;
using servo::Frame;
using servo::JointState;

/// Joint limits of the arm as its controller enforces them (rad, rad/s), size = DOF.
struct JointLimits {
  JointVector position_lower;
  JointVector position_upper;
  JointVector velocity;
};

/// The arm. One state per period in, one position command per state out (KUKA FRI position mode,
/// ros2_control's forward position controller).
class RobotPort {
 public:
  virtual ~RobotPort() = default;
  /// For logs and errors: "sim", "lbr:/lbr", "ros2-control:/", …
  virtual std::string name() const = 0;
  /// Number of actuated joints; equals the controller's RobotModel::nq() (the factory checks).
  virtual int dof() const = 0;
  /// Joint names in command order (as in the URDF).
  virtual const std::vector<std::string>& jointNames() const = 0;
  virtual const JointLimits& limits() const = 0;
  /// Period of the robot's state/command cycle (s): the control thread runs at this period.
  virtual double period() const = 0;
  /// Copies the newest joint state into @p state (no allocation when @p state already has the size).
  /// @return false when no state has arrived yet. state.sequence increases by one per new measurement;
  ///         state.time_s is the measurement time on the runtime's Clock.
  virtual bool latestJointState(JointState& state) = 0;
  /// Sends the next joint position command (rad, size dof()).
  /// @return false when refused (wrong size, non-finite, outside the limits); the arm then holds.
  virtual bool commandJointPositions(const JointVector& q_command) = 0;
};

/// The endoscope camera.
class CameraPort {
 public:
  virtual ~CameraPort() = default;
  virtual std::string name() const = 0;
  /// The newest frame (pixels shared, not copied). frame.sequence increases per new frame;
  /// frame.time_s is its capture time on the runtime's Clock. @return false when none has arrived.
  virtual bool latestFrame(Frame& frame) = 0;
  /// Two-phase delivery, for a camera whose pixels take time to make (a simulator renders them): the
  /// newest frame's sequence and time at once, its pixels perhaps not yet (frame.image may be empty);
  /// completeFrame then waits for them, on any thread. The runtime uses it so that its vision worker, not
  /// the control thread, waits for the pixels. By default latestFrame, pixels included.
  virtual bool latestFrameDeferred(Frame& frame) { return latestFrame(frame); }
  /// Puts the pixels of a frame from latestFrameDeferred into @p frame.image, waiting for them (no-op when
  /// it has them). @return false when they cannot be had (the frame is lost).
  virtual bool completeFrame(Frame& frame) { return !frame.image.empty(); }
  /// The calibration (K, D, size) of the raw frames this camera delivers.
  virtual vision::CameraModel cameraModel() const = 0;
  /// Nominal frame rate (Hz), for watchdog defaults and pacing of recordings.
  virtual double frameRate() const = 0;
  /// The runtime's vision worker took frame @p sequence (busy = true) or finished with it (false). A
  /// simulator that paces its world by the vision worker waits while it is busy (so a slow machine slows
  /// the simulated world instead of growing the image latency); a real camera ignores it.
  virtual void visionBusy(bool busy, std::uint64_t sequence) {
    (void)busy;
    (void)sequence;
  }
};

/// The time base of the loop.
class Clock {
 public:
  virtual ~Clock() = default;
  /// Seconds on this clock.
  virtual double now() const = 0;
  /// Returns once now() ≥ @p time_s: a wall clock sleeps; a simulated clock advances the world.
  virtual void sleepUntil(double time_s) = 0;
  /// true: time passes only through sleepUntil (a simulator). The runtime then simulates the vision
  /// worker's processing time (RuntimeOptions::vision_latency_s) so results do not depend on the machine.
  virtual bool simulated() const = 0;
};

/// The steady wall clock: seconds of std::chrono::steady_clock (every WallClock agrees, so backends
/// without a clock of their own stamp arrivals with wallTime()).
class WallClock final : public Clock {
 public:
  double now() const override;
  void sleepUntil(double time_s) override;
  bool simulated() const override { return false; }
};

/// Seconds on the steady clock (what WallClock::now() returns).
double wallTime();

/// A ventilator's synchronisation output (optional: Backends::ventilator is null when none is connected).
/// Feeds the servo's respiratory compensation (docs/method.md §respiratory-compensation). Called from the
/// control thread at the robot's period: must not block or allocate.
class VentilatorPort {
 public:
  virtual ~VentilatorPort() = default;
  virtual std::string name() const = 0;
  /// The latest cycle onset and period on the runtime's Clock. @return false when none has arrived.
  virtual bool latestSync(servo::VentilatorSync& sync) = 0;
};

/// What only a simulator knows: evaluation ground truth.
struct WorldTruth {
  double time_s = 0.0;
  JointVector q;                                          ///< true joint positions (rad)
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();   ///< true optical frame
  Eigen::Isometry3d T_world_phantom = Eigen::Isometry3d::Identity();  ///< the patient/phantom frame
  /// The frame of the tissue the endoscope sees (moves with the organs' breathing, not the port's): views'
  /// ground truth and the tip deviation are measured in it.
  Eigen::Isometry3d T_world_tissue = Eigen::Isometry3d::Identity();
  Eigen::Vector3d p_trocar_world = Eigen::Vector3d::Zero();           ///< the true port position
  double rcm_deviation_m = 0.0;    ///< true shaft line to the true port
  double wall_force_n = 0.0;       ///< force of the shaft on the abdominal wall (0 when rigid)
  double insertion_m = 0.0;        ///< tip depth beyond the port
};

/// One scene control a simulator offers (e.g. {"instrument:0", {"insert", "retract", "move", "hold"}}).
struct WorldControl {
  std::string target;
  std::vector<std::string> actions;
};

/// Commanded steps a real arm would refuse (counted by the simulated arm).
struct LimitViolationCounts {
  int position = 0;
  int velocity = 0;
  int rejected = 0;
  int total() const { return position + velocity + rejected; }
};

/// Simulator-only controls and ground truth. Optional: a real system has none (Backends::world null).
/// Not called from the control thread; implementations serialise with their own world.
class WorldPort {
 public:
  virtual ~WorldPort() = default;
  virtual WorldTruth truth() = 0;
  /// An image of the scene from outside (GUI); empty when there is none.
  virtual cv::Mat overviewImage() = 0;
  virtual std::vector<WorldControl> controls() const = 0;
  /// Runs a scene control. @return "" when done, else why not (unknown target or action, …).
  /// Scripted forms (a simulator's): "phantom" "move_to ROT_RAD TILT_RAD DURATION_S";
  /// "instrument:I" "path DT YAW_RAD PITCH_RAD INSERTION_M [DT …]" (DT: seconds from now).
  virtual std::string act(const std::string& target, const std::string& action) = 0;
  virtual LimitViolationCounts limitViolations() = 0;
  virtual void resetLimitViolations() = 0;
};

}  // namespace pivot::runtime
