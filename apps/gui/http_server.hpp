#pragma once
/// @file
/// The GUI's HTTP server: the page from web/, the JSON API, the MJPEG streams and the control WebSocket.
/// Event-driven (Boost.Beast on Asio, issue 14): one network thread parses every request and never
/// blocks; backend calls other than STOP run on a small worker pool; MJPEG frames are pushed by one pump
/// thread per stream to every viewer (a slow viewer skips frames, it never holds anything up).
///
/// Guarantees (docs: README "Browser GUI", API in apps/gui/http_server.cpp's route table):
/// - STOP always lands: any POST /api/stop that passes the Host, token and Origin checks calls
///   Backend::stop() on the network thread as soon as its header is parsed — whatever its body, content
///   type or length, and on a connection over the per-address cap — and is answered 200.
/// - Each whole request (header and body) has one deadline that bytes do not renew; connections per
///   client address are capped; at the global cap the oldest connection that has not sent a complete
///   request is dropped to make room.
/// - Host check first (403): only the bound address and the loopback names, so a DNS-rebinding page
///   cannot reach the API; Origin check on control requests; a token for any non-loopback bind.
/// - The control lease is a secret the server issues at claim (X-Pivot-Lease), never a client-chosen id.
/// - One instance per port: the listening socket does not use SO_REUSEPORT; a port in use is an error.

#include "backend.hpp"

#include <memory>
#include <string>

namespace pivot::gui {

struct ServerOptions {
  std::string bind = "127.0.0.1";
  int port = 8080;                 ///< 0: an ephemeral port (see GuiServer::port())
  std::string token;               ///< empty: no authentication (allowed on loopback only)
  std::string web_dir;             ///< the page; empty: webDirectory()
  /// The controlling client loses control when it has sent nothing for this long (the page polls the
  /// state at 10 Hz and sends a heartbeat on its WebSocket, which keep its lease).
  double control_lease_s = 2.0;
  /// Deadline of one whole request, header and body together, from its first byte's wait (s).
  double request_timeout_s = 5.0;
  /// Deadline of a request on a connection over the per-address cap (only STOP is served there) (s).
  double restricted_timeout_s = 1.0;
  /// Deadline of one response write (s); a viewer whose frame takes longer is dropped.
  double write_timeout_s = 5.0;
  /// A keep-alive connection with no new request for this long is closed (s).
  double idle_timeout_s = 5.0;
  /// The controlling WebSocket's loss (closed, or silent for this long) stops motion (s).
  double heartbeat_timeout_s = 1.0;
  int max_connections_per_address = 32;
  int max_connections = 256;
  int worker_threads = 2;          ///< backend calls other than STOP; never the network thread
  int max_pending_jobs = 64;       ///< requests waiting for a worker beyond this get 503
};

/// web/ next to the executable's share dir (../share/pivot/web), else PIVOT_WEB_DIR, else the source tree.
std::string webDirectory();
/// true for 127.0.0.1, ::1, localhost (and 127.x.y.z).
bool isLoopback(const std::string& bind);
/// 32 hex digits from std::random_device.
std::string generateToken();

class GuiServer {
 public:
  /// @throws std::invalid_argument for a non-loopback bind without a token, a missing web directory or
  /// an option out of range.
  GuiServer(Backend& backend, ServerOptions options);
  ~GuiServer();
  GuiServer(const GuiServer&) = delete;
  GuiServer& operator=(const GuiServer&) = delete;

  /// Binds and listens (no request is served yet). @throws std::runtime_error when the address or
  /// port cannot be had (a port in use included), naming it. Idempotent.
  void listen();
  /// listen() if needed, then serves on threads of its own.
  void start();
  /// Stops accepting, ends open connections and streams, joins. Idempotent.
  void stop();
  int port() const;
  const ServerOptions& options() const;
  /// Open MJPEG streams (all streams together).
  int viewers() const;
  /// Open connections (HTTP and WebSocket).
  int connections() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace pivot::gui
