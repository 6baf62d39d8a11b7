#pragma once
/// @file
/// What the GUI's HTTP server drives: the live system behind `pivot gui` (simulator + servo session,
/// apps/gui/live_system.hpp) or, one day, a real arm. The server validates the request's form (JSON
/// types, ranges, authentication, the control lease); the backend decides whether the system accepts it.
///
/// Threads: every method is called from HTTP worker threads, concurrently; implementations are
/// thread-safe and never block on the control loop.

#include <nlohmann/json.hpp>

#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

namespace pivot::gui {

/// The answer to a request: an HTTP status and a JSON body. A refusal (4xx) carries "error" (words) and
/// "code" (machine-readable) and has changed nothing.
struct Reply {
  int status = 200;
  nlohmann::json body = nlohmann::json::object();

  static Reply ok(nlohmann::json body = nlohmann::json::object()) { return {200, std::move(body)}; }
  static Reply refused(int status, std::string code, std::string error) {
    return {status, {{"code", std::move(code)}, {"error", std::move(error)}}};
  }
  bool accepted() const { return status >= 200 && status < 300; }
};

enum class Stream { Endoscope, Overview };

/// One JPEG-encoded image, shared by every viewer of a stream (encoded once per frame).
struct EncodedFrame {
  std::string jpeg;
  std::uint64_t sequence = 0;  ///< increases by one per published frame of its stream
  double time_s = 0.0;         ///< capture time on the system's clock
};

class Backend {
 public:
  virtual ~Backend() = default;

  /// Session state, reason, vertices, MPD, task error, RCM deviation, velocity, camera and loop figures.
  virtual nlohmann::json state() = 0;
  /// {"version", "views": [{id, capture_time_s, joint_positions}], "edges": [{a, b, inliers}]}.
  virtual nlohmann::json graph() = 0;
  /// The stored (processed) image of view @p id as PNG; nullopt for an unknown view.
  virtual std::optional<std::string> viewPng(int id) = 0;
  /// The first frame of @p stream newer than @p after_sequence, waiting at most @p timeout;
  /// null on timeout or shutdown.
  virtual std::shared_ptr<const EncodedFrame> nextFrame(Stream stream, std::uint64_t after_sequence,
                                                        std::chrono::milliseconds timeout) = 0;

  /// Teleoperation twist [v_x, v_y, v_z, ω_x, ω_y, ω_z] in the camera frame (m/s, rad/s).
  virtual Reply twist(const std::array<double, 6>& twist_camera) = 0;
  virtual Reply capture() = 0;
  virtual Reply execute(int target) = 0;
  /// Always accepted: velocity zero from the next control step.
  virtual Reply stop() = 0;
  virtual Reply clearFault() = 0;
  virtual Reply saveGraph() = 0;
  virtual Reply loadGraph() = 0;

  /// What the system's world offers (runtime::WorldPort: a simulator's scene controls, e.g.
  /// {"controls": [{"target": "instrument:0", "actions": [...]}, ...], "instruments": [...], "graph_dir"});
  /// an empty object on a real system, which has no world.
  virtual nlohmann::json worldInfo() = 0;
  /// Runs scene control @p action on @p target ("instrument:0", "phantom", …); 404 when there is no world
  /// or no such target, 400 for an unknown action.
  virtual Reply worldControl(const std::string& target, const std::string& action) = 0;
};

}  // namespace pivot::gui
