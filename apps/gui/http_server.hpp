#pragma once
/// @file
/// The GUI's HTTP server (cpp-httplib): the page from web/, the JSON API, the MJPEG streams.
/// Security (issue 7): loopback by default, a token for any other bind (checked on every API request),
/// one controlling client at a time, an Origin check on control requests, a 4xx that changes nothing for
/// every malformed or unknown request. The API is documented in docs/gui.md.

#include "backend.hpp"

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace httplib {
class Server;
struct Request;
struct Response;
}  // namespace httplib

namespace pivot::gui {

struct ServerOptions {
  std::string bind = "127.0.0.1";
  int port = 8080;                 ///< 0: an ephemeral port (see GuiServer::port())
  std::string token;               ///< empty: no authentication (allowed on loopback only)
  std::string web_dir;             ///< the page; empty: webDirectory()
  /// The controlling client loses control when it has sent nothing for this long (the page polls the
  /// state at 10 Hz, which keeps its lease).
  double control_lease_s = 2.0;
  int worker_threads = 64;         ///< each open MJPEG stream holds one
};

/// web/ next to the executable's share dir (../share/pivot/web), else PIVOT_WEB_DIR, else the source tree.
std::string webDirectory();
/// true for 127.0.0.1, ::1, localhost (and 127.x.y.z).
bool isLoopback(const std::string& bind);
/// 32 hex digits from std::random_device.
std::string generateToken();

class GuiServer {
 public:
  /// @throws std::invalid_argument for a non-loopback bind without a token or a missing web directory.
  GuiServer(Backend& backend, ServerOptions options);
  ~GuiServer();
  GuiServer(const GuiServer&) = delete;
  GuiServer& operator=(const GuiServer&) = delete;

  /// Binds and starts serving on a thread of its own. @throws std::runtime_error when the bind fails.
  void start();
  /// Stops accepting, ends open streams and joins. Idempotent.
  void stop();
  int port() const { return port_; }
  const ServerOptions& options() const { return options_; }
  /// Open MJPEG streams (all streams together).
  int viewers() const { return viewers_.load(); }

 private:
  void routes();
  bool authorised(const httplib::Request& request) const;
  bool sameOrigin(const httplib::Request& request) const;
  /// Refreshes the lease of the holder; returns whether @p client holds it (claiming it when free).
  bool holdsControl(const std::string& client, bool claim);
  nlohmann::json controlJson(const std::string& client);

  Backend& backend_;
  ServerOptions options_;
  std::unique_ptr<httplib::Server> server_;
  std::thread thread_;
  int port_ = -1;
  std::atomic<bool> stopping_{false};
  std::atomic<int> viewers_{0};
  std::mutex lease_mutex_;
  std::string lease_holder_;
  std::chrono::steady_clock::time_point lease_seen_{};
};

}  // namespace pivot::gui
