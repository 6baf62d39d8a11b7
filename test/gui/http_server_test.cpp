// The GUI's HTTP layer on its own, against a backend that records what reached it (so each refusal can be
// checked to have changed nothing): Host check, token, Origin, the control lease, request validation,
// page and stream serving, the control WebSocket, and the attacks of issue 14 — each test named after the
// failure of the cpp-httplib server it reproduces. The live system behind the same server: api_test.cpp.
#include "http_client.hpp"
#include "http_server.hpp"
#include "load_attacks.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <thread>

namespace pivot::gui {
namespace {

using nlohmann::json;
using client::Headers;
using client::HttpClient;
using client::HttpReply;

class RecordingBackend : public Backend {
 public:
  std::mutex mutex;
  std::vector<std::string> calls;
  std::atomic<std::uint64_t> sequence{0};
  std::atomic<int> stops{0};

  void record(std::string call) {
    std::lock_guard lock(mutex);
    calls.push_back(std::move(call));
  }
  std::vector<std::string> taken() {
    std::lock_guard lock(mutex);
    return std::exchange(calls, {});
  }

  json state() override { return {{"state", "idle"}}; }
  json graph() override { return {{"version", 1}, {"views", json::array()}, {"edges", json::array()}}; }
  std::optional<std::string> viewPng(int id) override {
    if (id != 0) return std::nullopt;
    return std::string("\x89PNG fake", 9);
  }
  std::shared_ptr<const EncodedFrame> nextFrame(Stream, std::uint64_t after, std::chrono::milliseconds) override {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    auto frame = std::make_shared<EncodedFrame>();
    frame->sequence = std::max<std::uint64_t>(after + 1, ++sequence);
    frame->jpeg = std::string(20000, 'J');  // about the size of a real frame
    return frame;
  }
  Reply twist(const std::array<double, 6>& t) override {
    record("twist " + std::to_string(t[2]) + " " + std::to_string(t[3]));
    return Reply::ok();
  }
  Reply capture() override { record("capture"); return Reply::ok({{"vertex", 0}}); }
  Reply execute(int target) override {
    record("execute " + std::to_string(target));
    if (target != 0) return Reply::refused(404, "unknown_vertex", "no view with this id");
    return Reply::ok({{"path", {0}}});
  }
  Reply stop() override {
    ++stops;
    record("stop");
    return Reply::ok();
  }
  Reply clearFault() override { record("clear_fault"); return Reply::ok(); }
  Reply saveGraph() override { record("save"); return Reply::ok(); }
  Reply loadGraph() override { record("load"); return Reply::ok(); }
  json worldInfo() override { return json::object(); }
  Reply worldControl(const std::string& target, const std::string& action) override {
    record((target.rfind("instrument:", 0) == 0 ? "instrument " + target.substr(11) : target) + " " + action);
    return Reply::ok();
  }
};

class HttpServerTest : public ::testing::Test {
 protected:
  void startServer(std::string token = "", double lease_s = 2.0, ServerOptions options = {}) {
    options.port = 0;
    options.token = std::move(token);
    options.control_lease_s = lease_s;
    server = std::make_unique<GuiServer>(backend, options);
    server->start();
    http = std::make_unique<HttpClient>(server->port());
  }
  Headers auth(const std::string& token) { return token.empty() ? Headers{} : Headers{{"Authorization", "Bearer " + token}}; }
  Headers withLease(const std::string& lease, const std::string& token = "") {
    Headers h = auth(token);
    if (!lease.empty()) h.emplace_back("X-Pivot-Lease", lease);
    return h;
  }
  /// Claims control; returns the lease secret.
  std::string claim(const std::string& token = "") {
    const HttpReply r = http->post("/api/control/claim", "{}", "application/json", auth(token));
    EXPECT_EQ(r.status, 200) << r.body;
    return r.json().value("lease", "");
  }
  HttpReply post(const std::string& path, const std::string& body, const Headers& h) { return http->post(path, body, "application/json", h); }
  int stopsSoFar() { return backend.stops.load(); }

  RecordingBackend backend;
  std::unique_ptr<GuiServer> server;
  std::unique_ptr<HttpClient> http;
};

TEST_F(HttpServerTest, RefusesNonLoopbackBindWithoutToken) {
  ServerOptions options;
  options.bind = "0.0.0.0";
  EXPECT_THROW(GuiServer(backend, options), std::invalid_argument);
  options.token = "secret";
  EXPECT_NO_THROW(GuiServer(backend, options));
  options.request_timeout_s = std::nan("");
  EXPECT_THROW(GuiServer(backend, options), std::invalid_argument);
}

TEST_F(HttpServerTest, TokenIsCheckedOnEveryApiRequestButThePageLoads) {
  startServer("s3cret");
  auto page = http->get("/");
  EXPECT_EQ(page.status, 200);
  EXPECT_NE(page.body.find("STOP"), std::string::npos);

  for (const char* path : {"/api/state", "/api/graph", "/api/views/0.png", "/api/frame/endoscope.jpg", "/api/nope"}) {
    EXPECT_EQ(http->get(path).status, 401) << path;
  }
  EXPECT_EQ(http->get("/api/state", auth("wrong")).status, 401);
  EXPECT_EQ(post("/api/stop", "{}", {}).status, 401);
  EXPECT_EQ(post("/api/twist", R"({"twist":[0,0,0.01,0,0,0]})", {}).status, 401);
  EXPECT_TRUE(backend.taken().empty());

  EXPECT_EQ(http->get("/api/state", auth("s3cret")).status, 200);
  EXPECT_EQ(http->get("/api/views/0.png?token=s3cret").status, 200);
  // The query token is for GETs only.
  EXPECT_EQ(post("/api/stop?token=s3cret", "{}", {}).status, 401);
  EXPECT_TRUE(backend.taken().empty());
}

TEST_F(HttpServerTest, MalformedRequestsAre4xxAndReachNothing) {
  startServer();
  const std::string lease = claim();
  struct Case {
    std::string path, body, content_type;
    int status;
  };
  const std::vector<Case> cases = {
      {"/api/twist", "{not json", "application/json", 400},
      {"/api/twist", "[1,2,3]", "application/json", 400},
      {"/api/twist", R"({"twist":[0,0,0]})", "application/json", 400},
      {"/api/twist", R"({"twist":[0,0,"x",0,0,0]})", "application/json", 400},
      {"/api/twist", R"({"twist":[0,0,5.0,0,0,0]})", "application/json", 400},  // beyond ±0.05 m/s
      {"/api/twist", R"({"twist":[0,0,0,0,0,0],"extra":1})", "application/json", 400},
      {"/api/twist", R"({"twist":[0,0,0,0,0,0]})", "text/plain", 415},
      {"/api/execute", R"({})", "application/json", 400},
      {"/api/execute", R"({"target":"0"})", "application/json", 400},
      {"/api/execute", R"({"target":1.5})", "application/json", 400},
      {"/api/execute", R"({"target":-1})", "application/json", 404},
      {"/api/execute", R"({"target":4294967296})", "application/json", 404},
      {"/api/execute", R"({"target":18446744073709551615})", "application/json", 404},
      {"/api/capture", R"({"now":true})", "application/json", 400},
      {"/api/sim/phantom", R"({"action":5})", "application/json", 400},
      {"/api/sim/instrument", R"({"index":"0","action":"insert"})", "application/json", 400},
      {"/api/does-not-exist", R"({})", "application/json", 404},
  };
  for (const Case& c : cases) {
    Headers h = withLease(lease);
    const HttpReply r = http->post(c.path, c.body, c.content_type, h);
    EXPECT_EQ(r.status, c.status) << c.path << " " << c.body;
    EXPECT_TRUE(r.json().contains("error")) << c.path << " " << r.body;
  }
  EXPECT_TRUE(backend.taken().empty());

  EXPECT_EQ(http->get("/api/nope").status, 404);
  EXPECT_EQ(http->get("/api/views/abc.png").status, 404);
  EXPECT_EQ(http->get("/api/views/7.png").status, 404);
  EXPECT_EQ(http->request("DELETE", "/api/graph", {}, "").status, 405);
  EXPECT_EQ(http->get("/../CMakeLists.txt").status, 404);
  EXPECT_EQ(http->get("/node_modules/uplot/package.json").status, 404);
  EXPECT_EQ(http->get("/package.json").status, 404);
  EXPECT_EQ(http->get("/vendor/uplot/uPlot.esm.js").status, 200);
  EXPECT_EQ(http->get("/vendor/uplot/..%2Fpackage.json").status, 404);
  EXPECT_EQ(http->raw("GARBAGE\r\n\r\n").status, 400);
  EXPECT_EQ(http->raw("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX: " + std::string(20000, 'a') + "\r\n\r\n").status, 431);
  EXPECT_EQ(http->post("/api/capture", std::string(100000, ' '), "application/json", withLease(lease)).status, 413);
  EXPECT_TRUE(backend.taken().empty());
}

// Why: "an instrument index of 4294967296 wraps to 0".
TEST_F(HttpServerTest, IntegerFieldsAreRangeCheckedNotWrapped) {
  startServer();
  const std::string lease = claim();
  for (const char* index : {"4294967296", "-1", "16", "18446744073709551615", "9223372036854775807"}) {
    const HttpReply r = post("/api/sim/instrument", std::string(R"({"index":)") + index + R"(,"action":"insert"})", withLease(lease));
    EXPECT_EQ(r.status, 400) << index;
  }
  EXPECT_TRUE(backend.taken().empty());
  EXPECT_EQ(post("/api/sim/instrument", R"({"index":1,"action":"insert"})", withLease(lease)).status, 200);
  EXPECT_EQ(backend.taken(), std::vector<std::string>{"instrument 1 insert"});
}

TEST_F(HttpServerTest, OriginMustBeThisServer) {
  startServer();
  const std::string lease = claim();
  Headers cross = withLease(lease);
  cross.emplace_back("Origin", "http://evil.example");
  EXPECT_EQ(post("/api/capture", "{}", cross).status, 403);
  EXPECT_EQ(post("/api/stop", "{}", cross).status, 403);
  EXPECT_TRUE(backend.taken().empty());

  Headers same = withLease(lease);
  same.emplace_back("Origin", "http://127.0.0.1:" + std::to_string(server->port()));
  EXPECT_EQ(post("/api/capture", "{}", same).status, 200);
  EXPECT_EQ(backend.taken(), std::vector<std::string>{"capture"});
}

// Why: "No Host check: with Host and Origin both set to another name (what a DNS-rebinding page sends),
// twist, save and state are accepted — on the default loopback server without a token."
TEST_F(HttpServerTest, DnsRebindingHostIsRefusedBeforeAnything) {
  startServer();
  const std::string lease = claim();
  Headers rebinding = withLease(lease);
  rebinding.emplace_back("Host", "attacker.example:" + std::to_string(server->port()));
  rebinding.emplace_back("Origin", "http://attacker.example:" + std::to_string(server->port()));
  EXPECT_EQ(post("/api/twist", R"({"twist":[0,0,0.01,0,0,0]})", rebinding).status, 403);
  EXPECT_EQ(post("/api/graph/save", "{}", rebinding).status, 403);
  EXPECT_EQ(http->get("/api/state", rebinding).status, 403);
  EXPECT_EQ(http->get("/", rebinding).status, 403);
  EXPECT_EQ(http->get("/api/state", {{"Host", ""}}).status, 403);
  EXPECT_EQ(http->get("/api/state", {{"Host", "127.0.0.1.attacker.example"}}).status, 403);
  EXPECT_TRUE(backend.taken().empty());
  // The loopback names, with any port, are this server.
  for (const char* host : {"localhost:1234", "127.0.0.1", "[::1]:8080", "LOCALHOST"}) {
    EXPECT_EQ(http->get("/api/state", {{"Host", host}}).status, 200) << host;
  }
}

// Why: "any client that sends the holder's client id gets control": the lease is a secret now.
TEST_F(HttpServerTest, ControlLeaseIsAServerIssuedSecret) {
  startServer("", 0.3);
  const std::string lease = claim();
  EXPECT_EQ(lease.size(), 32u);
  EXPECT_EQ(post("/api/twist", R"({"twist":[0,0,0.01,0.1,0,0]})", withLease(lease)).status, 200);
  EXPECT_EQ(backend.taken().size(), 1u);

  // Another client: no lease, a guessed one, or the old client-id header — all view-only.
  for (const Headers& h : {Headers{}, withLease("page-a"), withLease(std::string(32, '0')), Headers{{"X-Pivot-Client", "page-a"}}}) {
    const HttpReply r = post("/api/twist", R"({"twist":[0,0,-0.01,0,0,0]})", h);
    EXPECT_EQ(r.status, 409);
    EXPECT_EQ(r.json()["code"], "not_controlling");
    EXPECT_EQ(post("/api/control/claim", "{}", h).status, 409);
    EXPECT_EQ(post("/api/execute", R"({"target":0})", h).status, 409);
  }
  EXPECT_TRUE(backend.taken().empty());
  const json view_only = http->get("/api/state").json();
  EXPECT_TRUE(view_only["control"]["held"]);
  EXPECT_FALSE(view_only["control"]["you"]);
  EXPECT_TRUE(http->get("/api/state", withLease(lease)).json()["control"]["you"]);

  // STOP from the view-only client reaches the system.
  EXPECT_EQ(post("/api/stop", "{}", {}).status, 200);
  EXPECT_EQ(backend.taken(), std::vector<std::string>{"stop"});

  // The holder's polling keeps its lease; once it goes silent, the lease lapses and another may claim.
  for (int i = 0; i < 5; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    http->get("/api/state", withLease(lease));
  }
  EXPECT_EQ(post("/api/control/claim", "{}", {}).status, 409);
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  const std::string second = claim();
  EXPECT_NE(second, lease);
  EXPECT_EQ(post("/api/twist", R"({"twist":[0,0,0.01,0,0,0]})", withLease(lease)).status, 409);
  EXPECT_EQ(post("/api/control/release", "{}", withLease(second)).status, 200);
  EXPECT_FALSE(http->get("/api/state").json()["control"]["held"]);
}

// Why: "A STOP with a malformed body, a non-JSON content type, or no Content-Length is answered 400
// (after 5 s) and the servo keeps running."
TEST_F(HttpServerTest, StopWithAnyBodyOrContentTypeStops) {
  startServer();
  const std::string port = std::to_string(server->port());
  const std::vector<std::string> requests = {
      "POST /api/stop HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n",                                              // no Content-Length
      "POST /api/stop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 0\r\n\r\n",                         // empty
      "POST /api/stop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: 9\r\n\r\n{not json",
      "POST /api/stop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: text/plain\r\nContent-Length: 4\r\n\r\nstop",
      "POST /api/stop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: 8\r\n\r\n{\"x\":1}\n",
      // A Content-Length whose body never comes: STOP must not wait for it.
      "POST /api/stop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 1000\r\n\r\n{",
      "POST /api/stop HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n\r\n5\r\nhello",
      "POST /api/stop?x=1 HTTP/1.0\r\nHost: localhost:" + port + "\r\n\r\n",
  };
  for (const std::string& request : requests) {
    const int before = stopsSoFar();
    const auto start = std::chrono::steady_clock::now();
    const HttpReply r = http->raw(request);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_EQ(r.status, 200) << request << " " << r.error;
    EXPECT_EQ(stopsSoFar(), before + 1) << request;
    EXPECT_LT(seconds, 2.0) << "a STOP was held up: " << request;  // the old server answered after 5 s
  }
}

// Why: "A second `pivot gui` on the same port starts without error (SO_REUSEPORT) and takes half the
// requests, STOPs and tokens included."
TEST_F(HttpServerTest, SecondServerOnTheSamePortFails) {
  startServer();
  ServerOptions options;
  options.port = server->port();
  RecordingBackend other_backend;
  GuiServer second(other_backend, options);
  try {
    second.listen();
    FAIL() << "a second server listened on port " << options.port;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(std::to_string(options.port)), std::string::npos) << e.what();
  }
  // Every STOP reaches the first server.
  for (int i = 0; i < 10; ++i) EXPECT_EQ(post("/api/stop", "", {}).status, 200);
  EXPECT_EQ(stopsSoFar(), 10);
  EXPECT_EQ(other_backend.stops.load(), 0);
}

// Why: "the read timeout restarts with every byte": the deadline covers the whole request.
TEST_F(HttpServerTest, RequestDeadlineIsNotRenewedByEachByte) {
  ServerOptions options;
  options.request_timeout_s = 0.5;
  startServer("", 2.0, options);
  client::Attack slow(server->port(), {"slow", 1, 0, 0, 0, 0.1});  // one header line every 0.1 s
  // The old per-byte timeout would never lapse at this rate; the whole-request deadline closes the
  // connection after 0.5 s (the attacker then reconnects), so the count drops to 0 now and then.
  bool opened = false, closed = false;
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < std::chrono::milliseconds(2000) && !closed) {
    const int now = server->connections();
    opened = opened || now == 1;
    closed = opened && now == 0;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  EXPECT_TRUE(opened);
  EXPECT_TRUE(closed) << "the slow connection was never closed";
}

// Why: "100 connections that send one header line every 2 s, or 200 half-open sockets, or 70 MJPEG
// viewers, stall the server: STOP took 6.8 s, 20 s, or never landed". No token is needed for that.
class StopUnderAttackTest : public HttpServerTest, public ::testing::WithParamInterface<int> {};

TEST_P(StopUnderAttackTest, StopLandsAndIsAnswered) {
  startServer();
  const client::AttackMix mix = client::standardMixes(1.0).at(static_cast<std::size_t>(GetParam()));
  client::Attack attack(server->port(), mix);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the attack is in place
  const int before = stopsSoFar();
  // Each STOP gets 1 s (a functional bound: the old server needed 6.8 s, 20 s or never); latency figures
  // come from `pivot gui-load --attacks`.
  const client::StopLatency latency = client::measureStop(server->port(), 10, 0.05, {}, 1.0);
  EXPECT_EQ(latency.failed, 0) << mix.name;
  EXPECT_EQ(stopsSoFar() - before, 10) << mix.name;
  std::printf("[ mix %s ] STOP p50 %.2f ms, max %.2f ms; %d attacker sockets open, %ld polls, %lld viewer bytes\n",
              mix.name.c_str(), latency.p50_ms(), latency.max_ms(), attack.openSockets(), attack.pollsAnswered(),
              attack.viewerBytes());
  // The page still works for the operator's other requests (the mixes do not shut it out), viewers get frames.
  if (mix.viewers > 0) {
    EXPECT_GT(attack.viewerBytes(), 0);
  }
}
INSTANTIATE_TEST_SUITE_P(Mixes, StopUnderAttackTest, ::testing::Values(1, 2, 3, 4, 5),
                         [](const auto& info) { return client::standardMixes(1.0).at(static_cast<std::size_t>(info.param)).name; });

TEST_F(HttpServerTest, OverTheConnectionCapOnlyStopIsServed) {
  ServerOptions options;
  options.max_connections_per_address = 4;
  startServer("", 2.0, options);
  client::Attack attack(server->port(), {"half", 0, 4, 0, 0});
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const HttpReply refused = http->get("/api/state");
  EXPECT_EQ(refused.status, 503);
  EXPECT_EQ(refused.json()["code"], "too_many_connections");
  EXPECT_EQ(post("/api/stop", "", {}).status, 200);
  EXPECT_EQ(stopsSoFar(), 1);
}

TEST_F(HttpServerTest, MjpegStreamSendsSuccessiveFrames) {
  startServer("tok");
  std::string received;
  int frames = 0;
  const int status = http->stream("/api/stream/endoscope.mjpg?token=tok", {}, [&](std::string_view data) {
    received.append(data);
    frames = 0;
    for (auto at = received.find("--pivotframe"); at != std::string::npos; at = received.find("--pivotframe", at + 1)) ++frames;
    return frames < 4;
  });
  EXPECT_EQ(status, 200);
  EXPECT_GE(frames, 4);
  EXPECT_NE(received.find("Content-Type: image/jpeg"), std::string::npos);
  EXPECT_EQ(http->get("/api/stream/endoscope.mjpg").status, 401);
  EXPECT_EQ(http->get("/api/stream/nope.mjpg?token=tok").status, 404);
  const HttpReply frame = http->get("/api/frame/overview.jpg?token=tok");
  EXPECT_EQ(frame.status, 200);
  EXPECT_EQ(frame.header("Content-Type"), "image/jpeg");
}

// The page's control socket: twists with the lease, STOP without, and the dead man's switch.
TEST_F(HttpServerTest, WebSocketCarriesTwistStopAndHeartbeat) {
  startServer("", 5.0);
  const std::string lease = claim();
  client::WsClient ws;
  ws.connect(server->port(), "/api/ws");
  ws.send({{"type", "twist"}, {"id", 1}, {"lease", lease}, {"twist", {0, 0, 0.01, 0, 0, 0}}});
  auto reply = ws.receive(2.0);
  ASSERT_TRUE(reply);
  EXPECT_EQ((*reply)["status"], 200) << reply->dump();
  EXPECT_EQ((*reply)["id"], 1);
  ws.send({{"type", "twist"}, {"id", 2}, {"lease", "guess"}, {"twist", {0, 0, 0.01, 0, 0, 0}}});
  reply = ws.receive(2.0);
  ASSERT_TRUE(reply);
  EXPECT_EQ((*reply)["status"], 409);
  ws.send({{"type", "twist"}, {"id", 3}, {"lease", lease}, {"twist", {0, 0, 9, 0, 0, 0}}});
  EXPECT_EQ((*ws.receive(2.0))["status"], 400);
  ws.send("not an object");
  EXPECT_EQ((*ws.receive(2.0))["code"], "bad_message");
  EXPECT_EQ(backend.taken(), std::vector<std::string>{"twist 0.010000 0.000000"});

  ws.send({{"type", "stop"}});
  reply = ws.receive(2.0);
  ASSERT_TRUE(reply);
  EXPECT_EQ((*reply)["type"], "stopped");
  EXPECT_EQ(backend.taken(), std::vector<std::string>{"stop"});

  // Heartbeats keep it quiet; their loss is a STOP.
  for (int i = 0; i < 10; ++i) {
    ws.send({{"type", "heartbeat"}, {"lease", lease}});
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_TRUE(backend.taken().empty());
  std::this_thread::sleep_for(std::chrono::milliseconds(1300));  // heartbeat_timeout_s = 1 s
  EXPECT_EQ(backend.taken(), std::vector<std::string>{"stop"});
  reply = ws.receive(1.0);
  ASSERT_TRUE(reply);
  EXPECT_EQ((*reply)["reason"], "heartbeat_lost");
}

TEST_F(HttpServerTest, LosingTheControllingWebSocketStops) {
  startServer("", 5.0);
  const std::string lease = claim();
  client::WsClient ws;
  ws.connect(server->port(), "/api/ws");
  ws.send({{"type", "heartbeat"}, {"lease", lease}});
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ws.drop();  // the page crashed or the network went
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(backend.taken(), std::vector<std::string>{"stop"});

  // A view-only socket (never carried the lease) going away changes nothing.
  client::WsClient viewer;
  viewer.connect(server->port(), "/api/ws");
  viewer.drop();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_TRUE(backend.taken().empty());
  // Closed sockets are no longer counted (the per-address cap would otherwise fill up).
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(server->connections(), 0);
  // Cross-origin sockets are refused.
  client::WsClient cross;
  EXPECT_THROW(cross.connect(server->port(), "/api/ws", {{"Origin", "http://evil.example"}}), std::runtime_error);
}

}  // namespace
}  // namespace pivot::gui
