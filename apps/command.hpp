#pragma once
/// @file
/// How a subcommand joins the single `pivot` binary: each apps/cmd_*.cpp defines one static
/// `pivot::apps::Command` that adds a CLI11 subcommand and returns the function that runs it.

#include <CLI/CLI.hpp>

#include <functional>
#include <string>
#include <vector>

namespace pivot::apps {

/// Runs a parsed subcommand; returns the process exit code.
using RunFunction = std::function<int()>;
/// Adds the subcommand's options to @p app (the subcommand itself) and returns its run function.
using SetupFunction = std::function<RunFunction(CLI::App& app)>;

struct CommandInfo {
  std::string name;
  std::string description;
  SetupFunction setup;
};

/// All registered subcommands, in registration order.
std::vector<CommandInfo>& commandRegistry();

/// Static registrar: `static const pivot::apps::Command fk{"fk", "…", setup};` in a cmd_*.cpp.
struct Command {
  Command(std::string name, std::string description, SetupFunction setup) {
    commandRegistry().push_back({std::move(name), std::move(description), std::move(setup)});
  }
};

/// Parses "a,b,c" into doubles. @throws CLI::ValidationError naming @p option on bad input.
std::vector<double> parseDoubleList(const std::string& text, const std::string& option);

}  // namespace pivot::apps
