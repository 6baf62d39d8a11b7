#pragma once
/// @file
/// The live system behind `pivot gui`: an HTTP adapter over the runtime (include/pivot/runtime). The
/// runtime runs the control thread and the vision worker on whatever backends it was given — the simulator
/// in real time by default, a real arm and camera otherwise; this class only translates requests, encodes
/// images for the viewers (one JPEG per frame, shared) and keeps a JSON snapshot of the view graph.
///
///   encoder thread   JPEG-encodes each new camera frame (and the simulator's overview) once for every viewer.
///   HTTP threads     (GuiServer) read snapshots, post requests; none of them waits on the control loop.

#include "backend.hpp"

#include <pivot/robot/robot_model.hpp>
#include <pivot/runtime/runtime.hpp>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

namespace pivot::gui {

struct LiveOptions {
  std::string robot = "sim";                ///< robot backend name (runtime::BackendFactory)
  std::string camera;                       ///< camera backend name; empty: the robot backend's own
  std::string ventilator;                   ///< ventilator backend name; empty: the robot backend's own, or none
  std::string urdf_path;                    ///< empty: the default robot
  std::string scope = "tilt";
  std::map<std::string, std::string> backend_options;  ///< e.g. "seed"; "realtime" is set for "sim"
  servo::SessionParams session;
  runtime::RuntimeOptions runtime;          ///< realtime_priority defaults to true here
  std::string graph_dir = "pivot-graph";    ///< Save/Load go here (and only here)
  bool load_graph_at_start = true;          ///< if graph_dir holds a saved graph
  double overview_rate_hz = 10.0;
  int jpeg_quality = 80;
  /// The simulated world waits for the vision worker (sim backend in real time; see sim/backend.hpp).
  bool pace_by_vision = true;
  LiveOptions() { runtime.realtime_priority = true; }
};

/// Periods of the control loop, for the viewer-load measurement.
struct LoopStats {
  std::uint64_t steps = 0;
  double mean_period_s = 0.0;
  double max_period_s = 0.0;
  double p99_period_s = 0.0;
  double max_step_duration_s = 0.0;  ///< time inside one tick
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
  /// Builds the backends (the simulator in real time by default), the runtime and its session, initialises
  /// the RCM at the current pose (trocar := tip, λ = 1) and loads the graph from graph_dir if there is one.
  /// Threads start in start().
  /// @throws runtime::BackendError, sim::SimError, robot::ModelError, std::runtime_error
  explicit LiveSystem(LiveOptions options);
  ~LiveSystem() override;

  void start();
  /// Stops every thread; the arm holds. Idempotent.
  void shutdown();

  runtime::Runtime& runtime() { return *runtime_; }
  LoopStats controlLoopStats() const;
  void resetControlLoopStats();
  double realTimeFactor() const;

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
  nlohmann::json worldInfo() override;
  Reply worldControl(const std::string& target, const std::string& action) override;

 private:
  void encoderLoop();
  void rebuildGraphSnapshot();
  Reply refusal(servo::Reason reason) const;

  LiveOptions options_;
  robot::EndoscopeLinks scope_;
  std::unique_ptr<robot::RobotModel> model_;
  std::unique_ptr<runtime::Runtime> runtime_;

  std::atomic<bool> running_{false};
  std::thread encoder_thread_;
  FrameStore endoscope_store_, overview_store_;

  // Real-time factor of the robot's clock against the wall clock (1 on hardware; < 1 when a simulated
  // world waits for vision).
  mutable std::mutex rtf_mutex_;
  double rtf_ = 1.0;

  // Graph snapshot for the HTTP threads (rebuilt after capture / load).
  std::mutex operation_mutex_;      ///< serialises capture / execute / replaceGraph / save
  mutable std::mutex graph_mutex_;  ///< the snapshot below (held only for copies)
  nlohmann::json graph_json_;
  std::map<int, cv::Mat> view_images_;
  std::map<int, std::string> view_png_;
  int graph_version_ = 0;
};

}  // namespace pivot::gui
