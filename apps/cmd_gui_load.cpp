// `pivot gui-load`: does GUI load stall the control loop? The live system of `pivot gui` (simulator,
// servo session, teleoperation kept moving), measured with 0 and with N MJPEG viewers on loopback, in
// alternating rounds: the control loop's wall-clock period (worst case, p99, mean) and each viewer's
// frame rate. Issue 7 asks that 10 viewers raise the worst-case period by at most 10 %.
#include "command.hpp"
#include "gui/http_server.hpp"
#include "gui/live_system.hpp"

#include <httplib.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <thread>
#include <vector>

namespace pivot::apps {
namespace {

using nlohmann::json;

struct LoadOptions {
  int viewers = 10;
  double seconds = 10.0;
  int rounds = 2;
  bool json_output = false;
  bool check = false;
  bool realtime = true;
};

/// One MJPEG viewer on its own thread, counting the frames it receives.
class Viewer {
 public:
  Viewer(int port, const std::string& stream) {
    thread_ = std::thread([this, port, stream] {
      httplib::Client client("127.0.0.1", port);
      client.set_read_timeout(5, 0);
      std::string tail;
      client.Get(("/api/stream/" + stream + ".mjpg").c_str(), [&](const char* data, std::size_t length) {
        // Count boundaries, keeping a short tail so one split across two reads is still found.
        tail.append(data, length);
        std::size_t at = 0;
        while ((at = tail.find("--pivotframe", at)) != std::string::npos) {
          ++frames_;
          at += 12;
        }
        tail.erase(0, tail.size() > 12 ? tail.size() - 12 : 0);
        bytes_ += length;
        return !stop_;
      });
    });
  }
  ~Viewer() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  std::uint64_t frames() const { return frames_; }
  std::uint64_t bytes() const { return bytes_; }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> frames_{0}, bytes_{0};
  std::thread thread_;
};

json loopJson(const gui::LoopStats& s) {
  return {{"steps", s.steps},
          {"max_period_ms", s.max_period_s * 1e3},
          {"p99_period_ms", s.p99_period_s * 1e3},
          {"mean_period_ms", s.mean_period_s * 1e3},
          {"max_step_ms", s.max_step_duration_s * 1e3}};
}

int runLoad(const LoadOptions& options) {
  gui::LiveOptions live_options;
  live_options.graph_dir = (std::filesystem::temp_directory_path() / "pivot-gui-load").string();
  live_options.load_graph_at_start = false;
  live_options.runtime.realtime_priority = options.realtime;
  gui::LiveSystem system(live_options);
  gui::ServerOptions server_options;
  server_options.port = 0;
  gui::GuiServer server(system, server_options);
  system.start();
  server.start();

  // Keep the controller working: a slow pan to and fro, refreshed like the page's held key.
  std::atomic<bool> driving{true};
  std::thread driver([&] {
    const auto start = std::chrono::steady_clock::now();
    while (driving) {
      const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const double sign = static_cast<int>(t / 2.0) % 2 == 0 ? 1.0 : -1.0;
      system.twist({0.0, 0.0, 0.0, 0.0, 0.03 * sign, 0.0});
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
  std::this_thread::sleep_for(std::chrono::seconds(3));  // warm-up: first renders, GL context, caches

  json rounds = json::array();
  double worst_without = 0, worst_with = 0, p99_without = 0, p99_with = 0, min_fps = 1e9, sum_fps = 0;
  int fps_count = 0;
  for (int round = 0; round < options.rounds; ++round) {
    for (const int viewers : {0, options.viewers}) {
      std::vector<std::unique_ptr<Viewer>> clients;
      for (int i = 0; i < viewers; ++i) clients.push_back(std::make_unique<Viewer>(server.port(), "endoscope"));
      std::this_thread::sleep_for(std::chrono::milliseconds(500));  // streams open
      std::vector<std::uint64_t> start_frames;
      for (const auto& c : clients) start_frames.push_back(c->frames());
      system.resetControlLoopStats();
      std::this_thread::sleep_for(std::chrono::duration<double>(options.seconds));
      const gui::LoopStats loop = system.controlLoopStats();
      json viewer_fps = json::array();
      for (std::size_t i = 0; i < clients.size(); ++i) {
        const double fps = static_cast<double>(clients[i]->frames() - start_frames[i]) / options.seconds;
        viewer_fps.push_back(fps);
        min_fps = std::min(min_fps, fps);
        sum_fps += fps;
        ++fps_count;
      }
      const json state = system.state();
      rounds.push_back({{"round", round},
                        {"viewers", viewers},
                        {"control_loop", loopJson(loop)},
                        {"viewer_fps", viewer_fps},
                        {"encoded_fps", state["camera"]["fps"]},
                        {"real_time_factor", state["real_time_factor"]},
                        {"session_state", state["state"]}});
      (viewers == 0 ? worst_without : worst_with) = std::max(viewers == 0 ? worst_without : worst_with, loop.max_period_s);
      (viewers == 0 ? p99_without : p99_with) = std::max(viewers == 0 ? p99_without : p99_with, loop.p99_period_s);
      if (!options.json_output) {
        std::printf("round %d, %2d viewers: control period max %.3f ms, p99 %.3f ms, mean %.3f ms (%llu steps, longest "
                    "iteration %.3f ms)",
                    round, viewers, loop.max_period_s * 1e3, loop.p99_period_s * 1e3, loop.mean_period_s * 1e3,
                    static_cast<unsigned long long>(loop.steps), loop.max_step_duration_s * 1e3);
        if (viewers > 0) {
          double slowest = 1e9;
          for (const json& f : viewer_fps) slowest = std::min(slowest, f.get<double>());
          std::printf("; viewer frame rate min %.1f /s", slowest);
        }
        std::printf("; encoded %.1f frames/s; real-time factor %.2f\n", state["camera"]["fps"].get<double>(),
                    state["real_time_factor"].get<double>());
        std::fflush(stdout);
      }
    }
  }
  driving = false;
  driver.join();
  const bool realtime = system.state()["control_loop"]["realtime"].get<bool>();
  server.stop();
  system.shutdown();

  const double ratio = worst_without > 0 ? worst_with / worst_without : 0.0;
  const json summary = {{"viewers", options.viewers},
                        {"realtime_control_thread", realtime},
                        {"seconds_per_phase", options.seconds},
                        {"control_rate_hz", system.state()["control_loop"]["rate_hz"]},
                        {"worst_period_ms_without_viewers", worst_without * 1e3},
                        {"worst_period_ms_with_viewers", worst_with * 1e3},
                        {"worst_period_ratio", ratio},
                        {"p99_period_ms_without_viewers", p99_without * 1e3},
                        {"p99_period_ms_with_viewers", p99_with * 1e3},
                        {"viewer_fps_min", fps_count ? min_fps : 0.0},
                        {"viewer_fps_mean", fps_count ? sum_fps / fps_count : 0.0},
                        {"within_10_percent", ratio <= 1.10},
                        {"rounds", rounds}};
  if (options.json_output) {
    std::cout << summary.dump(2) << "\n";
  } else {
    std::printf("worst-case control period: %.3f ms without viewers, %.3f ms with %d viewers (ratio %.3f, %s)\n",
                worst_without * 1e3, worst_with * 1e3, options.viewers, ratio, ratio <= 1.10 ? "within 10 %" : "MORE than 10 %");
    std::printf("viewer frame rate: min %.1f, mean %.1f frames/s\n", fps_count ? min_fps : 0.0,
                fps_count ? sum_fps / fps_count : 0.0);
  }
  return options.check && ratio > 1.10 ? 2 : 0;
}

const Command gui_load_command{
    "gui-load", "Measure the control loop's worst-case period with 0 and with N MJPEG viewers of `pivot gui`",
    [](CLI::App& app) -> RunFunction {
      auto options = std::make_shared<LoadOptions>();
      app.add_option("--viewers", options->viewers, "MJPEG viewers in the loaded phase")->check(CLI::Range(1, 50));
      app.add_option("--seconds", options->seconds, "duration of each phase")->check(CLI::Range(1.0, 600.0));
      app.add_option("--rounds", options->rounds, "alternating (0 viewers, N viewers) rounds")->check(CLI::Range(1, 20));
      app.add_flag("--json", options->json_output, "print the result as JSON");
      app.add_flag("!--no-realtime", options->realtime, "run the control thread at normal priority (no SCHED_FIFO)");
      app.add_flag("--check", options->check, "exit 2 if the worst case rises by more than 10 %");
      return [options] { return runLoad(*options); };
    }};

}  // namespace
}  // namespace pivot::apps
