// Hostile load on a loopback GUI server (see load_attacks.hpp).
#include "load_attacks.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace pivot::gui::client {
using Clock = std::chrono::steady_clock;

std::vector<AttackMix> standardMixes(double scale) {
  auto n = [scale](int count) { return std::max(1, static_cast<int>(std::lround(count * scale))); };
  AttackMix slow{"slow_headers", n(100), 0, 0, 0};
  AttackMix half{"half_open", 0, n(200), 0, 0};
  AttackMix view{"viewers", 0, 0, n(70), 0};
  AttackMix poll{"pollers", 0, 0, 0, n(20)};
  AttackMix all{"all", n(100), n(200), n(70), n(20)};
  return {AttackMix{}, slow, half, view, poll, all};
}

namespace {
enum class Kind { Slow, Half, Viewer };
struct Socket {
  Kind kind;
  int fd = -1;
  Clock::time_point next_action{};
  int lines = 0;  // header lines sent on this connection
};

int connectLoopback(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<std::uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 && errno != EINPROGRESS) {
    ::close(fd);
    return -1;
  }
  return fd;
}
}  // namespace

Attack::Attack(int port, const AttackMix& mix, Headers headers) : port_(port), mix_(mix), headers_(std::move(headers)) {
  socket_thread_ = std::thread([this] { socketLoop(); });
  for (int i = 0; i < mix_.pollers; ++i) {
    pollers_.emplace_back([this] {
      HttpClient client(port_, "127.0.0.1", 5.0);
      while (!stop_) {
        client.get("/api/state", headers_);
        ++polls_;
      }
    });
  }
}

Attack::~Attack() {
  stop_ = true;
  if (socket_thread_.joinable()) socket_thread_.join();
  for (auto& t : pollers_) t.join();
}

void Attack::socketLoop() {
  std::vector<Socket> sockets;
  for (int i = 0; i < mix_.slow_headers; ++i) sockets.push_back({Kind::Slow});
  for (int i = 0; i < mix_.half_open; ++i) sockets.push_back({Kind::Half});
  for (int i = 0; i < mix_.viewers; ++i) sockets.push_back({Kind::Viewer});
  std::string extra;
  for (const auto& [name, value] : headers_) extra += name + ": " + value + "\r\n";
  const std::string host = "Host: 127.0.0.1:" + std::to_string(port_) + "\r\n";
  auto send_all = [](int fd, const std::string& s) { return ::send(fd, s.data(), s.size(), MSG_NOSIGNAL) >= 0; };
  std::vector<char> sink(65536);
  std::vector<pollfd> fds;
  while (!stop_) {
    const auto now = Clock::now();
    for (Socket& s : sockets) {
      if (s.fd < 0 && now >= s.next_action) {
        s.fd = connectLoopback(port_);
        if (s.fd < 0) {
          s.next_action = now + std::chrono::milliseconds(100);
          continue;
        }
        ++open_;
        s.lines = 0;
        s.next_action = now + std::chrono::milliseconds(20);  // let the connect finish
        if (s.kind == Kind::Half) s.next_action = Clock::time_point::max();
      } else if (s.fd >= 0 && now >= s.next_action) {
        bool ok = true;
        if (s.kind == Kind::Slow) {
          // The request line first, then one header line per interval, never the blank line.
          ok = send_all(s.fd, s.lines++ == 0 ? "GET /api/state HTTP/1.1\r\n" + host : "X-Slow-" + std::to_string(s.lines) + ": 1\r\n");
          s.next_action = now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(mix_.slow_interval_s));
        } else if (s.kind == Kind::Viewer) {
          ok = send_all(s.fd, "GET /api/stream/endoscope.mjpg HTTP/1.1\r\n" + host + extra + "\r\n");
          s.next_action = Clock::time_point::max();
        }
        if (!ok) {
          ::close(s.fd);
          s.fd = -1;
          --open_;
          s.next_action = now + std::chrono::milliseconds(100);
        }
      }
    }
    fds.clear();
    for (const Socket& s : sockets) fds.push_back({s.fd, POLLIN, 0});
    ::poll(fds.data(), fds.size(), 20);
    for (std::size_t i = 0; i < sockets.size(); ++i) {
      Socket& s = sockets[i];
      if (s.fd < 0 || !(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      const ssize_t n = ::recv(s.fd, sink.data(), sink.size(), MSG_DONTWAIT);
      if (n > 0) {
        if (s.kind == Kind::Viewer) viewer_bytes_ += n;
        continue;
      }
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) continue;
      // Closed by the server (deadline, eviction, refusal): come back, as an attacker would.
      ::close(s.fd);
      s.fd = -1;
      --open_;
      s.next_action = Clock::now() + std::chrono::milliseconds(50);
    }
  }
  for (Socket& s : sockets) {
    if (s.fd >= 0) ::close(s.fd);
  }
  open_ = 0;
}

double StopLatency::p50_ms() const {
  if (ms.empty()) return 0.0;
  std::vector<double> sorted = ms;
  std::sort(sorted.begin(), sorted.end());
  return sorted[sorted.size() / 2];
}
double StopLatency::max_ms() const { return ms.empty() ? 0.0 : *std::max_element(ms.begin(), ms.end()); }

StopLatency measureStop(int port, int count, double interval_s, const Headers& headers, double timeout_s) {
  StopLatency result;
  HttpClient client(port, "127.0.0.1", timeout_s);
  for (int i = 0; i < count; ++i) {
    const auto start = Clock::now();
    const HttpReply reply = client.request("POST", "/api/stop", headers, "");
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
    if (reply.status == 200) {
      result.ms.push_back(ms);
    } else {
      ++result.failed;
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(interval_s));
  }
  return result;
}

}  // namespace pivot::gui::client
