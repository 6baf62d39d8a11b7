// pivot: one binary, one subcommand per job (see `pivot --help`).
#include "command.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <iostream>
#include <map>
#include <sstream>

namespace pivot::apps {

std::vector<CommandInfo>& commandRegistry() {
  static std::vector<CommandInfo> registry;
  return registry;
}

std::vector<double> parseDoubleList(const std::string& text, const std::string& option) {
  std::vector<double> values;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    std::size_t used = 0;
    double value = 0.0;
    try {
      value = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    const bool trailing_garbage = item.find_first_not_of(" \t", used) != std::string::npos;
    if (used == 0 || trailing_garbage || !std::isfinite(value)) {
      throw CLI::ValidationError(option, "'" + item + "' is not a finite number");
    }
    values.push_back(value);
  }
  if (values.empty()) throw CLI::ValidationError(option, "expected a comma-separated list of numbers");
  return values;
}

}  // namespace pivot::apps

int main(int argc, char** argv) {
  using namespace pivot::apps;
  CLI::App app{"pivot — homography-based visual servoing of a robotic endoscope about a remote centre of motion"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "pivot 0.1.0");

  auto commands = commandRegistry();
  std::sort(commands.begin(), commands.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  std::map<CLI::App*, RunFunction> runners;
  for (const auto& command : commands) {
    CLI::App* sub = app.add_subcommand(command.name, command.description);
    runners[sub] = command.setup(*sub);
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  for (auto& [sub, run] : runners) {
    if (!sub->parsed()) continue;
    try {
      return run();
    } catch (const CLI::Error& e) {
      return sub->exit(e);
    } catch (const std::exception& e) {
      std::cerr << "pivot " << sub->get_name() << ": error: " << e.what() << "\n";
      return 1;
    }
  }
  return 1;
}
