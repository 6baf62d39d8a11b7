#pragma once
/// @file
/// The live system behind `pivot gui`: the MuJoCo simulator running in real time, the servo session,
/// and the threads that keep the control loop independent of rendering, vision and GUI load.
///
///   simulation thread  physics at 1 kHz paced to the wall clock; applies the newest joint command;
///                      renders the endoscope (30 Hz) and overview images (GL is used from this thread
///                      only); publishes joint state and ground truth into small mailboxes.
///   control thread     200 Hz on the wall clock: newest joint state → session.controlStep → command
///                      mailbox. It takes only the two mailbox mutexes (held for a copy), never the
///                      simulator's, so rendering, vision and HTTP load cannot delay it; the simulator
///                      plays the arm behind an FRI-like link.
///   encoder thread     JPEG-encodes each new image once for every viewer (FrameStore).
///   vision thread      session.processFrame on the newest endoscope frame (drops frames it is too slow for).
///   HTTP threads       (GuiServer) read snapshots, post requests.

#include "backend.hpp"

#include <pivot/robot/robot_model.hpp>
#include <pivot/servo/session.hpp>
#include <pivot/sim/simulation.hpp>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace pivot::gui {

struct LiveOptions {
  sim::Options sim;
  servo::SessionParams session;
  std::string graph_dir = "pivot-graph";  ///< Save/Load go here (and only here)
  bool load_graph_at_start = true;        ///< if graph_dir holds a saved graph
  double control_rate_hz = 200.0;
  double overview_rate_hz = 10.0;
  int jpeg_quality = 80;
  /// Run the control thread under SCHED_FIFO (priority 20) when the system allows it (root or
  /// CAP_SYS_NICE); otherwise it runs at normal priority. Reported as control_loop.realtime.
  bool realtime_priority = true;
  /// The simulated world waits for the vision thread: it does not run more than one camera period past
  /// a frame that has not been processed yet. On a machine too slow for real-time vision the simulation
  /// then runs slower than the wall clock (real_time_factor < 1) instead of letting the image-processing
  /// latency grow (which a real camera would not have at this rate); the closed loop behaves as in
  /// `pivot scenario`. false: the world never waits (latency as measured, vision_latency_s).
  bool pace_by_vision = true;
};

/// Wall-clock periods of the control loop, for the viewer-load measurement.
struct LoopStats {
  std::uint64_t steps = 0;
  double mean_period_s = 0.0;
  double max_period_s = 0.0;
  double p99_period_s = 0.0;
  double max_step_duration_s = 0.0;  ///< time inside one iteration (controlStep + mailboxes)
};

/// Newest-only frame store with waiting readers.
class FrameStore {
 public:
  void publish(std::shared_ptr<const EncodedFrame> frame);
  std::shared_ptr<const EncodedFrame> wait(std::uint64_t after_sequence, std::chrono::milliseconds timeout);
  void close();
  double fps() const;  ///< over the last second of publications

 private:
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::shared_ptr<const EncodedFrame> latest_;
  std::deque<std::chrono::steady_clock::time_point> recent_;
  bool closed_ = false;
};

class LiveSystem final : public Backend {
 public:
  /// Builds the simulator, the robot model and the session, initialises the RCM at the start pose
  /// (trocar := tip, λ = 1) and loads the graph from graph_dir if there is one. Threads start in start().
  /// @throws sim::SimError, robot::ModelError, std::runtime_error
  explicit LiveSystem(LiveOptions options);
  ~LiveSystem() override;

  void start();
  /// Stops every thread (motion stops: the simulator no longer advances). Idempotent.
  void shutdown();

  LoopStats controlLoopStats() const;
  void resetControlLoopStats();
  double realTimeFactor() const;
  std::string glBackend() const;

  // Backend
  nlohmann::json state() override;
  nlohmann::json graph() override;
  std::optional<std::string> viewPng(int id) override;
  std::shared_ptr<const EncodedFrame> nextFrame(Stream stream, std::uint64_t after_sequence,
                                                std::chrono::milliseconds timeout) override;
  Reply twist(const std::array<double, 6>& twist_camera) override;
  Reply capture() override;
  Reply execute(int target) override;
  Reply stop() override;
  Reply clearFault() override;
  Reply saveGraph() override;
  Reply loadGraph() override;
  nlohmann::json simInfo() override;
  Reply simInstrument(int index, const std::string& action) override;
  Reply simPhantom(const std::string& action) override;

 private:
  void simulationLoop();
  void controlLoop();
  void encoderLoop();
  void visionLoop();
  /// Runs @p task on the simulation thread and waits for it (at most 2 s).
  Reply onSimulation(std::function<Reply(sim::Simulation&)> task);
  void rebuildGraphSnapshot();
  Reply refusal(servo::Reason reason) const;
  double simTime() const;

  LiveOptions options_;
  robot::EndoscopeLinks scope_;
  std::unique_ptr<robot::RobotModel> model_;
  std::unique_ptr<sim::Simulation> sim_;
  std::unique_ptr<servo::ServoSession> session_;

  std::atomic<bool> running_{false};
  std::thread simulation_thread_, control_thread_, encoder_thread_, vision_thread_;

  // Mailboxes between the simulation thread and the control loop (the "FRI link").
  mutable std::mutex joint_mutex_;
  servo::JointState joint_state_;
  std::mutex command_mutex_;
  Eigen::VectorXd q_command_;
  std::uint64_t command_sequence_ = 0;

  // Simulation tasks from HTTP threads (scene controls).
  std::mutex task_mutex_;
  std::deque<std::packaged_task<Reply(sim::Simulation&)>> tasks_;

  // Newest raw images for the encoder and vision threads, and for capture.
  struct RawImages {
    servo::Frame endoscope;           ///< newest endoscope frame
    servo::JointState endoscope_state;  ///< joint state at its capture
    Eigen::Isometry3d camera_world = Eigen::Isometry3d::Identity();    ///< ground truth at its capture
    Eigen::Isometry3d camera_phantom = Eigen::Isometry3d::Identity();
    cv::Mat overview;
    std::uint64_t overview_sequence = 0;
    double overview_time_s = 0.0;
  };
  mutable std::mutex raw_mutex_;
  std::condition_variable raw_changed_;
  RawImages raw_;

  FrameStore endoscope_store_, overview_store_;

  // Ground truth and figures published by the simulation thread.
  mutable std::mutex truth_mutex_;
  nlohmann::json truth_ = nlohmann::json::object();
  double real_time_factor_ = 1.0;
  std::string gl_backend_;

  // Control-loop figures.
  mutable std::mutex stats_mutex_;
  std::vector<std::uint32_t> period_histogram_;  ///< 10 µs bins
  LoopStats stats_;
  double qd_norm_ = 0.0;
  bool moving_ = false;
  double last_moving_time_s_ = -1.0;
  std::atomic<double> vision_rate_hz_{0.0};
  std::atomic<double> vision_latency_s_{0.0};       ///< simulated time from capture to processed
  std::atomic<std::uint64_t> vision_done_{0};       ///< sequence of the last processed frame
  std::atomic<bool> realtime_{false};

  // Graph snapshot for the HTTP threads (rebuilt after capture / load).
  std::mutex operation_mutex_;      ///< serialises capture / execute / replaceGraph / save
  mutable std::mutex graph_mutex_;  ///< the snapshot below (held only for copies)
  nlohmann::json graph_json_;
  std::map<int, cv::Mat> view_images_;
  std::map<int, std::string> view_png_;
  int graph_version_ = 0;
};

}  // namespace pivot::gui
