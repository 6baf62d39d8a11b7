#pragma once
/// @file
/// The other side of pivot's backends, for the simulator served as a DDS robot (`pivot sim serve`),
/// tests with a peer in the same process, and benchmarks: an lbr_fri_ros2_stack-like arm, a
/// ros2_control-like arm, an image publisher, pivot's status and the simulator's ground truth.
/// Samples are published exactly as given (NaN, any length, any time stamp): tests use that to send
/// malformed states.

#include <pivot/dds/domain.hpp>
#include <pivot/robot/joint_vector.hpp>
#include <pivot/servo/session.hpp>
#include <pivot/vision/camera_model.hpp>

#include <opencv2/core/mat.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace pivot::dds {

using robot::JointVector;

/// One lbr_fri_idl/LBRState (the fields pivot fills; the rest are 0).
struct LbrStateSample {
  double sample_time_s = 0.005;
  double stamp_s = 0.0;  ///< time_stamp_sec + time_stamp_nano_sec (robot controller time)
  std::array<double, 7> measured_joint_position{};
  std::array<double, 7> commanded_joint_position{};
  std::array<double, 7> external_torque{};
  std::array<double, 7> ipo_joint_position{};
};

/// An arm speaking lbr_fri_ros2_stack's topics: publishes rt/NS/state, receives
/// rt/NS/command/joint_position.
class LbrArmPeer {
 public:
  LbrArmPeer(std::shared_ptr<Domain> domain, const std::string& ns = "lbr");
  ~LbrArmPeer();
  void publishState(const LbrStateSample& state);
  /// The newest command not taken yet. @return false when none arrived since the last call.
  bool takeCommand(std::array<double, 7>& q_command);
  /// Called on the receive thread for every command (before takeCommand sees it).
  void setCommandCallback(std::function<void(const std::array<double, 7>&)> callback);
  std::uint64_t commandsReceived() const;
  /// Matched command writers and state readers (discovery).
  int matchedPeers() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// An arm speaking ros2_control's topics: publishes rt/NS/joint_states, receives
/// rt/NS/forward_position_controller/commands.
class Ros2ControlPeer {
 public:
  Ros2ControlPeer(std::shared_ptr<Domain> domain, const std::string& ns = "");
  ~Ros2ControlPeer();
  /// Publishes names and positions as given (lengths may differ, for tests).
  void publishJointState(const std::vector<std::string>& names, const std::vector<double>& position,
                         double stamp_s);
  bool takeCommand(std::vector<double>& q_command);
  std::uint64_t commandsReceived() const;
  int matchedPeers() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// Publishes sensor_msgs/Image and sensor_msgs/CameraInfo (best-effort, keep-last 1).
class ImagePublisher {
 public:
  /// @param image_topic ROS name ("/endoscope/image_raw"); camera_info goes to its sibling topic.
  ImagePublisher(std::shared_ptr<Domain> domain, const std::string& image_topic,
                 const std::string& camera_info_topic = {});
  ~ImagePublisher();
  /// @param encoding "bgr8", "rgb8" or "mono8" (or anything, for tests); the pixels are sent as they are.
  void publish(const cv::Mat& image, const std::string& encoding, double stamp_s,
               const std::string& frame_id = "endoscope_optical_frame");
  void publishCameraInfo(const vision::CameraModel& camera, double stamp_s,
                         const std::string& frame_id = "endoscope_optical_frame");
  int matchedReaders() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// pivot_msgs/ServoStatus on rt/pivot/status (reliable, keep-last 10).
struct ServoStatusSample {
  double stamp_s = 0.0;
  std::string state;
  std::string reason;
  int current_vertex = -1;
  int target_vertex = -1;
  double mpd_px = 0.0;
  double rcm_deviation_m = 0.0;
  double lambda = 0.0;
  std::array<double, 6> task_error{};
  double time_s = 0.0;
  std::uint32_t refused_joint_states = 0;
  std::uint32_t refused_frames = 0;
  std::string last_refusal;
};

class StatusPublisher {
 public:
  explicit StatusPublisher(std::shared_ptr<Domain> domain, const std::string& topic = "/pivot/status");
  ~StatusPublisher();
  void publish(const ServoStatusSample& status);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

class StatusSubscriber {
 public:
  explicit StatusSubscriber(std::shared_ptr<Domain> domain, const std::string& topic = "/pivot/status");
  ~StatusSubscriber();
  /// The newest status. @return false before the first.
  bool latest(ServoStatusSample& status) const;
  std::uint64_t received() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// The status of @p feedback (state and reason as servo::toString gives them).
ServoStatusSample statusFromFeedback(const servo::Feedback& feedback, double stamp_s);

/// Operator requests as ROS 2 topics under PREFIX (default /pivot), reliable, keep-last 10:
///   PREFIX/capture      std_msgs/Empty   store the current view
///   PREFIX/execute      std_msgs/Int32   servo to that view-graph vertex
///   PREFIX/stop         std_msgs/Empty   stop (cancel) the servo
///   PREFIX/clear_fault  std_msgs/Empty   clear a latched fault
/// e.g. `ros2 topic pub --once /pivot/execute std_msgs/msg/Int32 "{data: 2}"`.
struct RequestHandlers {
  std::function<void()> capture;
  std::function<void(int target)> execute;
  std::function<void()> stop;
  std::function<void()> clear_fault;
};

/// Calls the handlers on the receive thread as requests arrive (a handler left empty ignores them).
class RequestSubscriber {
 public:
  RequestSubscriber(std::shared_ptr<Domain> domain, RequestHandlers handlers, const std::string& prefix = "/pivot");
  ~RequestSubscriber();

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// Sends requests (tests, tools; a ROS 2 user types `ros2 topic pub`).
class RequestPublisher {
 public:
  explicit RequestPublisher(std::shared_ptr<Domain> domain, const std::string& prefix = "/pivot");
  ~RequestPublisher();
  void capture();
  void execute(int target);
  void stop();
  void clearFault();
  /// Readers matched on all four topics.
  bool matched() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// pivot_msgs/SimGroundTruth on rt/pivot/sim/ground_truth (reliable, keep-last 10).
struct GroundTruthSample {
  double stamp_s = 0.0;
  double time_s = 0.0;  ///< simulated time
  std::vector<double> q;
  std::array<double, 3> camera_position{};
  std::array<double, 4> camera_orientation{0, 0, 0, 1};  ///< x, y, z, w
  std::array<double, 3> phantom_position{};
  std::array<double, 4> phantom_orientation{0, 0, 0, 1};
  std::array<double, 3> trocar_position{};
  double rcm_deviation_m = 0.0;
  double insertion_m = 0.0;
  double wall_force_n = 0.0;
  std::array<double, 3> tissue_position{};  ///< the organs' frame (runtime::WorldTruth::T_world_tissue)
  std::array<double, 4> tissue_orientation{0, 0, 0, 1};
};

class GroundTruthPublisher {
 public:
  explicit GroundTruthPublisher(std::shared_ptr<Domain> domain);
  ~GroundTruthPublisher();
  void publish(const GroundTruthSample& truth);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

class GroundTruthSubscriber {
 public:
  explicit GroundTruthSubscriber(std::shared_ptr<Domain> domain);
  ~GroundTruthSubscriber();
  bool latest(GroundTruthSample& truth) const;
  std::uint64_t received() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// One pivot_msgs/VentilatorCycle: a breath's onset (dds::DdsVentilator reads it).
struct VentilatorCycleSample {
  double stamp_s = 0.0;        ///< the onset on the sender's clock (header stamp; informational)
  std::uint32_t sequence = 0;  ///< cycle count
  double period_s = 0.0;       ///< the set period (s)
  double delay_s = 0.0;        ///< from the onset to publication (s)
};

/// A ventilator bridge's side of rt/pivot/ventilator ; values are sent as given.
class VentilatorPublisher {
 public:
  explicit VentilatorPublisher(std::shared_ptr<Domain> domain, const std::string& topic = "/pivot/ventilator");
  ~VentilatorPublisher();
  void publish(const VentilatorCycleSample& cycle);
  int matchedReaders() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// What a scene control did: "" or the reason it was refused, and the limit counts after it.
struct SimActResult {
  std::string error;
  int limit_position = 0, limit_velocity = 0, limit_rejected = 0;
};

/// The simulator's side of rt/pivot/sim/act: requests are queued on the receive thread and handled by
/// the simulation's loop (poll), which answers each on rt/pivot/sim/act_result.
class SimActServer {
 public:
  using Handler = std::function<SimActResult(const std::string& target, const std::string& action)>;
  explicit SimActServer(std::shared_ptr<Domain> domain);
  ~SimActServer();
  /// Handles the queued requests with @p handler and answers them. @return how many.
  int poll(const Handler& handler);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// The client side: one request, waits for its answer.
class SimActClient {
 public:
  explicit SimActClient(std::shared_ptr<Domain> domain);
  ~SimActClient();
  /// @throws DdsError when no answer comes within @p timeout_s.
  SimActResult act(const std::string& target, const std::string& action, double timeout_s = 5.0);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace pivot::dds
