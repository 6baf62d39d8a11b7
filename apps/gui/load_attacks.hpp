#pragma once
/// @file
/// Hostile load on a GUI server on loopback, for `pivot gui-load` and the server tests: slow-header
/// clients (one header line every 2 s), half-open sockets (connect, send nothing), MJPEG viewers and
/// pollers of /api/state; and STOP latency measured under it. Every socket goes to 127.0.0.1 only;
/// everything stops when the Attack object goes.

#include "http_client.hpp"

#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace pivot::gui::client {

struct AttackMix {
  std::string name = "none";
  int slow_headers = 0;  ///< connections sending one header line every slow_interval_s, never finishing
  int half_open = 0;     ///< connections that send nothing
  int viewers = 0;       ///< MJPEG viewers of the endoscope stream (reading and discarding)
  int pollers = 0;       ///< threads polling GET /api/state back to back
  double slow_interval_s = 2.0;
};

/// The mixes of issue 14's "Why" at a scale factor (1.0: 100 slow headers, 200 half-open, 70 viewers,
/// 20 pollers), each alone, then all together.
std::vector<AttackMix> standardMixes(double scale = 1.0);

class Attack {
 public:
  /// Starts the load at once (connections open within a few tens of milliseconds).
  Attack(int port, const AttackMix& mix, Headers headers = {});
  ~Attack();
  Attack(const Attack&) = delete;
  Attack& operator=(const Attack&) = delete;
  /// Attacker sockets open now (slow headers, half-open, viewers).
  int openSockets() const { return open_.load(); }
  /// Poller requests answered (any status) so far.
  long pollsAnswered() const { return polls_.load(); }
  /// Bytes the viewers received.
  long long viewerBytes() const { return viewer_bytes_.load(); }

 private:
  void socketLoop();
  int port_;
  AttackMix mix_;
  Headers headers_;
  std::atomic<bool> stop_{false};
  std::atomic<int> open_{0};
  std::atomic<long> polls_{0};
  std::atomic<long long> viewer_bytes_{0};
  std::thread socket_thread_;
  std::vector<std::thread> pollers_;
};

struct StopLatency {
  std::vector<double> ms;  ///< each STOP's round trip (request sent → 200 received)
  int failed = 0;          ///< STOPs not answered 200 within the timeout
  double p50_ms() const;
  double max_ms() const;
};

/// Sends @p count STOPs (POST /api/stop, empty body), one every @p interval_s, each on a new connection.
StopLatency measureStop(int port, int count, double interval_s, const Headers& headers = {}, double timeout_s = 10.0);

}  // namespace pivot::gui::client
