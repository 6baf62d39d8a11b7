#pragma once
// Runs the pivot program (PIVOT_BINARY, defined by the test's CMake target) with a command line, stdin
// closed, and collects its exit status and its stdout + stderr: the CLI tests' one helper.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace pivot::test {

struct CliRun {
  int exit_code = -1;  ///< −1 when it could not be started or did not exit normally
  std::string output;  ///< stdout and stderr
};

inline CliRun pivot(const std::string& arguments) {
  CliRun run;
  const std::string command = std::string("'") + PIVOT_BINARY + "' " + arguments + " 2>&1 < /dev/null";
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) return run;
  std::array<char, 4096> buffer{};
  while (std::fgets(buffer.data(), buffer.size(), pipe)) run.output += buffer.data();
  const int status = ::pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

}  // namespace pivot::test
