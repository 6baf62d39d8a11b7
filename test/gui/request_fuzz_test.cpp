// Seeded mutation fuzzing of the GUI server's request handling (issue 14, item 6): mutated HTTP requests
// sent raw to a live server on loopback, and the request checks on their own. Bounded (a few seconds in
// CI); every input that once crashed or hung is kept below as a regression case. Seed: 14.
#include "http_client.hpp"
#include "http_server.hpp"
#include "request_checks.hpp"

#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <random>
#include <thread>

namespace pivot::gui {
namespace {

using nlohmann::json;

class CountingBackend : public Backend {
 public:
  std::atomic<int> stops{0}, motions{0};
  json state() override { return {{"state", "idle"}}; }
  json graph() override { return json::object(); }
  std::optional<std::string> viewPng(int) override { return std::nullopt; }
  std::shared_ptr<const EncodedFrame> nextFrame(Stream, std::uint64_t after, std::chrono::milliseconds) override {
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    auto f = std::make_shared<EncodedFrame>();
    f->sequence = after + 1;
    f->jpeg = "JPEG";
    return f;
  }
  Reply twist(const std::array<double, 6>&) override { ++motions; return Reply::ok(); }
  Reply capture() override { return Reply::ok(); }
  Reply execute(int) override { ++motions; return Reply::ok(); }
  Reply stop() override { ++stops; return Reply::ok(); }
  Reply clearFault() override { return Reply::ok(); }
  Reply saveGraph() override { return Reply::ok(); }
  Reply loadGraph() override { return Reply::ok(); }
  json worldInfo() override { return json::object(); }
  Reply worldControl(const std::string&, const std::string&) override { return Reply::ok(); }
};

/// Sends @p bytes, half-closes, and returns what came back before the server closed (2 s at most).
std::string exchangeRaw(int port, const std::string& bytes) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<std::uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::string received;
  if (::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0) {
    ::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL);
    ::shutdown(fd, SHUT_WR);
    char buffer[4096];
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    while (std::chrono::steady_clock::now() < until) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      const ssize_t n = ::recv(fd, buffer, sizeof buffer, 0);
      if (n <= 0) break;
      received.append(buffer, static_cast<std::size_t>(n));
    }
  }
  ::close(fd);
  return received;
}

std::string mutate(std::string s, std::mt19937& rng) {
  std::uniform_int_distribution<int> ops(1, 4);
  const int count = ops(rng);
  const std::string alphabet = std::string("\r\n:{}[]\",%0123456789 -+eE.") + '\0' + "\xff";
  for (int i = 0; i < count && !s.empty(); ++i) {
    std::uniform_int_distribution<std::size_t> at(0, s.size() - 1);
    std::uniform_int_distribution<std::size_t> pick(0, alphabet.size() - 1);
    switch (std::uniform_int_distribution<int>(0, 5)(rng)) {
      case 0: s[at(rng)] = alphabet[pick(rng)]; break;                                        // replace
      case 1: s.insert(at(rng), 1, alphabet[pick(rng)]); break;                               // insert
      case 2: s.erase(at(rng), 1 + at(rng) % 8); break;                                       // delete
      case 3: { const auto a = at(rng); s.insert(a, s.substr(a, 1 + at(rng) % 32)); } break;   // duplicate
      case 4: s[at(rng)] ^= static_cast<char>(1u << (rng() % 8)); break;                      // bit flip
      case 5: s.resize(at(rng)); break;                                                       // truncate
    }
  }
  return s;
}

const std::vector<std::string>& seeds() {
  static const std::vector<std::string> corpus = {
      "GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n",
      "POST /api/stop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 2\r\nContent-Type: application/json\r\n\r\n{}",
      "POST /api/twist HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Pivot-Lease: 0123456789abcdef0123456789abcdef\r\n"
      "Content-Type: application/json\r\nContent-Length: 33\r\n\r\n{\"twist\":[0,0,0.01,0,0,0.1]}     ",
      "POST /api/execute HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\nContent-Length: 14\r\n\r\n{\"target\": 1}\n",
      "POST /api/sim/instrument HTTP/1.1\r\nHost: [::1]:8080\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n"
      "1f\r\n{\"index\":4294967296,\"action\":1}\r\n0\r\n\r\n",
      "GET /api/views/12.png?token=abc%20d&x HTTP/1.1\r\nHost: 127.0.0.1:1\r\nOrigin: http://127.0.0.1:1\r\n\r\n",
      "GET /api/ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
      "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n",
      "GET /vendor/uplot/uPlot.min.css HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\nGET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n",
  };
  return corpus;
}

TEST(RequestFuzzTest, MutatedRequestsNeverCrashOrWedgeTheServer) {
  CountingBackend backend;
  ServerOptions options;
  options.port = 0;
  options.request_timeout_s = 0.5;
  GuiServer server(backend, options);
  server.start();
  std::mt19937 rng(14);
  constexpr int kInputs = 3000;
  std::vector<std::string> inputs;
  for (int i = 0; i < kInputs; ++i) inputs.push_back(mutate(seeds()[i % seeds().size()], rng));
  // Four senders in parallel keep the run at a few seconds.
  std::atomic<int> next{0}, bad_status{0};
  std::vector<std::thread> senders;
  for (int t = 0; t < 4; ++t) {
    senders.emplace_back([&] {
      for (int i = next++; i < kInputs; i = next++) {
        const std::string reply = exchangeRaw(server.port(), inputs[static_cast<std::size_t>(i)]);
        // Whatever came back is HTTP (or nothing: the server may close a connection it cannot parse).
        if (!reply.empty() && reply.rfind("HTTP/1.1 ", 0) != 0) ++bad_status;
      }
    });
  }
  for (auto& t : senders) t.join();
  EXPECT_EQ(bad_status.load(), 0);
  // The server still serves, and STOP still lands.
  client::HttpClient http(server.port());
  EXPECT_EQ(http.get("/api/state").status, 200);
  const int before = backend.stops.load();
  EXPECT_EQ(http.post("/api/stop", "").status, 200);
  EXPECT_EQ(backend.stops.load(), before + 1);
  // No mutated input got motion through: none carried a lease the server issued.
  EXPECT_EQ(backend.motions.load(), 0);
}

TEST(RequestFuzzTest, RequestChecksOnRandomInput) {
  std::mt19937 rng(14);
  const std::string alphabet = "abcxyzLOCALHOST0123456789.:[]%&=+- \t\x01\xff";
  std::uniform_int_distribution<std::size_t> pick(0, alphabet.size() - 1), length(0, 40);
  for (int i = 0; i < 20000; ++i) {
    std::string s;
    for (std::size_t n = length(rng); n > 0; --n) s += alphabet[pick(rng)];
    if (hostAllowed(s, "127.0.0.1")) {
      // Only loopback names pass on a loopback bind.
      std::string lower = s;
      for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      EXPECT_TRUE(lower.rfind("localhost", 0) == 0 || lower.rfind("127.", 0) == 0 || lower.rfind("[::1]", 0) == 0) << s;
    }
    parseQuery(s);
    parseViewId(s);
    if (isPlainFileName(s)) EXPECT_EQ(s.find('/'), std::string::npos);
  }
  // Random JSON twists: accepted only when 6 finite components are within the limits.
  std::uniform_real_distribution<double> value(-1.0, 1.0);
  for (int i = 0; i < 5000; ++i) {
    json twist = json::array();
    const int n = static_cast<int>(rng() % 8);
    for (int k = 0; k < n; ++k) {
      switch (rng() % 5) {
        case 0: twist.push_back(value(rng) * 0.06); break;
        case 1: twist.push_back(static_cast<std::int64_t>(rng() % 3) - 1); break;
        case 2: twist.push_back("0"); break;
        case 3: twist.push_back(nullptr); break;
        default: twist.push_back(value(rng) * 1e300); break;
      }
    }
    std::array<double, 6> out{};
    if (!parseTwist({{"twist", twist}}, {"twist"}, out)) {
      ASSERT_EQ(twist.size(), 6u);
      for (std::size_t k = 0; k < 6; ++k) EXPECT_LE(std::abs(out[k]), k < 3 ? kMaxLinear : kMaxAngular);
    }
  }
}

// Inputs that broke a check once (kept as regression cases).
TEST(RequestFuzzTest, RegressionCases) {
  for (const char* host : {"[", "[::1", "[]", "]", ":", ":80", "[::1]x", "[::1]:", "localhost:", "localhost:99999x",
                           "127.0.0.1:80:80", "::1", "127.0.0.1.evil", "localhost.evil.example"}) {
    EXPECT_FALSE(hostAllowed(host, "127.0.0.1")) << host;
  }
  EXPECT_TRUE(hostAllowed("[::1]:80", "127.0.0.1"));
  EXPECT_TRUE(hostAllowed("10.0.0.5:8080", "0.0.0.0"));
  EXPECT_FALSE(hostAllowed("evil.example", "0.0.0.0"));
  EXPECT_EQ(parseQuery("a=%zz&b=%4&c=%41")["c"], "A");
  EXPECT_EQ(parseQuery("a=%zz")["a"], "%zz");
  EXPECT_EQ(parseQuery("%")["%"], "");
  EXPECT_FALSE(integerIn(json::parse("4294967296"), 0, 15));
  EXPECT_FALSE(integerIn(json::parse("18446744073709551615"), 0, 15));
  EXPECT_FALSE(integerIn(json::parse("-9223372036854775808"), 0, 15));
  EXPECT_FALSE(parseViewId("1234567.png"));
  EXPECT_FALSE(isPlainFileName("..js"));
  EXPECT_FALSE(isPlainFileName(".htaccess"));
}

// Found by MutatedRequestsNeverCrashOrWedgeTheServer: a Host header with a byte that is not UTF-8 was
// echoed into the 403's JSON, whose serialisation threw and ended the process.
TEST(RequestFuzzTest, RegressionNonUtf8HostIsRefusedNotFatal) {
  CountingBackend backend;
  ServerOptions options;
  options.port = 0;
  GuiServer server(backend, options);
  server.start();
  const std::string reply = exchangeRaw(server.port(), "GET /api/state HTTP/1.1\r\nHost: 127.0.0\xff.1\r\n\r\n");
  EXPECT_EQ(reply.rfind("HTTP/1.1 403", 0), 0u) << reply;
  EXPECT_EQ(client::HttpClient(server.port()).get("/api/state").status, 200);
}

}  // namespace
}  // namespace pivot::gui
