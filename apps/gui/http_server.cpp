// The GUI's HTTP layer: authentication, Origin check, control lease, request validation, streams, page.
#include "http_server.hpp"

#include <httplib.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

#ifndef PIVOT_WEB_SOURCE_DIR
#define PIVOT_WEB_SOURCE_DIR ""
#endif

namespace pivot::gui {
namespace fs = std::filesystem;
using nlohmann::json;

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
constexpr double kMaxLinear = 0.05;   // m/s: a twist beyond this is a malformed request, not a fast one
constexpr double kMaxAngular = 0.5;   // rad/s

bool constantTimeEquals(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

void sendJson(httplib::Response& response, int status, const json& body) {
  response.status = status;
  response.set_header("Cache-Control", "no-store");
  response.set_content(body.dump(), "application/json");
}

void refuse(httplib::Response& response, int status, const std::string& code, const std::string& error) {
  sendJson(response, status, {{"code", code}, {"error", error}});
}

bool validClientId(const std::string& id) {
  return !id.empty() && id.size() <= 64 &&
         std::all_of(id.begin(), id.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_'; });
}

/// A field list check: every key of @p body must be in @p allowed.
std::string unknownField(const json& body, std::initializer_list<const char*> allowed) {
  for (const auto& [key, value] : body.items()) {
    if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return key == a; })) return key;
  }
  return {};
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

std::optional<Stream> streamByName(const std::string& name) {
  if (name == "endoscope") return Stream::Endoscope;
  if (name == "overview") return Stream::Overview;
  return std::nullopt;
}

}  // namespace

GuiServer::GuiServer(Backend& backend, ServerOptions options) : backend_(backend), options_(std::move(options)) {
  if (!isLoopback(options_.bind) && options_.token.empty()) {
    throw std::invalid_argument("binding " + options_.bind + " (not loopback) requires a token");
  }
  if (options_.web_dir.empty()) options_.web_dir = webDirectory();
  std::error_code ec;
  if (!fs::is_regular_file(fs::path(options_.web_dir) / "index.html", ec)) {
    throw std::invalid_argument("no index.html in the web directory '" + options_.web_dir +
                                "' (set PIVOT_WEB_DIR or --web)");
  }
  server_ = std::make_unique<httplib::Server>();
  const int threads = options_.worker_threads;
  server_->new_task_queue = [threads] { return new httplib::ThreadPool(static_cast<std::size_t>(threads)); };
  server_->set_payload_max_length(64 * 1024);
  server_->set_read_timeout(5, 0);
  server_->set_write_timeout(2, 0);
  routes();
}

GuiServer::~GuiServer() { stop(); }

void GuiServer::start() {
  if (thread_.joinable()) return;
  port_ = options_.port == 0 ? server_->bind_to_any_port(options_.bind)
                             : (server_->bind_to_port(options_.bind, options_.port) ? options_.port : -1);
  if (port_ <= 0) {
    throw std::runtime_error("cannot listen on " + options_.bind + ":" + std::to_string(options_.port));
  }
  thread_ = std::thread([this] { server_->listen_after_bind(); });
  while (!server_->is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void GuiServer::stop() {
  stopping_ = true;
  if (server_) server_->stop();
  if (thread_.joinable()) thread_.join();
}

bool GuiServer::authorised(const httplib::Request& request) const {
  if (options_.token.empty()) return true;
  const std::string authorization = request.get_header_value("Authorization");
  if (authorization.rfind("Bearer ", 0) == 0 && constantTimeEquals(authorization.substr(7), options_.token)) return true;
  // <img> and EventSource cannot set headers: images and streams also accept ?token=.
  return request.method == "GET" && request.has_param("token") &&
         constantTimeEquals(request.get_param_value("token"), options_.token);
}

bool GuiServer::sameOrigin(const httplib::Request& request) const {
  // Browsers send Origin on every cross-origin request and on same-origin POSTs; scripts (curl, tests)
  // send none. A present Origin must name this server as the browser reached it (the Host header).
  if (!request.has_header("Origin")) return true;
  const std::string origin = request.get_header_value("Origin");
  const std::string host = request.get_header_value("Host");
  return !host.empty() && (origin == "http://" + host || origin == "https://" + host);
}

bool GuiServer::holdsControl(const std::string& client, bool claim) {
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard lock(lease_mutex_);
  const bool expired =
      lease_holder_.empty() ||
      now - lease_seen_ > std::chrono::duration<double>(options_.control_lease_s);
  if (!client.empty() && client == lease_holder_ && !expired) {
    lease_seen_ = now;
    return true;
  }
  if (claim && expired && !client.empty()) {
    lease_holder_ = client;
    lease_seen_ = now;
    return true;
  }
  return false;
}

json GuiServer::controlJson(const std::string& client) {
  const bool you = holdsControl(client, false);
  std::lock_guard lock(lease_mutex_);
  const bool held = !lease_holder_.empty() && std::chrono::steady_clock::now() - lease_seen_ <=
                                                  std::chrono::duration<double>(options_.control_lease_s);
  return {{"held", held}, {"you", you}};
}

void GuiServer::routes() {
  httplib::Server& s = *server_;

  // What a request must pass before its handler runs.
  enum class Kind { Read, Stop, Control };
  using Handler = std::function<Reply(const httplib::Request&, const json& body, const std::string& client)>;
  auto api = [this](Kind kind, Handler handler) {
    return [this, kind, handler](const httplib::Request& request, httplib::Response& response) {
      response.set_header("X-Content-Type-Options", "nosniff");
      if (!authorised(request)) {
        response.set_header("WWW-Authenticate", "Bearer realm=\"pivot\"");
        return refuse(response, 401, "unauthorised", "missing or wrong token");
      }
      const std::string client = request.get_header_value("X-Pivot-Client");
      json body = json::object();
      if (kind != Kind::Read) {
        if (!sameOrigin(request)) return refuse(response, 403, "origin", "cross-origin control request refused");
        if (!request.body.empty()) {
          const std::string type = request.get_header_value("Content-Type");
          if (type.rfind("application/json", 0) != 0) {
            return refuse(response, 415, "content_type", "the body must be application/json");
          }
          body = json::parse(request.body, nullptr, /*allow_exceptions=*/false);
          if (body.is_discarded()) return refuse(response, 400, "bad_json", "the body is not valid JSON");
          if (!body.is_object()) return refuse(response, 400, "bad_json", "the body must be a JSON object");
        }
      }
      if (kind == Kind::Control) {
        if (!validClientId(client)) {
          return refuse(response, 400, "client_id", "control requests need an X-Pivot-Client header ([A-Za-z0-9_-]{1,64})");
        }
        if (!holdsControl(client, true)) {
          return refuse(response, 409, "not_controlling", "another client is controlling; this one is view-only");
        }
      } else if (!client.empty()) {
        holdsControl(client, false);  // keeps the holder's lease alive
      }
      const Reply reply = handler(request, body, client);
      sendJson(response, reply.status, reply.body);
    };
  };

  // ---- reads ----
  s.Get("/api/state", api(Kind::Read, [this](const auto&, const json&, const std::string& client) {
          json state = backend_.state();
          state["control"] = controlJson(client);
          state["viewers"] = viewers_.load();
          return Reply::ok(std::move(state));
        }));
  s.Get("/api/graph", api(Kind::Read, [this](const auto&, const json&, const std::string&) {
          return Reply::ok(backend_.graph());
        }));
  s.Get("/api/sim", api(Kind::Read, [this](const auto&, const json&, const std::string&) {
          return Reply::ok(backend_.simInfo());
        }));
  s.Get(R"(/api/views/(\d{1,6})\.png)", [this](const httplib::Request& request, httplib::Response& response) {
    if (!authorised(request)) return refuse(response, 401, "unauthorised", "missing or wrong token");
    const auto png = backend_.viewPng(std::stoi(request.matches[1].str()));
    if (!png) return refuse(response, 404, "unknown_vertex", "no view with this id");
    response.set_header("Cache-Control", "no-store");
    response.set_content(*png, "image/png");
  });
  s.Get(R"(/api/frame/(\w+)\.jpg)", [this](const httplib::Request& request, httplib::Response& response) {
    if (!authorised(request)) return refuse(response, 401, "unauthorised", "missing or wrong token");
    const auto stream = streamByName(request.matches[1].str());
    if (!stream) return refuse(response, 404, "unknown_stream", "streams: endoscope, overview");
    const auto frame = backend_.nextFrame(*stream, 0, std::chrono::milliseconds(2000));
    if (!frame) return refuse(response, 503, "no_frame", "no frame yet");
    response.set_header("Cache-Control", "no-store");
    response.set_header("X-Frame-Sequence", std::to_string(frame->sequence));
    response.set_content(frame->jpeg, "image/jpeg");
  });
  s.Get(R"(/api/stream/(\w+)\.mjpg)", [this](const httplib::Request& request, httplib::Response& response) {
    if (!authorised(request)) return refuse(response, 401, "unauthorised", "missing or wrong token");
    const auto stream = streamByName(request.matches[1].str());
    if (!stream) return refuse(response, 404, "unknown_stream", "streams: endoscope, overview");
    response.set_header("Cache-Control", "no-store");
    ++viewers_;
    auto last_sequence = std::make_shared<std::uint64_t>(0);
    response.set_chunked_content_provider(
        std::string("multipart/x-mixed-replace; boundary=") + kBoundary,
        [this, stream = *stream, last_sequence](std::size_t, httplib::DataSink& sink) {
          if (stopping_ || !sink.is_writable()) return false;
          const auto frame = backend_.nextFrame(stream, *last_sequence, std::chrono::milliseconds(500));
          if (stopping_) return false;
          if (!frame) return sink.is_writable();
          *last_sequence = frame->sequence;
          const std::string header = std::string("--") + kBoundary + "\r\nContent-Type: image/jpeg\r\nContent-Length: " +
                                     std::to_string(frame->jpeg.size()) + "\r\nX-Frame-Sequence: " +
                                     std::to_string(frame->sequence) + "\r\n\r\n";
          return sink.write(header.data(), header.size()) && sink.write(frame->jpeg.data(), frame->jpeg.size()) &&
                 sink.write("\r\n", 2);
        },
        [this](bool) { --viewers_; });
  });

  // ---- STOP: any authenticated client, view-only included; no body fields ----
  s.Post("/api/stop", api(Kind::Stop, [this](const auto&, const json& body, const std::string&) {
           if (const auto key = unknownField(body, {}); !key.empty()) {
             // STOP still stops: a malformed STOP is reported, never ignored.
             backend_.stop();
             return Reply::refused(400, "unknown_field", "unknown field '" + key + "' (motion stopped anyway)");
           }
           return backend_.stop();
         }));

  // ---- the control lease ----
  s.Post("/api/control/claim", api(Kind::Control, [this](const auto&, const json& body, const std::string& client) {
           if (const auto key = unknownField(body, {}); !key.empty()) {
             return Reply::refused(400, "unknown_field", "unknown field '" + key + "'");
           }
           return Reply::ok({{"control", controlJson(client)}});
         }));
  s.Post("/api/control/release", api(Kind::Control, [this](const auto&, const json&, const std::string&) {
           std::lock_guard lock(lease_mutex_);
           lease_holder_.clear();
           return Reply::ok();
         }));

  // ---- control requests: the lease holder only ----
  s.Post("/api/twist", api(Kind::Control, [this](const auto&, const json& body, const std::string&) {
           if (const auto key = unknownField(body, {"twist"}); !key.empty()) {
             return Reply::refused(400, "unknown_field", "unknown field '" + key + "'");
           }
           const auto it = body.find("twist");
           if (it == body.end() || !it->is_array() || it->size() != 6) {
             return Reply::refused(400, "bad_twist", "twist must be [v_x, v_y, v_z, w_x, w_y, w_z] (m/s, rad/s)");
           }
           std::array<double, 6> twist{};
           for (std::size_t i = 0; i < 6; ++i) {
             const json& x = (*it)[i];
             const double limit = i < 3 ? kMaxLinear : kMaxAngular;
             if (!x.is_number() || !std::isfinite(x.get<double>()) || std::abs(x.get<double>()) > limit) {
               return Reply::refused(400, "bad_twist",
                                     "twist components must be finite numbers within ±" +
                                         std::to_string(limit) + (i < 3 ? " m/s" : " rad/s"));
             }
             twist[i] = x.get<double>();
           }
           return backend_.twist(twist);
         }));
  s.Post("/api/capture", api(Kind::Control, [this](const auto&, const json& body, const std::string&) {
           if (const auto key = unknownField(body, {}); !key.empty()) {
             return Reply::refused(400, "unknown_field", "unknown field '" + key + "'");
           }
           return backend_.capture();
         }));
  s.Post("/api/execute", api(Kind::Control, [this](const auto&, const json& body, const std::string&) {
           if (const auto key = unknownField(body, {"target"}); !key.empty()) {
             return Reply::refused(400, "unknown_field", "unknown field '" + key + "'");
           }
           const auto it = body.find("target");
           if (it == body.end() || !it->is_number_integer()) {
             return Reply::refused(400, "bad_target", "target must be an integer vertex id");
           }
           const auto target = it->get<long long>();
           if (target < 0 || target > 1'000'000) return Reply::refused(404, "unknown_vertex", "no view with this id");
           return backend_.execute(static_cast<int>(target));
         }));
  s.Post("/api/clear_fault", api(Kind::Control, [this](const auto&, const json& body, const std::string&) {
           if (const auto key = unknownField(body, {}); !key.empty()) {
             return Reply::refused(400, "unknown_field", "unknown field '" + key + "'");
           }
           return backend_.clearFault();
         }));
  s.Post("/api/graph/save", api(Kind::Control, [this](const auto&, const json& body, const std::string&) {
           if (const auto key = unknownField(body, {}); !key.empty()) {
             return Reply::refused(400, "unknown_field", "unknown field '" + key + "'");
           }
           return backend_.saveGraph();
         }));
  s.Post("/api/graph/load", api(Kind::Control, [this](const auto&, const json& body, const std::string&) {
           if (const auto key = unknownField(body, {}); !key.empty()) {
             return Reply::refused(400, "unknown_field", "unknown field '" + key + "'");
           }
           return backend_.loadGraph();
         }));
  s.Post("/api/sim/instrument", api(Kind::Control, [this](const auto&, const json& body, const std::string&) {
           if (const auto key = unknownField(body, {"index", "action"}); !key.empty()) {
             return Reply::refused(400, "unknown_field", "unknown field '" + key + "'");
           }
           const auto index = body.find("index");
           const auto action = body.find("action");
           if (index == body.end() || !index->is_number_integer() || action == body.end() || !action->is_string()) {
             return Reply::refused(400, "bad_request", "expected {\"index\": 0|1, \"action\": \"insert\"|\"retract\"|\"move\"|\"hold\"}");
           }
           return backend_.simInstrument(index->get<int>(), action->get<std::string>());
         }));
  s.Post("/api/sim/phantom", api(Kind::Control, [this](const auto&, const json& body, const std::string&) {
           if (const auto key = unknownField(body, {"action"}); !key.empty()) {
             return Reply::refused(400, "unknown_field", "unknown field '" + key + "'");
           }
           const auto action = body.find("action");
           if (action == body.end() || !action->is_string()) {
             return Reply::refused(400, "bad_request", "expected {\"action\": \"cw\"|\"ccw\"|\"tilt\"|\"reset\"}");
           }
           return backend_.simPhantom(action->get<std::string>());
         }));

  // ---- anything else under /api: 404 (after authentication, so probing needs the token too) ----
  auto unknown = [this](const httplib::Request& request, httplib::Response& response) {
    if (!authorised(request)) return refuse(response, 401, "unauthorised", "missing or wrong token");
    refuse(response, 404, "unknown_request", "no such API request: " + request.method + " " + request.path);
  };
  s.Get("/api/.*", unknown);
  s.Post(".*", unknown);
  auto not_allowed = [](const httplib::Request& request, httplib::Response& response) {
    refuse(response, 405, "method", request.method + " is not supported");
  };
  s.Put(".*", not_allowed);
  s.Patch(".*", not_allowed);
  s.Delete(".*", not_allowed);
  s.Options(".*", not_allowed);  // no CORS: the page and the API share one origin

  // ---- the page: top-level files of web/, and the npm packages it uses under /vendor/ ----
  const fs::path web = options_.web_dir;
  auto serve_file = [](httplib::Response& response, const fs::path& path) {
    const char* type = mimeType(path.extension().string());
    const auto content = type ? readFile(path) : std::nullopt;
    if (!content) return refuse(response, 404, "not_found", "not found");
    response.set_header("X-Content-Type-Options", "nosniff");
    response.set_header("Content-Security-Policy",
                        "default-src 'self'; img-src 'self' data: blob:; style-src 'self' 'unsafe-inline'; "
                        "frame-ancestors 'none'; base-uri 'none'; form-action 'none'");
    response.set_header("Cache-Control", "no-cache");
    response.set_content(*content, type);
  };
  s.Get("/", [web, serve_file](const httplib::Request&, httplib::Response& response) {
    serve_file(response, web / "index.html");
  });
  s.Get(R"(/([A-Za-z0-9_-]+\.(html|js|css|svg|png)))", [web, serve_file](const httplib::Request& request, httplib::Response& response) {
    serve_file(response, web / request.matches[1].str());
  });
  s.Get(R"(/vendor/(uplot)/([A-Za-z0-9_.-]+\.(js|css)))", [web, serve_file](const httplib::Request& request, httplib::Response& response) {
    const std::string package = request.matches[1].str();
    const std::string file = request.matches[2].str();
    std::error_code ec;
    const fs::path installed = web / "vendor" / package / file;  // `cmake --install` copies the dist files here
    serve_file(response, fs::is_regular_file(installed, ec) ? installed : web / "node_modules" / package / "dist" / file);
  });
  s.Get(".*", [](const httplib::Request&, httplib::Response& response) {
    refuse(response, 404, "not_found", "not found");
  });
}

}  // namespace pivot::gui
