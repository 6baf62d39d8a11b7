#pragma once
/// @file
/// `pivot sim-serve` in a child process: what `pivot scenario NAME --dds` and the DDS tests run the
/// simulator as, so that they reach it only through DDS.
///
/// Usage:
///   dds::SimServeProcess sim({.pivot_executable = "/proc/self/exe", .domain = 7, .robot_ns = "lbr"});
///   auto domain = std::make_shared<dds::Domain>(7);
///   auto robot = dds::makeLbrRobot(domain, model, clock, {.ns = "lbr"});
///   robot->waitForFirstState(30.0);
///   …
///   sim.kill();   // SIGKILL: the robot process dies mid-servo

#include <string>
#include <sys/types.h>
#include <vector>

namespace pivot::dds {

struct SimServeOptions {
  std::string pivot_executable;                     ///< path of the pivot program
  int domain = 0;                                   ///< DDS domain id
  std::string robot_ns = "lbr";
  std::string camera_topic = "/endoscope/image_raw";
  std::vector<std::string> extra_arguments;         ///< e.g. {"--scope", "straight", "--seed", "3"}
};

class SimServeProcess {
 public:
  /// Starts `pivot sim-serve --domain D --robot-ns NS --camera-topic T …`. @throws DdsError when it
  /// cannot be started.
  explicit SimServeProcess(const SimServeOptions& options);
  /// Stops the child (SIGTERM, then SIGKILL after 2 s) and reaps it.
  ~SimServeProcess();
  SimServeProcess(const SimServeProcess&) = delete;
  SimServeProcess& operator=(const SimServeProcess&) = delete;

  /// true while the child has not exited.
  bool running();
  /// SIGKILL now (a crash), and reap. No-op when already gone.
  void kill();
  /// SIGTERM and wait for the exit (at most @p timeout_s, then SIGKILL). @return the exit status, or
  /// −1 when it had to be killed.
  int stop(double timeout_s = 2.0);
  pid_t pid() const { return pid_; }
  const SimServeOptions& options() const { return options_; }

 private:
  SimServeOptions options_;
  pid_t pid_ = -1;
  int status_ = 0;
  bool reaped_ = false;
};

}  // namespace pivot::dds
