#include <pivot/dds/sim_process.hpp>

#include <pivot/dds/domain.hpp>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <spawn.h>
#include <sys/wait.h>
#include <thread>

extern char** environ;

namespace pivot::dds {

SimServeProcess::SimServeProcess(const SimServeOptions& options) : options_(options) {
  std::vector<std::string> args = {options.pivot_executable, "sim-serve", "--domain", std::to_string(options.domain),
                                   "--robot-ns", options.robot_ns, "--camera-topic", options.camera_topic};
  args.insert(args.end(), options.extra_arguments.begin(), options.extra_arguments.end());
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const int rc = posix_spawn(&pid_, options.pivot_executable.c_str(), nullptr, nullptr, argv.data(), environ);
  if (rc != 0) {
    pid_ = -1;
    throw DdsError("cannot start " + options.pivot_executable + " sim-serve: " + std::strerror(rc));
  }
}

SimServeProcess::~SimServeProcess() { stop(); }

bool SimServeProcess::running() {
  if (pid_ <= 0 || reaped_) return false;
  const pid_t r = waitpid(pid_, &status_, WNOHANG);
  if (r == pid_) reaped_ = true;
  return !reaped_;
}

void SimServeProcess::kill() {
  if (!running()) return;
  ::kill(pid_, SIGKILL);
  waitpid(pid_, &status_, 0);
  reaped_ = true;
}

int SimServeProcess::stop(double timeout_s) {
  if (!running()) return reaped_ && WIFEXITED(status_) ? WEXITSTATUS(status_) : -1;
  ::kill(pid_, SIGTERM);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (!running()) return WIFEXITED(status_) ? WEXITSTATUS(status_) : -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  kill();
  return -1;
}

}  // namespace pivot::dds
