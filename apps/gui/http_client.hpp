#pragma once
/// @file
/// A small blocking HTTP/1.1 and WebSocket client (Boost.Beast) for the GUI server's tests and
/// `pivot gui-load`: one connection per request, a deadline on each, raw requests for malformed input.

#include <nlohmann/json.hpp>

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace pivot::gui::client {

using Headers = std::vector<std::pair<std::string, std::string>>;

struct HttpReply {
  int status = 0;  ///< 0: no response (error says why)
  std::string body;
  std::map<std::string, std::string> headers;  ///< names in lower case
  std::string error;
  explicit operator bool() const { return status > 0; }
  std::string header(const std::string& name) const;
  nlohmann::json json() const { return nlohmann::json::parse(body, nullptr, false); }
};

class HttpClient {
 public:
  explicit HttpClient(int port, std::string host = "127.0.0.1", double timeout_s = 5.0)
      : port_(port), host_(std::move(host)), timeout_s_(timeout_s) {}
  void setTimeout(double seconds) { timeout_s_ = seconds; }
  int port() const { return port_; }

  HttpReply get(const std::string& target, const Headers& headers = {});
  HttpReply post(const std::string& target, const std::string& body, const std::string& content_type = "application/json",
                 const Headers& headers = {});
  /// Any method; a Host header is added unless @p headers has one.
  HttpReply request(const std::string& method, const std::string& target, const Headers& headers, const std::string& body);
  /// Sends @p bytes as they are and reads one response.
  HttpReply raw(const std::string& bytes);
  /// GETs @p target and hands every received chunk (response header included) to @p on_data until it
  /// returns false, the server closes or the timeout passes between two chunks. Returns the HTTP status
  /// of the response (0 when none came).
  int stream(const std::string& target, const Headers& headers, const std::function<bool(std::string_view)>& on_data);

 private:
  int port_;
  std::string host_;
  double timeout_s_;
};

/// A WebSocket client for the page's control socket.
class WsClient {
 public:
  WsClient();
  ~WsClient();
  WsClient(const WsClient&) = delete;
  WsClient& operator=(const WsClient&) = delete;
  /// @throws std::runtime_error when the connection or the handshake fails.
  void connect(int port, const std::string& target, const Headers& headers = {}, double timeout_s = 5.0);
  void send(const nlohmann::json& message);
  /// The next message, or nullopt after @p timeout_s (or a closed socket).
  std::optional<nlohmann::json> receive(double timeout_s);
  /// Drops the TCP connection without a closing handshake (as a crashed page would).
  void drop();
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pivot::gui::client
