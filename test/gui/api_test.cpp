// The GUI's HTTP API on the live system (MuJoCo simulator + servo session, as `pivot gui` runs it):
// each malformed or refused request gets its documented status and changes nothing.
#include "http_client.hpp"
#include "http_server.hpp"
#include "live_system.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <thread>

namespace pivot::gui {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

/// The live system and its server on an ephemeral loopback port.
struct Live {
  explicit Live(const servo::SessionParams& session = {}) {
    LiveOptions options;
    options.session = session;
    options.graph_dir = (fs::temp_directory_path() / ("pivot-gui-api-" + std::to_string(::getpid()))).string();
    graph_dir = options.graph_dir;
    options.load_graph_at_start = false;
    system = std::make_unique<LiveSystem>(options);
    ServerOptions server_options;
    server_options.port = 0;
    server = std::make_unique<GuiServer>(*system, server_options);
    system->start();
    server->start();
    client = std::make_unique<client::HttpClient>(server->port(), "127.0.0.1", 20.0);
  }
  ~Live() {
    server->stop();
    system->shutdown();
  }

  client::Headers lease(const std::string& id) {
    const auto it = leases.find(id);
    return it == leases.end() ? client::Headers{} : client::Headers{{"X-Pivot-Lease", it->second}};
  }
  json state(const std::string& id = "a") {
    const auto r = client->get("/api/state", lease(id));
    EXPECT_EQ(r.status, 200);
    return r ? json::parse(r.body) : json();
  }
  /// A control request as client @p id: with its lease, claiming one first (as the page does) when it
  /// has none or it lapsed; a client that cannot claim sends none and is refused.
  client::HttpReply post(const std::string& path, const json& body, const std::string& id = "a") {
    return postRaw(path, body.dump(), id);
  }
  client::HttpReply postRaw(const std::string& path, const std::string& body, const std::string& id = "a") {
    client::HttpReply r = client->post(path, body, "application/json", lease(id));
    if (r.status == 409 && r.json().value("code", "") == "not_controlling" && path != "/api/control/claim") {
      const auto claimed = client->post("/api/control/claim", "{}", "application/json", lease(id));
      if (claimed.status != 200) return r;
      leases[id] = claimed.json()["lease"].get<std::string>();
      r = client->post(path, body, "application/json", lease(id));
    }
    if (path == "/api/control/claim" && r.status == 200) leases[id] = r.json()["lease"].get<std::string>();
    return r;
  }
  /// Waits (wall clock, generous) until @p predicate holds for the state.
  template <class Predicate>
  json waitFor(Predicate predicate, double timeout_s = 30.0) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    json s = state();
    while (!predicate(s) && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      s = state();
    }
    return s;
  }
  /// Holds a twist for @p duration_s, refreshed every 50 ms as the page does.
  void drive(const std::array<double, 6>& twist, double duration_s, const std::string& id = "a") {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(duration_s);
    while (std::chrono::steady_clock::now() < until) {
      ASSERT_EQ(post("/api/twist", {{"twist", twist}}, id).status, 200);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  /// What a refused request must not change.
  static json essentials(const json& s) {
    return {s["state"], s["reason"], s["current_vertex"], s["target_vertex"], s["path"], s["graph_version"]};
  }

  std::unique_ptr<LiveSystem> system;
  std::unique_ptr<GuiServer> server;
  std::unique_ptr<client::HttpClient> client;
  std::map<std::string, std::string> leases;  ///< client id → lease secret
  std::string graph_dir;
};

constexpr std::array<double, 6> kInsert{0, 0, 0.01, 0, 0, 0};

class ApiTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { live = new Live(); }
  static void TearDownTestSuite() { delete live; }
  static Live* live;
};
Live* ApiTest::live = nullptr;

TEST_F(ApiTest, StartsAtTheTrocarWithImages) {
  const json s = live->waitFor([](const json& s) { return s["camera"]["fps"].get<double>() > 0; });
  EXPECT_TRUE(s["rcm_initialised"]);
  EXPECT_EQ(s["state"], "idle");
  // The paper's servo by default; the simulator brings its ventilator.
  EXPECT_EQ(s["servo_options"], json({{"trocar_following", false}, {"breathing_compensation", false}, {"breathing_compensating", false}}));
  EXPECT_EQ(s["ventilator"]["backend"], "sim:ventilator");
  EXPECT_DOUBLE_EQ(s["mpd_final_px"].get<double>(), servo::SessionParams{}.mpd_final_px) << "the paper's";
  EXPECT_GT(s["camera"]["fps"].get<double>(), 0.0);
  auto frame = live->client->get("/api/frame/endoscope.jpg");
  ASSERT_TRUE(frame);
  EXPECT_EQ(frame.status, 200);
  EXPECT_EQ(frame.header("Content-Type"), "image/jpeg");
  EXPECT_GT(frame.body.size(), 1000u);
}

TEST_F(ApiTest, BadJsonIsRefusedAndChangesNothing) {
  const json before = Live::essentials(live->state());
  for (const std::string body : {"{", "[]", "{\"twist\": [0, 0]}", "{\"twist\": [0,0,0.01,0,0,null]}", "nonsense"}) {
    auto r = live->postRaw("/api/twist", body);
    ASSERT_TRUE(r);
    EXPECT_EQ(r.status, 400) << body;
    EXPECT_EQ(json::parse(r.body).value("code", ""), body == "{" || body == "nonsense" ? "bad_json" : (body == "[]" ? "bad_json" : "bad_twist"));
  }
  EXPECT_EQ(live->postRaw("/api/execute", "{\"target\": }").status, 400);
  EXPECT_EQ(live->postRaw("/api/capture", "{\"x\": 1}").status, 400);
  // Nothing moved, nothing was captured.
  const json after = live->state();
  EXPECT_EQ(Live::essentials(after), before);
  EXPECT_FALSE(after["velocity"]["moving"]);
}

TEST_F(ApiTest, UnknownVertexIsRefusedAndChangesNothing) {
  // A real current vertex first, so that only the target is wrong. At the trocar the scope sees only the
  // port (no field-of-view circle to find): insert 3 cm first, as the paper's protocol does.
  live->drive(kInsert, 3.0);
  auto captured = live->post("/api/capture", json::object());
  ASSERT_EQ(captured.status, 200) << captured.body;
  const json before = Live::essentials(live->state());
  auto r = live->post("/api/execute", {{"target", 4242}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r.status, 404);
  EXPECT_EQ(json::parse(r.body)["code"], "unknown_vertex");
  EXPECT_EQ(live->client->get("/api/views/4242.png").status, 404);
  EXPECT_EQ(Live::essentials(live->state()), before);
}

// Why (issue 14): "load accepts K = 1e308, joint vectors of any length, and integers that wrap at 2^32".
// A tampered graph.json is refused and the graph in use stays.
TEST_F(ApiTest, TamperedGraphFileIsRefusedKeepingTheLoadedGraph) {
  live->drive(kInsert, 1.0);
  if (live->post("/api/capture", json::object()).status != 200) GTEST_SKIP() << "no view could be captured here";
  ASSERT_EQ(live->post("/api/graph/save", json::object()).status, 200);
  const json before = json::parse(live->client->get("/api/graph").body);
  ASSERT_FALSE(before["views"].empty());
  const fs::path index = fs::path(live->graph_dir) / "graph.json";
  json doc = json::parse(std::ifstream(index));
  for (const auto& tamper : std::vector<std::function<void(json&)>>{
           [](json& d) { d["views"][0]["K"][0] = 1e308; },
           // Not here yet: a joint vector of another length (needs LiveSystem::loadGraph to pass
           // servo::GraphLimits::forRobot(model); test_servo_graph_files checks the loader with it).
           [](json& d) { d["views"][0]["id"] = 4294967296ULL; }}) {
    json bad = doc;
    tamper(bad);
    std::ofstream(index, std::ios::trunc) << bad.dump();
    const auto r = live->post("/api/graph/load", json::object());
    EXPECT_EQ(r.status, 409) << r.body;
    EXPECT_EQ(r.json().value("code", ""), "load_failed");
    EXPECT_EQ(json::parse(live->client->get("/api/graph").body), before);
  }
}

TEST_F(ApiTest, SecondControllingClientIsViewOnly) {
  ASSERT_EQ(live->post("/api/control/claim", json::object(), "a").status, 200);
  live->waitFor([](const json& s) { return !s["velocity"]["moving"].get<bool>(); }, 5.0);
  const json before = Live::essentials(live->state("b"));
  for (const auto& [path, body] : std::vector<std::pair<std::string, json>>{
           {"/api/twist", {{"twist", kInsert}}},
           {"/api/capture", json::object()},
           {"/api/execute", {{"target", 0}}},
           {"/api/sim/phantom", {{"action", "cw"}}},
           {"/api/graph/save", json::object()},
           {"/api/control/claim", json::object()}}) {
    auto r = live->post(path, body, "b");
    ASSERT_TRUE(r);
    EXPECT_EQ(r.status, 409) << path;
    EXPECT_EQ(json::parse(r.body)["code"], "not_controlling") << path;
  }
  const json after = live->state("b");
  EXPECT_EQ(Live::essentials(after), before);
  EXPECT_FALSE(after["control"]["you"]);
  EXPECT_TRUE(after["control"]["held"]);
  EXPECT_FALSE(after["velocity"]["moving"]);
  // STOP from the view-only client is accepted.
  EXPECT_EQ(live->post("/api/stop", json::object(), "b").status, 200);
}

TEST_F(ApiTest, DeadManStopsTeleoperationWithinTwoTenthsOfASecond) {
  const auto twist = live->post("/api/twist", {{"twist", kInsert}});
  ASSERT_EQ(twist.status, 200);
  // The runtime's clock when the twist was taken (at or before its stamp). Not the state's sim_time_s read
  // before the request: on the wall-clock world the request itself takes simulated time.
  const double before = twist.json()["time_s"].get<double>();
  // The client now goes silent: no refresh, no release.
  const json moving = live->waitFor([](const json& s) { return s["velocity"]["moving"].get<bool>(); }, 5.0);
  ASSERT_TRUE(moving["velocity"]["moving"]) << "the twist never moved the arm: " << moving.dump();
  const json stopped = live->waitFor([](const json& s) {
    return !s["velocity"]["moving"].get<bool>() && s["velocity"]["qd_norm"].get<double>() == 0.0;
  }, 5.0);
  ASSERT_FALSE(stopped["velocity"]["moving"]);
  const double last_moving = stopped["velocity"]["last_moving_time_s"].get<double>();
  // The twist was stamped at or after `before` (simulated time); motion must end 0.2 s after it (+ a tick).
  EXPECT_LE(last_moving - before, 0.2 + 0.011);
  EXPECT_EQ(stopped["state"], "manual");
}

TEST_F(ApiTest, StopAlwaysWorksAndZeroesVelocity) {
  ASSERT_EQ(live->post("/api/twist", {{"twist", kInsert}}).status, 200);
  ASSERT_EQ(live->post("/api/stop", json::object(), "someone-else").status, 200);
  // The state is a telemetry snapshot of the control loop: wait for both (an unmoved arm has qd = 0 already).
  const json s = live->waitFor([](const json& s) { return s["velocity"]["qd_norm"].get<double>() == 0.0 && s["state"] == "idle"; }, 5.0);
  EXPECT_EQ(s["velocity"]["qd_norm"].get<double>(), 0.0);
  EXPECT_EQ(s["state"], "idle");
}

// pivot gui --trocar-following --breathing-compensation: the session runs with them and the state says so.
TEST(ApiOptionsTest, TheServosOptionsBeyondThePaperAreReported) {
  servo::SessionParams params;
  params.trocar_following = true;
  params.breathing_compensation.enabled = true;
  Live live(params);
  const json s = live.waitFor([](const json& s) { return s["camera"]["fps"].get<double>() > 0; });
  EXPECT_TRUE(s["servo_options"]["trocar_following"]);
  EXPECT_TRUE(s["servo_options"]["breathing_compensation"]);
  EXPECT_FALSE(s["servo_options"]["breathing_compensating"]) << "only while servoing to the last view";
  EXPECT_EQ(s["ventilator"]["backend"], "sim:ventilator");
}

TEST(ApiFaultTest, ExecuteWhileAFaultIsActiveIsRefused) {
  // A real fault: an RCM bound so strict (1 µm) that the arm's tracking lag during teleoperation trips it.
  servo::SessionParams params;
  params.rcm_fault_bound_m = 1e-6;
  Live live(params);
  live.waitFor([](const json& s) { return s["camera"]["fps"].get<double>() > 0; });
  // Teleoperate until the session faults (its twists are then refused).
  for (int i = 0; i < 60 && live.post("/api/twist", {{"twist", {0, 0, 0.01, 0, 0.1, 0}}}).status == 200; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const json fault = live.waitFor([](const json& s) { return s["state"] == "fault"; }, 10.0);
  ASSERT_EQ(fault["state"], "fault") << fault.dump();
  EXPECT_EQ(fault["reason"], "rcm_deviation");
  EXPECT_FALSE(fault["reason_text"].get<std::string>().empty());

  const json before = Live::essentials(fault);
  auto execute = live.post("/api/execute", {{"target", 0}});
  ASSERT_TRUE(execute);
  EXPECT_EQ(execute.status, 409);
  EXPECT_EQ(json::parse(execute.body)["code"], "fault_active");
  auto twist = live.post("/api/twist", {{"twist", kInsert}});
  EXPECT_EQ(twist.status, 409);
  EXPECT_EQ(json::parse(twist.body)["code"], "fault_active");
  const json after = live.state();
  EXPECT_EQ(Live::essentials(after), before);
  EXPECT_EQ(after["velocity"]["qd_norm"].get<double>(), 0.0);
}

}  // namespace
}  // namespace pivot::gui
