// The GUI's HTTP layer on its own: authentication, Origin check, control lease, request validation,
// page and stream serving. The backend here records what reached it, so each refusal can be checked to
// have changed nothing; the live system behind the same server is tested in api_test.cpp.
#include "http_server.hpp"

#include <gtest/gtest.h>
#include <httplib.h>

#include <atomic>
#include <mutex>
#include <thread>

namespace pivot::gui {
namespace {

using nlohmann::json;

class RecordingBackend : public Backend {
 public:
  std::mutex mutex;
  std::vector<std::string> calls;
  std::atomic<std::uint64_t> sequence{0};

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
    frame->jpeg = "JPEG" + std::to_string(frame->sequence);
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
  Reply stop() override { record("stop"); return Reply::ok(); }
  Reply clearFault() override { record("clear_fault"); return Reply::ok(); }
  Reply saveGraph() override { record("save"); return Reply::ok(); }
  Reply loadGraph() override { record("load"); return Reply::ok(); }
  json simInfo() override { return json::object(); }
  Reply simInstrument(int index, const std::string& action) override {
    record("instrument " + std::to_string(index) + " " + action);
    return Reply::ok();
  }
  Reply simPhantom(const std::string& action) override { record("phantom " + action); return Reply::ok(); }
};

class HttpServerTest : public ::testing::Test {
 protected:
  void startServer(std::string token = "", double lease_s = 2.0) {
    ServerOptions options;
    options.port = 0;
    options.token = std::move(token);
    options.control_lease_s = lease_s;
    options.worker_threads = 16;
    server = std::make_unique<GuiServer>(backend, options);
    server->start();
    client = std::make_unique<httplib::Client>("127.0.0.1", server->port());
    client->set_read_timeout(5, 0);
  }
  httplib::Headers headers(const std::string& client_id = "page-a", const std::string& token = "") {
    httplib::Headers h{{"X-Pivot-Client", client_id}};
    if (!token.empty()) h.emplace("Authorization", "Bearer " + token);
    return h;
  }
  httplib::Result post(const std::string& path, const std::string& body, const httplib::Headers& h) {
    return client->Post(path.c_str(), h, body, "application/json");
  }

  RecordingBackend backend;
  std::unique_ptr<GuiServer> server;
  std::unique_ptr<httplib::Client> client;
};

TEST_F(HttpServerTest, RefusesNonLoopbackBindWithoutToken) {
  ServerOptions options;
  options.bind = "0.0.0.0";
  EXPECT_THROW(GuiServer(backend, options), std::invalid_argument);
  options.token = "secret";
  EXPECT_NO_THROW(GuiServer(backend, options));
}

TEST_F(HttpServerTest, TokenIsCheckedOnEveryApiRequestButThePageLoads) {
  startServer("s3cret");
  auto page = client->Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("STOP"), std::string::npos);

  for (const char* path : {"/api/state", "/api/graph", "/api/views/0.png", "/api/frame/endoscope.jpg", "/api/nope"}) {
    auto r = client->Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 401) << path;
  }
  auto wrong = client->Get("/api/state", headers("page-a", "wrong"));
  EXPECT_EQ(wrong->status, 401);
  auto stop = post("/api/stop", "{}", headers("page-a"));
  EXPECT_EQ(stop->status, 401);
  auto twist = post("/api/twist", R"({"twist":[0,0,0.01,0,0,0]})", headers("page-a"));
  EXPECT_EQ(twist->status, 401);
  EXPECT_TRUE(backend.taken().empty());

  auto ok = client->Get("/api/state", headers("page-a", "s3cret"));
  EXPECT_EQ(ok->status, 200);
  auto image = client->Get("/api/views/0.png?token=s3cret");
  EXPECT_EQ(image->status, 200);
  // The query token is for <img> GETs only.
  auto query_post = client->Post("/api/stop?token=s3cret", headers("page-a"), "{}", "application/json");
  EXPECT_EQ(query_post->status, 401);
  EXPECT_TRUE(backend.taken().empty());
}

TEST_F(HttpServerTest, MalformedRequestsAre4xxAndReachNothing) {
  startServer();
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
      {"/api/capture", R"({"now":true})", "application/json", 400},
      {"/api/sim/phantom", R"({"action":5})", "application/json", 400},
      {"/api/sim/instrument", R"({"index":"0","action":"insert"})", "application/json", 400},
      {"/api/does-not-exist", R"({})", "application/json", 404},
  };
  for (const Case& c : cases) {
    auto r = client->Post(c.path.c_str(), headers(), c.body, c.content_type.c_str());
    ASSERT_TRUE(r) << c.path;
    EXPECT_EQ(r->status, c.status) << c.path << " " << c.body;
    const json body = json::parse(r->body, nullptr, false);
    EXPECT_TRUE(body.contains("error")) << c.path << " " << r->body;
  }
  EXPECT_TRUE(backend.taken().empty());

  EXPECT_EQ(client->Get("/api/nope")->status, 404);
  EXPECT_EQ(client->Get("/api/views/abc.png")->status, 404);
  EXPECT_EQ(client->Get("/api/views/7.png")->status, 404);
  EXPECT_EQ(client->Delete("/api/graph")->status, 405);
  EXPECT_EQ(client->Get("/../CMakeLists.txt")->status, 404);
  EXPECT_EQ(client->Get("/node_modules/uplot/package.json")->status, 404);
  EXPECT_EQ(client->Get("/package.json")->status, 404);
  EXPECT_EQ(client->Get("/vendor/uplot/uPlot.esm.js")->status, 200);
  EXPECT_TRUE(backend.taken().empty());

  // A control request without a client id cannot hold the lease.
  auto anonymous = client->Post("/api/capture", "{}", "application/json");
  EXPECT_EQ(anonymous->status, 400);
  EXPECT_TRUE(backend.taken().empty());
}

TEST_F(HttpServerTest, OriginMustBeThisServer) {
  startServer();
  httplib::Headers cross = headers();
  cross.emplace("Origin", "http://evil.example");
  EXPECT_EQ(post("/api/capture", "{}", cross)->status, 403);
  EXPECT_EQ(post("/api/stop", "{}", cross)->status, 403);
  EXPECT_TRUE(backend.taken().empty());

  httplib::Headers same = headers();
  same.emplace("Origin", "http://127.0.0.1:" + std::to_string(server->port()));
  EXPECT_EQ(post("/api/capture", "{}", same)->status, 200);
  EXPECT_EQ(backend.taken(), std::vector<std::string>{"capture"});
}

TEST_F(HttpServerTest, OneControllingClientOthersViewOnlyButStopAlwaysWorks) {
  startServer("", 0.3);
  EXPECT_EQ(post("/api/control/claim", "{}", headers("page-a"))->status, 200);
  EXPECT_EQ(post("/api/twist", R"({"twist":[0,0,0.01,0.1,0,0]})", headers("page-a"))->status, 200);
  EXPECT_EQ(backend.taken().size(), 1u);

  auto second = post("/api/twist", R"({"twist":[0,0,-0.01,0,0,0]})", headers("page-b"));
  EXPECT_EQ(second->status, 409);
  EXPECT_EQ(json::parse(second->body)["code"], "not_controlling");
  EXPECT_EQ(post("/api/control/claim", "{}", headers("page-b"))->status, 409);
  EXPECT_EQ(post("/api/execute", R"({"target":0})", headers("page-b"))->status, 409);
  EXPECT_TRUE(backend.taken().empty());

  auto state_b = json::parse(client->Get("/api/state", headers("page-b"))->body);
  EXPECT_TRUE(state_b["control"]["held"]);
  EXPECT_FALSE(state_b["control"]["you"]);

  // STOP from the view-only client reaches the system.
  EXPECT_EQ(post("/api/stop", "{}", headers("page-b"))->status, 200);
  EXPECT_EQ(backend.taken(), std::vector<std::string>{"stop"});

  // The holder's polling keeps its lease; once it goes silent, the lease lapses and b may take over.
  for (int i = 0; i < 5; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    client->Get("/api/state", headers("page-a"));
  }
  EXPECT_EQ(post("/api/control/claim", "{}", headers("page-b"))->status, 409);
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  EXPECT_EQ(post("/api/control/claim", "{}", headers("page-b"))->status, 200);
  EXPECT_EQ(post("/api/twist", R"({"twist":[0,0,0.01,0,0,0]})", headers("page-a"))->status, 409);
}

TEST_F(HttpServerTest, MjpegStreamSendsSuccessiveFrames) {
  startServer("tok");
  std::string received;
  int frames = 0;
  auto r = client->Get("/api/stream/endoscope.mjpg?token=tok", [&](const char* data, std::size_t length) {
    received.append(data, length);
    frames = 0;
    for (std::size_t at = received.find("--pivotframe"); at != std::string::npos; at = received.find("--pivotframe", at + 1)) ++frames;
    return frames < 4;
  });
  EXPECT_GE(frames, 4);
  EXPECT_NE(received.find("Content-Type: image/jpeg"), std::string::npos);
  EXPECT_EQ(client->Get("/api/stream/endoscope.mjpg")->status, 401);
  EXPECT_EQ(client->Get("/api/stream/nope.mjpg?token=tok")->status, 404);
}

}  // namespace
}  // namespace pivot::gui
