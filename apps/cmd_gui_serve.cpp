// `pivot gui`: the surgeon's browser interface (issue 7) on the simulator, served over HTTP.
#include "cli_checks.hpp"
#include "command.hpp"
#include "gui/http_server.hpp"
#include "gui/live_system.hpp"

#include <pivot/servo/session_config.hpp>

#include <atomic>
#include <chrono>
#include <csignal>
#include <iostream>
#include <memory>
#include <thread>

namespace pivot::apps {
namespace {

std::atomic<bool> g_interrupted{false};
extern "C" void onSignal(int) { g_interrupted = true; }

struct GuiOptions {
  int port = 8080;
  std::string bind = "127.0.0.1";
  std::string token;
  std::string graph_dir = "pivot-graph";
  std::string web_dir;
  std::string scope = "tilt";
  double duration_s = 0.0;
  std::string conditions = "realistic";
  bool trocar_following = false;
  bool breathing_compensation = false;
  std::string servo_file;                    ///< --servo
  std::vector<std::string> servo_overrides;  ///< --servo-set
};

int runGui(const GuiOptions& options) {
  gui::ServerOptions server_options;
  server_options.bind = options.bind;
  server_options.port = options.port;
  server_options.token = options.token;
  server_options.web_dir = options.web_dir;
  bool generated = false;
  if (server_options.token.empty() && !gui::isLoopback(options.bind)) {
    server_options.token = gui::generateToken();
    generated = true;
  }

  gui::LiveOptions live_options;
  live_options.scope = options.scope;
  live_options.graph_dir = options.graph_dir;
  live_options.backend_options["conditions"] = options.conditions;
  live_options.session.trocar_following = options.trocar_following;
  live_options.session.breathing_compensation.enabled = options.breathing_compensation;
  servo::applySessionParamsConfig(live_options.session, options.servo_file, options.servo_overrides);
  gui::LiveSystem system(live_options);
  gui::GuiServer server(system, server_options);
  server.listen();  // a port in use is an error before anything moves (no SO_REUSEPORT)
  system.start();
  server.start();

  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  const std::string host = options.bind.find(':') != std::string::npos ? "[" + options.bind + "]" : options.bind;
  std::cout << "pivot gui: serving http://" << host << ":" << server.port() << "/" << std::endl;
  if (!server_options.token.empty()) {
    std::cout << "pivot gui: token " << (generated ? "(generated) " : "") << server_options.token << std::endl;
  }
  std::cout << "pivot gui: graph folder " << options.graph_dir << "; Ctrl-C stops" << std::endl;

  const auto started = std::chrono::steady_clock::now();
  while (!g_interrupted) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (options.duration_s > 0 &&
        std::chrono::steady_clock::now() - started > std::chrono::duration<double>(options.duration_s)) {
      break;
    }
  }
  std::cout << "pivot gui: stopping" << std::endl;
  server.stop();
  system.shutdown();
  return 0;
}

const Command gui_command{
    "gui", "Serve the browser GUI (teleoperation, views, graph, servo, STOP, plots) on the simulator",
    [](CLI::App& app) -> RunFunction {
      auto options = std::make_shared<GuiOptions>();
      app.add_option("--port", options->port, "TCP port; 0 picks a free one (printed)")->check(CLI::Range(0, 65535));
      app.add_option("--bind", options->bind, "address to listen on; anything but loopback requires a token");
      app.add_option("--token", options->token,
                     "access token every API request must carry (generated and printed for a non-loopback bind)");
      app.add_option("--graph", options->graph_dir, "folder the view graph is saved to and loaded from (loaded at start if present)");
      app.add_option("--web", options->web_dir, "folder of the page (default: installed share/pivot/web, PIVOT_WEB_DIR or the source tree)");
      app.add_option("--scope", options->scope, "endoscope on the flange")->check(CLI::IsMember({"tilt", "straight"}));
      app.add_option("--conditions", options->conditions, "the simulated world: ideal, realistic (default), harsh, or a conditions YAML file")
          ->capture_default_str();
      app.add_flag("--trocar-following", options->trocar_following, kTrocarFollowingHelp);
      app.add_flag("--breathing-compensation", options->breathing_compensation, kBreathingCompensationHelp);
      addServoParamOptions(app, options->servo_file, options->servo_overrides);
      app.add_option("--duration", options->duration_s, "stop after this many seconds (0 = until Ctrl-C)")
          ->check(finiteIn(0.0, 1e7));
      return [options] { return runGui(*options); };
    }};

}  // namespace
}  // namespace pivot::apps
