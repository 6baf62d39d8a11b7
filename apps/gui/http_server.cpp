// The GUI's HTTP layer on Boost.Beast: Host check, authentication, Origin check, control lease, request
// validation, STOP fast path, MJPEG pumps, control WebSocket, page. See http_server.hpp for the guarantees.
//
// Threads: one network thread runs the io_context (accept, parse, write, STOP, WebSocket messages); a
// worker pool runs every other backend call and posts the response back; one pump thread per stream
// waits for frames and hands each to the viewers. The network thread never blocks.
#include "http_server.hpp"

#include "request_checks.hpp"

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <list>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>

#ifndef PIVOT_WEB_SOURCE_DIR
#define PIVOT_WEB_SOURCE_DIR ""
#endif

namespace pivot::gui {
namespace fs = std::filesystem;
namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

std::string webDirectory() {
  if (const char* env = std::getenv("PIVOT_WEB_DIR"); env && *env) return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share" / "pivot" / "web";
    if (fs::is_regular_file(installed / "index.html", ec)) return installed.string();
  }
  return PIVOT_WEB_SOURCE_DIR;
}

bool isLoopback(const std::string& bind) {
  return bind == "localhost" || bind == "::1" || bind.rfind("127.", 0) == 0;
}

std::string generateToken() {
  std::random_device device;
  std::ostringstream out;
  for (int i = 0; i < 4; ++i) {
    char buffer[9];
    std::snprintf(buffer, sizeof buffer, "%08x", static_cast<unsigned>(device()));
    out << buffer;
  }
  return out.str();
}

namespace {

constexpr const char* kBoundary = "pivotframe";
constexpr std::size_t kHeaderLimit = 8 * 1024;
constexpr std::size_t kBodyLimit = 64 * 1024;
constexpr std::size_t kWsMessageLimit = 4 * 1024;

std::chrono::milliseconds millis(double seconds) {
  return std::chrono::milliseconds(static_cast<long long>(std::llround(seconds * 1e3)));
}

std::optional<std::string> readFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::ostringstream content;
  content << in.rdbuf();
  return content.str();
}

const char* mimeType(const std::string& extension) {
  if (extension == ".html") return "text/html; charset=utf-8";
  if (extension == ".js" || extension == ".mjs") return "text/javascript; charset=utf-8";
  if (extension == ".css") return "text/css; charset=utf-8";
  if (extension == ".svg") return "image/svg+xml";
  if (extension == ".png") return "image/png";
  return nullptr;
}

std::optional<Stream> streamByName(std::string_view name) {
  if (name == "endoscope") return Stream::Endoscope;
  if (name == "overview") return Stream::Overview;
  return std::nullopt;
}

/// A response before serialisation: status, content type, body, extra headers.
struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
};

/// JSON text of @p value; bytes that are not UTF-8 (from a hostile header echoed in an error) are replaced.
std::string dumpJson(const json& value) { return value.dump(-1, ' ', false, json::error_handler_t::replace); }

Response jsonResponse(const Reply& reply) {
  Response r;
  r.status = reply.status;
  r.body = dumpJson(reply.body);
  r.headers.emplace_back("Cache-Control", "no-store");
  return r;
}
Response refusal(int status, const std::string& code, const std::string& error) {
  return jsonResponse(Reply::refused(status, code, error));
}

/// The parts of a request the handlers need, copied out of the parser (the worker pool gets its own).
struct Request {
  std::string method;
  std::string path;
  std::map<std::string, std::string> query;
  std::string host, origin, authorization, content_type, lease;
  std::string body;
  bool upgrade = false;
};

Request describe(const http::request<http::string_body>& message) {
  Request r;
  r.method = std::string(message.method_string());
  const std::string target(message.target());
  const auto question = target.find('?');
  r.path = target.substr(0, question);
  if (question != std::string::npos) r.query = parseQuery(target.substr(question + 1));
  r.host = std::string(message[http::field::host]);
  r.origin = std::string(message[http::field::origin]);
  r.authorization = std::string(message[http::field::authorization]);
  r.content_type = std::string(message[http::field::content_type]);
  r.lease = std::string(message["X-Pivot-Lease"]);
  r.upgrade = websocket::is_upgrade(message);
  return r;
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------
struct GuiServer::Impl {
  class HttpSession;
  class WsSession;

  Impl(Backend& b, ServerOptions o) : backend(b), options(std::move(o)), workers(static_cast<std::size_t>(options.worker_threads)) {}

  Backend& backend;
  ServerOptions options;
  int port = -1;
  std::atomic<bool> stopping{false};
  std::atomic<bool> serving{false};
  std::atomic<int> viewers{0};
  std::atomic<int> connections{0};
  std::atomic<int> pending_jobs{0};
  /// Incremented by every STOP before Backend::stop(): a motion request that waited for a worker and
  /// sees another value than when it was parsed is not applied (STOP wins over what was queued).
  std::atomic<std::uint64_t> stop_epoch{0};

  std::mutex lease_mutex;
  std::string lease_secret;
  Clock::time_point lease_seen{};

  std::mutex address_mutex;
  std::map<std::string, int> per_address;

  std::mutex pump_mutex;
  std::condition_variable pump_wake;
  std::array<std::vector<std::shared_ptr<HttpSession>>, 2> subscribers;  // held here: a stream has no pending read
  std::array<std::shared_ptr<const EncodedFrame>, 2> latest;
  std::vector<std::thread> pumps;

  net::thread_pool workers;
  std::thread network_thread;
  // Declared last: destroyed first, with the sessions its pending handlers hold (which use the above).
  net::io_context ioc{1};
  tcp::acceptor acceptor{ioc};
  std::list<std::weak_ptr<HttpSession>> sessions;  // network thread only; oldest first

  // ---- checks ----
  bool hostAllowed(const std::string& host) const { return gui::hostAllowed(host, options.bind); }
  bool authorised(const Request& r) const {
    if (options.token.empty()) return true;
    if (r.authorization.rfind("Bearer ", 0) == 0 && constantTimeEquals(r.authorization.substr(7), options.token)) return true;
    // <img>, EventSource and WebSocket cannot set headers: GETs also accept ?token=.
    const auto it = r.query.find("token");
    return r.method == "GET" && it != r.query.end() && constantTimeEquals(it->second, options.token);
  }
  static bool sameOrigin(const Request& r) {
    // Browsers send Origin on every cross-origin request, on same-origin POSTs and on WebSockets; scripts
    // (curl, tests) send none. A present Origin must name this server as the browser reached it.
    if (r.origin.empty()) return true;
    return !r.host.empty() && (r.origin == "http://" + r.host || r.origin == "https://" + r.host);
  }

  // ---- the lease: a secret issued at claim ----
  bool leaseExpired(Clock::time_point now) const {
    return lease_secret.empty() || now - lease_seen > std::chrono::duration<double>(options.control_lease_s);
  }
  /// Whether @p presented is the live lease; refreshes it when it is.
  bool holdsLease(const std::string& presented) {
    if (presented.empty()) return false;
    const auto now = Clock::now();
    std::lock_guard lock(lease_mutex);
    if (leaseExpired(now) || !constantTimeEquals(presented, lease_secret)) return false;
    lease_seen = now;
    return true;
  }
  /// The live lease for @p presented (refreshed), a new one when none is held, or empty (held by another).
  std::string claim(const std::string& presented) {
    const auto now = Clock::now();
    std::lock_guard lock(lease_mutex);
    if (!leaseExpired(now)) {
      if (presented.empty() || !constantTimeEquals(presented, lease_secret)) return {};
    } else {
      lease_secret = generateToken();
    }
    lease_seen = now;
    return lease_secret;
  }
  void release(const std::string& presented) {
    std::lock_guard lock(lease_mutex);
    if (!presented.empty() && constantTimeEquals(presented, lease_secret)) lease_secret.clear();
  }
  json controlJson(const std::string& presented) {
    const bool you = holdsLease(presented);
    std::lock_guard lock(lease_mutex);
    return {{"held", !leaseExpired(Clock::now())}, {"you", you}};
  }

  /// STOP: on the calling (network) thread, at once.
  Reply stopNow() {
    ++stop_epoch;
    return backend.stop();
  }
  /// A motion request parsed at @p epoch: applied unless a STOP came in between (then it is refused, and
  /// a STOP that overlapped the call is repeated so that it has the last word).
  template <class Call>
  Reply motion(std::uint64_t epoch, Call call) {
    if (stop_epoch.load() != epoch) return Reply::refused(409, "stopped", "a STOP arrived while this request waited; not applied");
    Reply reply = call();
    if (stop_epoch.load() != epoch) backend.stop();
    return reply;
  }

  // ---- routing (worker threads) ----
  Response handle(const Request& r, std::uint64_t epoch);
  Response handleApiPost(const Request& r, const json& body, std::uint64_t epoch);
  Response serveFile(const fs::path& path) const;
  Response servePage(const Request& r) const;

  // ---- connections (network thread) ----
  void doAccept();
  /// Registers a new connection's address; returns whether it is within the per-address cap.
  bool admit(const std::string& address) {
    std::lock_guard lock(address_mutex);
    return ++per_address[address] <= options.max_connections_per_address;
  }
  void leave(const std::string& address) {
    std::lock_guard lock(address_mutex);
    if (auto it = per_address.find(address); it != per_address.end() && --it->second <= 0) per_address.erase(it);
  }
  void makeRoom();

  // ---- streams ----
  void subscribe(Stream stream, const std::shared_ptr<HttpSession>& session) {
    std::lock_guard lock(pump_mutex);
    subscribers[static_cast<int>(stream)].push_back(session);
    pump_wake.notify_all();
  }
  void pumpLoop(Stream stream);
  std::shared_ptr<const EncodedFrame> latestFrame(Stream stream) {
    std::lock_guard lock(pump_mutex);
    return latest[static_cast<int>(stream)];
  }
};

// ---------------------------------------------------------------------------------------------------------
// One HTTP connection: header with a deadline, STOP inline, the rest on the worker pool, keep-alive;
// or an MJPEG stream; or the hand-over to a WebSocket.
class GuiServer::Impl::HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(Impl& server, tcp::socket socket, std::string address, bool restricted)
      : server_(server), stream_(std::move(socket)), address_(std::move(address)), restricted_(restricted) {
    ++server_.connections;
  }
  ~HttpSession() {
    if (streaming_) --server_.viewers;
    if (counted_) {
      server_.leave(address_);
      --server_.connections;
    }
  }
  void start() { readRequest(server_.options.request_timeout_s); }
  /// Waiting for (the rest of) a request header: what the global cap may drop.
  bool evictable() const { return reading_header_; }
  bool closed() const { return closed_.load(); }
  void close() {
    closed_ = true;
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream_.socket().close(ec);
  }
  void pushFrame(const std::shared_ptr<const EncodedFrame>& frame);
  /// The socket moves to a WebSocket session; this session stops counting the connection.
  tcp::socket releaseSocket() {
    if (counted_) {  // the WebSocket session counts the connection from now on
      server_.leave(address_);
      --server_.connections;
      counted_ = false;
    }
    return stream_.release_socket();
  }
  const std::string& address() const { return address_; }

 private:
  void readRequest(double deadline_s) {
    parser_.emplace();
    parser_->header_limit(kHeaderLimit);
    parser_->body_limit(kBodyLimit);
    reading_header_ = true;
    // One deadline for the whole request: header and body. Bytes do not renew it.
    deadline_ = Clock::now() + millis(restricted_ ? server_.options.restricted_timeout_s : deadline_s);
    stream_.expires_at(deadline_);
    http::async_read_header(stream_, buffer_, *parser_,
                            [self = shared_from_this()](beast::error_code ec, std::size_t) { self->onHeader(ec); });
  }
  void onHeader(beast::error_code ec);
  void onBody(beast::error_code ec);
  void dispatch();
  void send(Response response, bool keep_alive);
  void startStream(Stream stream);
  void readError(beast::error_code ec) {
    reading_header_ = false;
    if (ec == http::error::header_limit) return send(refusal(431, "header_too_large", "request header over 8 KiB"), false);
    if (ec == http::error::body_limit) return send(refusal(413, "body_too_large", "request body over 64 KiB"), false);
    if (ec == beast::error::timeout || ec == http::error::end_of_stream || ec == net::error::eof ||
        ec == net::error::connection_reset || ec == net::error::operation_aborted || ec == net::error::bad_descriptor) {
      return close();
    }
    send(refusal(400, "bad_request", "malformed HTTP request: " + ec.message()), false);
  }

  Impl& server_;
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::string address_;
  bool restricted_;
  bool counted_ = true;
  bool reading_header_ = false;
  bool streaming_ = false;
  bool frame_in_flight_ = false;
  std::atomic<bool> closed_{false};
  Clock::time_point deadline_{};
  Request request_;
  std::uint64_t epoch_ = 0;
  std::shared_ptr<http::response<http::string_body>> response_;
};

// ---------------------------------------------------------------------------------------------------------
// The page's control WebSocket: twists, STOP and the dead-man heartbeat. Its loss (closed, or silent for
// heartbeat_timeout_s) stops motion once it has carried the lease.
class GuiServer::Impl::WsSession : public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(Impl& server, tcp::socket socket, std::string address)
      : server_(server), ws_(std::move(socket)), watchdog_(server.ioc), address_(std::move(address)) {
    ++server_.connections;
    server_.admit(address_);
  }
  ~WsSession() {
    server_.leave(address_);
    --server_.connections;
  }
  void start(http::request<http::string_body> request) {
    beast::get_lowest_layer(ws_).expires_never();
    websocket::stream_base::timeout timeouts{};
    timeouts.handshake_timeout = std::chrono::seconds(5);
    timeouts.idle_timeout = std::chrono::seconds(10);
    timeouts.keep_alive_pings = true;
    ws_.set_option(timeouts);
    ws_.read_message_max(kWsMessageLimit);
    ws_.async_accept(request, [self = shared_from_this()](beast::error_code ec) {
      if (ec) return;
      self->read();
      self->watch();
    });
  }

 private:
  void read() {
    ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return self->lost("connection closed");
      const std::string text = beast::buffers_to_string(self->buffer_.data());
      self->buffer_.consume(self->buffer_.size());
      self->onMessage(text);
      self->read();
    });
  }
  void watch() {
    watchdog_.expires_after(std::chrono::milliseconds(50));
    watchdog_.async_wait([self = shared_from_this()](beast::error_code ec) {
      if (ec || self->closed_) return;
      if (self->controlling_ && Clock::now() - self->last_heard_ > millis(self->server_.options.heartbeat_timeout_s)) {
        self->controlling_ = false;
        self->server_.stopNow();
        self->post({{"type", "stopped"}, {"reason", "heartbeat_lost"}});
      }
      self->watch();
    });
  }
  void lost(const char*) {
    closed_ = true;
    watchdog_.cancel();
    if (controlling_) server_.stopNow();  // the dead man's switch
    controlling_ = false;
  }
  void onMessage(const std::string& text);
  void post(json message) {
    outbox_.push_back(dumpJson(message));
    if (outbox_.size() > 64) outbox_.pop_front();  // a reader that does not read loses old replies
    if (!writing_) writeNext();
  }
  void writeNext() {
    if (outbox_.empty() || closed_) {
      writing_ = false;
      return;
    }
    writing_ = true;
    current_ = std::move(outbox_.front());
    outbox_.pop_front();
    ws_.text(true);
    ws_.async_write(net::buffer(current_), [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) {
        self->writing_ = false;
        return;
      }
      self->writeNext();
    });
  }

  Impl& server_;
  websocket::stream<beast::tcp_stream> ws_;
  net::steady_timer watchdog_;
  beast::flat_buffer buffer_;
  std::string address_;
  std::deque<std::string> outbox_;
  std::string current_;
  bool writing_ = false;
  bool closed_ = false;
  bool controlling_ = false;
  Clock::time_point last_heard_{};
};

void GuiServer::Impl::WsSession::onMessage(const std::string& text) {
  const json message = json::parse(text, nullptr, false);
  if (message.is_discarded() || !message.is_object() || !message.contains("type") || !message["type"].is_string()) {
    // A malformed message on the control socket still counts as the operator's "stop": no. It is refused;
    // motion is unaffected (the dead-man timer keeps running).
    return post({{"type", "error"}, {"code", "bad_message"}, {"error", "expected a JSON object with a string \"type\""}});
  }
  const std::string type = message["type"].get<std::string>();
  if (type == "stop") {
    const Reply reply = server_.stopNow();
    return post({{"type", "stopped"}, {"reason", "operator"}, {"body", reply.body}});
  }
  const std::string lease = message.contains("lease") && message["lease"].is_string() ? message["lease"].get<std::string>() : "";
  const bool holder = server_.holdsLease(lease);
  if (holder) {
    controlling_ = true;
    last_heard_ = Clock::now();
  }
  if (type == "heartbeat") {
    if (!holder) post({{"type", "error"}, {"code", "not_controlling"}, {"error", "heartbeat without the live lease"}});
    return;
  }
  const json id = message.contains("id") ? message["id"] : json();
  if (type == "twist") {
    if (!holder) {
      return post({{"type", "reply"}, {"id", id}, {"status", 409}, {"body", Reply::refused(409, "not_controlling", "another client is controlling; this one is view-only").body}});
    }
    std::array<double, 6> twist{};
    if (const auto error = parseTwist(message, {"type", "twist", "lease", "id"}, twist)) {
      return post({{"type", "reply"}, {"id", id}, {"status", 400}, {"body", error->body}});
    }
    if (server_.pending_jobs.load() >= server_.options.max_pending_jobs) {
      return post({{"type", "reply"}, {"id", id}, {"status", 503}, {"body", Reply::refused(503, "busy", "server busy").body}});
    }
    ++server_.pending_jobs;
    const std::uint64_t epoch = server_.stop_epoch.load();
    net::post(server_.workers, [self = shared_from_this(), twist, epoch, id] {
      const Reply reply = self->server_.motion(epoch, [&] { return self->server_.backend.twist(twist); });
      --self->server_.pending_jobs;
      net::post(self->server_.ioc, [self, reply, id] {
        self->post({{"type", "reply"}, {"id", id}, {"status", reply.status}, {"body", reply.body}});
      });
    });
    return;
  }
  post({{"type", "error"}, {"code", "unknown_type"}, {"error", "message types: stop, heartbeat, twist"}});
}

// ---------------------------------------------------------------------------------------------------------
void GuiServer::Impl::HttpSession::onHeader(beast::error_code ec) {
  if (ec) return readError(ec);
  reading_header_ = false;
  const auto& message = parser_->get();
  request_ = describe(message);
  const bool has_body = !parser_->is_done();

  // Host first: a DNS-rebinding page names another host.
  if (!server_.hostAllowed(request_.host)) {
    return send(refusal(403, "host", "Host '" + request_.host + "' is not this server (use its address or localhost)"), false);
  }
  // STOP: at once, on this thread, whatever the body (not read), content type or connection count.
  if (request_.method == "POST" && request_.path == "/api/stop") {
    if (!server_.authorised(request_)) return send(refusal(401, "unauthorised", "missing or wrong token"), !has_body);
    if (!Impl::sameOrigin(request_)) return send(refusal(403, "origin", "cross-origin control request refused"), !has_body);
    Reply reply = server_.stopNow();
    if (has_body) reply.body["note"] = "the body of a STOP is ignored";
    return send(jsonResponse(reply), !has_body && message.keep_alive() && !restricted_);
  }
  if (restricted_) {
    return send(refusal(503, "too_many_connections", "too many connections from this address (only STOP is served)"), false);
  }
  if (request_.upgrade && request_.path == "/api/ws") {
    if (!server_.authorised(request_)) return send(refusal(401, "unauthorised", "missing or wrong token"), false);
    if (!Impl::sameOrigin(request_)) return send(refusal(403, "origin", "cross-origin WebSocket refused"), false);
    auto ws = std::make_shared<WsSession>(server_, releaseSocket(), address_);
    ws->start(parser_->release());
    return;
  }
  if (has_body) {
    stream_.expires_at(deadline_);  // the same deadline as the header's
    http::async_read(stream_, buffer_, *parser_,
                     [self = shared_from_this()](beast::error_code e, std::size_t) { self->onBody(e); });
    return;
  }
  dispatch();
}

void GuiServer::Impl::HttpSession::onBody(beast::error_code ec) {
  if (ec) return readError(ec);
  request_.body = parser_->get().body();
  dispatch();
}

void GuiServer::Impl::HttpSession::dispatch() {
  const bool keep_alive = parser_->get().keep_alive();
  // MJPEG streams: the pump pushes frames; nothing waits on a worker.
  if (request_.method == "GET" && request_.path.rfind("/api/stream/", 0) == 0) {
    if (!server_.authorised(request_)) return send(refusal(401, "unauthorised", "missing or wrong token"), keep_alive);
    const std::string name = request_.path.substr(12);
    const auto dot = name.rfind(".mjpg");
    const auto stream = dot != std::string::npos && dot + 5 == name.size() ? streamByName(name.substr(0, dot)) : std::nullopt;
    if (!stream) return send(refusal(404, "unknown_stream", "streams: endoscope, overview"), keep_alive);
    return startStream(*stream);
  }
  if (server_.pending_jobs.load() >= server_.options.max_pending_jobs) {
    return send(refusal(503, "busy", "server busy, try again"), false);
  }
  ++server_.pending_jobs;
  epoch_ = server_.stop_epoch.load();
  net::post(server_.workers, [self = shared_from_this(), keep_alive] {
    Response response = self->server_.handle(self->request_, self->epoch_);
    --self->server_.pending_jobs;
    net::post(self->server_.ioc, [self, response = std::move(response), keep_alive]() mutable {
      self->send(std::move(response), keep_alive);
    });
  });
}

void GuiServer::Impl::HttpSession::send(Response response, bool keep_alive) {
  if (server_.stopping) return close();
  auto message = std::make_shared<http::response<http::string_body>>(static_cast<http::status>(response.status), 11);
  message->set(http::field::content_type, response.content_type);
  message->set("X-Content-Type-Options", "nosniff");
  for (const auto& [name, value] : response.headers) message->set(name, value);
  message->body() = std::move(response.body);
  message->keep_alive(keep_alive);
  message->prepare_payload();
  response_ = message;
  stream_.expires_after(millis(server_.options.write_timeout_s));
  http::async_write(stream_, *message, [self = shared_from_this(), keep_alive](beast::error_code ec, std::size_t) {
    self->response_.reset();
    if (ec || !keep_alive) {
      beast::error_code ignored;
      self->stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
      return;
    }
    self->readRequest(self->server_.options.idle_timeout_s);
  });
}

void GuiServer::Impl::HttpSession::startStream(Stream stream) {
  streaming_ = true;
  ++server_.viewers;
  auto header = std::make_shared<std::string>(
      std::string("HTTP/1.1 200 OK\r\nContent-Type: multipart/x-mixed-replace; boundary=") + kBoundary +
      "\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n");
  frame_in_flight_ = true;
  stream_.expires_after(millis(server_.options.write_timeout_s));
  net::async_write(stream_, net::buffer(*header), [self = shared_from_this(), header, stream](beast::error_code ec, std::size_t) {
    self->frame_in_flight_ = false;
    if (ec) return self->close();
    self->server_.subscribe(stream, self);
  });
}

void GuiServer::Impl::HttpSession::pushFrame(const std::shared_ptr<const EncodedFrame>& frame) {
  if (frame_in_flight_ || server_.stopping) return;  // a slow viewer skips frames
  frame_in_flight_ = true;
  auto part = std::make_shared<std::string>(std::string("--") + kBoundary + "\r\nContent-Type: image/jpeg\r\nContent-Length: " +
                                            std::to_string(frame->jpeg.size()) + "\r\nX-Frame-Sequence: " +
                                            std::to_string(frame->sequence) + "\r\n\r\n");
  const std::array<net::const_buffer, 3> buffers{net::buffer(*part), net::buffer(frame->jpeg), net::buffer("\r\n", 2)};
  stream_.expires_after(millis(server_.options.write_timeout_s));
  net::async_write(stream_, buffers, [self = shared_from_this(), part, frame](beast::error_code ec, std::size_t) {
    self->frame_in_flight_ = false;
    if (ec) self->close();
  });
}

// ---------------------------------------------------------------------------------------------------------
void GuiServer::Impl::doAccept() {
  acceptor.async_accept([this](beast::error_code ec, tcp::socket socket) {
    if (stopping) return;
    if (ec) {
      // Out of file descriptors and the like: make room, then accept again shortly.
      makeRoom();
      auto timer = std::make_shared<net::steady_timer>(ioc, std::chrono::milliseconds(20));
      timer->async_wait([this, timer](beast::error_code) { if (!stopping) doAccept(); });
      return;
    }
    beast::error_code address_ec;
    const std::string address = socket.remote_endpoint(address_ec).address().to_string();
    sessions.remove_if([](const std::weak_ptr<HttpSession>& w) { return w.expired(); });
    if (connections.load() >= options.max_connections) makeRoom();
    const bool within_cap = admit(address);
    auto session = std::make_shared<HttpSession>(*this, std::move(socket), address, !within_cap);
    sessions.push_back(session);
    session->start();
    doAccept();
  });
}

void GuiServer::Impl::makeRoom() {
  for (auto it = sessions.begin(); it != sessions.end(); ++it) {
    if (auto session = it->lock(); session && session->evictable()) {
      session->close();  // its pending read ends with an error and the session goes
      sessions.erase(it);
      return;
    }
  }
}

void GuiServer::Impl::pumpLoop(Stream stream) {
  const int index = static_cast<int>(stream);
  std::uint64_t last = 0;
  while (!stopping) {
    const auto frame = backend.nextFrame(stream, last, std::chrono::milliseconds(200));
    if (stopping) break;
    if (!frame) continue;
    last = frame->sequence;
    std::vector<std::weak_ptr<HttpSession>> targets;
    {
      std::lock_guard lock(pump_mutex);
      latest[index] = frame;
      auto& list = subscribers[index];
      list.erase(std::remove_if(list.begin(), list.end(), [](const auto& s) { return s->closed(); }), list.end());
      targets.assign(list.begin(), list.end());
    }
    for (auto& target : targets) {
      net::post(ioc, [target, frame] {
        if (auto session = target.lock()) session->pushFrame(frame);
      });
    }
  }
}

// ---------------------------------------------------------------------------------------------------------
// Routing: worker threads. Order: (Host and STOP were done on the network thread) method → token →
// Origin → body form → lease → handler.
Response GuiServer::Impl::handle(const Request& r, std::uint64_t epoch) {
  const bool api = r.path.rfind("/api/", 0) == 0;
  if (r.method != "GET" && r.method != "POST") return refusal(405, "method", r.method + " is not supported");
  if (!api) {
    if (r.method != "GET") return refusal(404, "not_found", "not found");
    return servePage(r);
  }
  if (!authorised(r)) {
    Response response = refusal(401, "unauthorised", "missing or wrong token");
    response.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"pivot\"");
    return response;
  }
  if (r.method == "GET") {
    if (r.path == "/api/state") {
      json state = backend.state();
      state["control"] = controlJson(r.lease);
      state["viewers"] = viewers.load();
      state["connections"] = connections.load();
      return jsonResponse(Reply::ok(std::move(state)));
    }
    if (!r.lease.empty()) holdsLease(r.lease);  // any read with the lease keeps it
    if (r.path == "/api/graph") return jsonResponse(Reply::ok(backend.graph()));
    if (r.path == "/api/sim") return jsonResponse(Reply::ok(backend.worldInfo()));
    if (r.path.rfind("/api/views/", 0) == 0) {
      const auto id = parseViewId(r.path.substr(11));
      const auto png = id ? backend.viewPng(*id) : std::nullopt;
      if (!png) return refusal(404, "unknown_vertex", "no view with this id");
      return {200, "image/png", *png, {{"Cache-Control", "no-store"}}};
    }
    if (r.path.rfind("/api/frame/", 0) == 0) {
      const std::string name = r.path.substr(11);
      const auto dot = name.rfind(".jpg");
      const auto stream = dot != std::string::npos && dot + 4 == name.size() ? streamByName(name.substr(0, dot)) : std::nullopt;
      if (!stream) return refusal(404, "unknown_stream", "streams: endoscope, overview");
      auto frame = latestFrame(*stream);
      if (!frame) frame = backend.nextFrame(*stream, 0, std::chrono::milliseconds(2000));
      if (!frame) return refusal(503, "no_frame", "no frame yet");
      return {200, "image/jpeg", frame->jpeg, {{"Cache-Control", "no-store"}, {"X-Frame-Sequence", std::to_string(frame->sequence)}}};
    }
    return refusal(404, "unknown_request", "no such API request: GET " + r.path);
  }
  // POST: the Origin, then the body's form.
  if (!sameOrigin(r)) return refusal(403, "origin", "cross-origin control request refused");
  json body = json::object();
  if (!r.body.empty()) {
    if (r.content_type.rfind("application/json", 0) != 0) return refusal(415, "content_type", "the body must be application/json");
    body = json::parse(r.body, nullptr, /*allow_exceptions=*/false);
    if (body.is_discarded()) return refusal(400, "bad_json", "the body is not valid JSON");
    if (!body.is_object()) return refusal(400, "bad_json", "the body must be a JSON object");
  }
  return handleApiPost(r, body, epoch);
}

Response GuiServer::Impl::handleApiPost(const Request& r, const json& body, std::uint64_t epoch) {
  const std::string& p = r.path;
  const bool known = p == "/api/control/claim" || p == "/api/control/release" || p == "/api/twist" || p == "/api/capture" ||
                     p == "/api/execute" || p == "/api/clear_fault" || p == "/api/graph/save" || p == "/api/graph/load" ||
                     p == "/api/sim/instrument" || p == "/api/sim/phantom";
  if (!known) return refusal(404, "unknown_request", "no such API request: POST " + p);
  auto fields = [&](std::initializer_list<const char*> allowed) -> std::optional<Response> {
    if (const auto key = unknownField(body, allowed); !key.empty()) return refusal(400, "unknown_field", "unknown field '" + key + "'");
    return std::nullopt;
  };
  if (p == "/api/control/claim") {
    if (auto bad = fields({})) return *bad;
    const std::string lease = claim(r.lease);
    if (lease.empty()) return refusal(409, "not_controlling", "another client is controlling; this one is view-only");
    return jsonResponse(Reply::ok({{"lease", lease}, {"lease_s", options.control_lease_s}, {"control", {{"held", true}, {"you", true}}}}));
  }
  // Everything else: the lease holder only.
  if (!holdsLease(r.lease)) {
    return refusal(409, "not_controlling",
                   r.lease.empty() ? "claim control first (POST /api/control/claim, then send X-Pivot-Lease)"
                                   : "another client is controlling; this one is view-only");
  }
  if (p == "/api/control/release") {
    release(r.lease);
    return jsonResponse(Reply::ok());
  }
  if (p == "/api/twist") {
    std::array<double, 6> twist{};
    if (const auto error = parseTwist(body, {"twist"}, twist)) return jsonResponse(*error);
    return jsonResponse(motion(epoch, [&] { return backend.twist(twist); }));
  }
  if (p == "/api/execute") {
    if (auto bad = fields({"target"})) return *bad;
    const auto it = body.find("target");
    if (it == body.end() || !it->is_number_integer()) return refusal(400, "bad_target", "target must be an integer vertex id");
    const auto target = integerIn(*it, 0, kMaxVertexId);
    if (!target) return refusal(404, "unknown_vertex", "no view with this id");
    return jsonResponse(motion(epoch, [&] { return backend.execute(static_cast<int>(*target)); }));
  }
  if (p == "/api/sim/instrument") {
    if (auto bad = fields({"index", "action"})) return *bad;
    const auto index = body.find("index");
    const auto action = body.find("action");
    if (index == body.end() || !index->is_number_integer() || action == body.end() || !action->is_string()) {
      return refusal(400, "bad_request", "expected {\"index\": 0|1, \"action\": \"insert\"|\"retract\"|\"move\"|\"hold\"}");
    }
    const auto i = integerIn(*index, 0, kMaxInstrumentIndex);
    if (!i) return refusal(400, "bad_request", "index out of range (0…" + std::to_string(kMaxInstrumentIndex) + ")");
    return jsonResponse(backend.worldControl("instrument:" + std::to_string(*i), action->get<std::string>()));
  }
  if (p == "/api/sim/phantom") {
    if (auto bad = fields({"action"})) return *bad;
    const auto action = body.find("action");
    if (action == body.end() || !action->is_string()) return refusal(400, "bad_request", "expected {\"action\": \"cw\"|\"ccw\"|\"tilt\"|\"reset\"}");
    return jsonResponse(backend.worldControl("phantom", action->get<std::string>()));
  }
  if (auto bad = fields({})) return *bad;
  if (p == "/api/capture") return jsonResponse(backend.capture());
  if (p == "/api/clear_fault") return jsonResponse(backend.clearFault());
  if (p == "/api/graph/save") return jsonResponse(backend.saveGraph());
  return jsonResponse(backend.loadGraph());  // /api/graph/load
}

Response GuiServer::Impl::serveFile(const fs::path& path) const {
  const char* type = mimeType(path.extension().string());
  const auto content = type ? readFile(path) : std::nullopt;
  if (!content) return refusal(404, "not_found", "not found");
  return {200, type, *content,
          {{"Content-Security-Policy",
            "default-src 'self'; img-src 'self' data: blob:; style-src 'self' 'unsafe-inline'; "
            "frame-ancestors 'none'; base-uri 'none'; form-action 'none'"},
           {"Cache-Control", "no-cache"}}};
}

Response GuiServer::Impl::servePage(const Request& r) const {
  // Top-level files of web/, and the npm packages the page uses under /vendor/ (names checked, no paths).
  const fs::path web = options.web_dir;
  if (r.path == "/") return serveFile(web / "index.html");
  const std::string name = r.path.substr(1);
  if (isPlainFileName(name)) return serveFile(web / name);
  const std::string vendor = "/vendor/uplot/";
  if (r.path.rfind(vendor, 0) == 0) {
    const std::string file = r.path.substr(vendor.size());
    if (!isPlainFileName(file)) return refusal(404, "not_found", "not found");
    const std::string ext = fs::path(file).extension().string();
    if (ext != ".js" && ext != ".css") return refusal(404, "not_found", "not found");
    std::error_code ec;
    const fs::path installed = web / "vendor" / "uplot" / file;  // `cmake --install` copies the dist files here
    return serveFile(fs::is_regular_file(installed, ec) ? installed : web / "node_modules" / "uplot" / "dist" / file);
  }
  return refusal(404, "not_found", "not found");
}

// ---------------------------------------------------------------------------------------------------------
GuiServer::GuiServer(Backend& backend, ServerOptions options) {
  if (!isLoopback(options.bind) && options.token.empty()) {
    throw std::invalid_argument("binding " + options.bind + " (not loopback) requires a token");
  }
  if (options.web_dir.empty()) options.web_dir = webDirectory();
  std::error_code ec;
  if (!fs::is_regular_file(fs::path(options.web_dir) / "index.html", ec)) {
    throw std::invalid_argument("no index.html in the web directory '" + options.web_dir + "' (set PIVOT_WEB_DIR or --web)");
  }
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0 && v <= 3600.0; };
  if (!positive(options.control_lease_s) || !positive(options.request_timeout_s) || !positive(options.restricted_timeout_s) ||
      !positive(options.write_timeout_s) || !positive(options.idle_timeout_s) || !positive(options.heartbeat_timeout_s)) {
    throw std::invalid_argument("server timeouts must be finite, positive and at most an hour");
  }
  if (options.max_connections_per_address < 1 || options.max_connections < 1 || options.worker_threads < 1 ||
      options.worker_threads > 64 || options.max_pending_jobs < 1) {
    throw std::invalid_argument("server limits must be positive (worker threads at most 64)");
  }
  if (options.port < 0 || options.port > 65535) throw std::invalid_argument("port must be in 0…65535");
  impl_ = std::make_unique<Impl>(backend, std::move(options));
}

GuiServer::~GuiServer() { stop(); }

void GuiServer::listen() {
  Impl& s = *impl_;
  if (s.acceptor.is_open()) return;
  beast::error_code ec;
  const std::string where = s.options.bind + ":" + std::to_string(s.options.port);
  std::string host = s.options.bind == "localhost" ? "127.0.0.1" : s.options.bind;
  const auto address = net::ip::make_address(host, ec);
  if (ec) throw std::runtime_error("cannot listen on " + where + ": '" + s.options.bind + "' is not an IP address");
  const tcp::endpoint endpoint(address, static_cast<unsigned short>(s.options.port));
  s.acceptor.open(endpoint.protocol(), ec);
  // SO_REUSEADDR (restart while old connections linger in TIME_WAIT) but never SO_REUSEPORT: on Linux a
  // second listener on the same port then fails to bind instead of taking half the requests.
  if (!ec) s.acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) s.acceptor.bind(endpoint, ec);
  if (!ec) s.acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec) {
    beast::error_code ignored;
    s.acceptor.close(ignored);
    throw std::runtime_error("cannot listen on " + where + ": " + ec.message() +
                             (ec == net::error::address_in_use ? " (another pivot gui or program uses this port; pick --port)" : ""));
  }
  s.port = s.acceptor.local_endpoint().port();
}

void GuiServer::start() {
  Impl& s = *impl_;
  if (s.serving) return;
  listen();
  s.serving = true;
  s.doAccept();
  s.network_thread = std::thread([&s] { s.ioc.run(); });
  for (const Stream stream : {Stream::Endoscope, Stream::Overview}) {
    s.pumps.emplace_back([&s, stream] { s.pumpLoop(stream); });
  }
}

void GuiServer::stop() {
  if (!impl_) return;
  Impl& s = *impl_;
  if (s.stopping.exchange(true)) return;
  {
    std::lock_guard lock(s.pump_mutex);
    s.pump_wake.notify_all();
  }
  for (auto& pump : s.pumps) pump.join();
  {
    std::lock_guard lock(s.pump_mutex);
    for (auto& list : s.subscribers) {
      for (auto& session : list) net::post(s.ioc, [session] { session->close(); });
      list.clear();
    }
  }
  s.workers.join();  // jobs finish; what they post back never runs once the context is stopped
  net::post(s.ioc, [&s] {
    beast::error_code ec;
    s.acceptor.close(ec);
    for (auto& w : s.sessions) {
      if (auto session = w.lock()) session->close();
    }
  });
  if (s.network_thread.joinable()) {
    // Let the closes run, then stop the loop (WebSockets and streams may hold pending operations).
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    s.ioc.stop();
    s.network_thread.join();
  }
}

int GuiServer::port() const { return impl_->port; }
const ServerOptions& GuiServer::options() const { return impl_->options; }
int GuiServer::viewers() const { return impl_->viewers.load(); }
int GuiServer::connections() const { return impl_->connections.load(); }

}  // namespace pivot::gui
