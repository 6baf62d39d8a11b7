// Faults over the wire, all three programs apart: `pivot sim-serve` (the robot process) and `pivot run`
// (the runtime on lbr + ros2) in child processes, this test only on the bus (rt/pivot/status and the
// request topics). Killing the robot process mid-run → RobotLost in the status; restarting it does not
// clear the fault; the operator's clear_fault does. A camera topic that falls silent mid-servo (the
// simulator's camera switched off on rt/pivot/sim/act) → the session's FramesLost watchdog aborts the servo.
#include "dds_test_env.hpp"

#include <pivot/dds/peers.hpp>
#include <pivot/dds/sim_process.hpp>

#include <gtest/gtest.h>

#include <csignal>
#include <spawn.h>
#include <sys/wait.h>

extern char** environ;

namespace pivot::dds {
namespace {

using test::waitFor;

/// `pivot run …` as a child; SIGTERM and reap on destruction.
class RunProcess {
 public:
  explicit RunProcess(std::vector<std::string> args) {
    args.insert(args.begin(), {PIVOT_EXECUTABLE, "run"});
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, PIVOT_EXECUTABLE, nullptr, nullptr, argv.data(), environ) != 0) pid_ = -1;
  }
  ~RunProcess() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGTERM);
    int status = 0;
    waitpid(pid_, &status, 0);
  }
  bool started() const { return pid_ > 0; }

 private:
  pid_t pid_ = -1;
};

class DdsFaults : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { test::useLoopback(); }
};

TEST_F(DdsFaults, KilledRobotProcessIsRobotLostAndARestartDoesNotResume) {
  const int domain_id = test::testDomainId();
  const SimServeOptions serve{.pivot_executable = PIVOT_EXECUTABLE, .domain = domain_id,
                              .extra_arguments = {"--size", "240"}};
  auto sim = std::make_unique<SimServeProcess>(serve);
  RunProcess run({"--domain", std::to_string(domain_id), "--wait", "60"});
  ASSERT_TRUE(run.started());
  auto domain = std::make_shared<Domain>(domain_id);
  StatusSubscriber status(domain);
  ServoStatusSample s;
  ASSERT_TRUE(waitFor([&] { return status.latest(s) && s.state == "idle" && s.reason.empty(); }, 90.0))
      << "pivot run did not come up: " << s.state << " " << s.reason;

  sim->kill();  // the robot process dies
  ASSERT_TRUE(waitFor([&] { return status.latest(s) && s.reason == "robot_lost"; }, 5.0)) << s.state << " " << s.reason;
  EXPECT_EQ(s.state, "fault");

  sim = std::make_unique<SimServeProcess>(serve);  // the robot comes back
  RequestPublisher requests(domain);
  ASSERT_TRUE(waitFor([&] { return requests.matched(); }, 10.0));
  std::this_thread::sleep_for(std::chrono::seconds(3));  // it publishes states again meanwhile
  ASSERT_TRUE(status.latest(s));
  EXPECT_EQ(s.state, "fault") << "a robot that comes back does not resume by itself";
  EXPECT_EQ(s.reason, "robot_lost");

  // The operator clears the fault (again if the runtime saw the link on hold at that instant: a clear
  // is accepted only while the robot link is ok).
  bool cleared = false;
  for (int attempt = 0; attempt < 10 && !cleared; ++attempt) {
    requests.clearFault();
    cleared = waitFor([&] { return status.latest(s) && s.state != "fault"; }, 1.0);
  }
  EXPECT_TRUE(cleared) << s.state << " " << s.reason;
}

TEST_F(DdsFaults, SilentCameraTopicMidServoIsFramesLost) {
  const int domain_id = test::testDomainId();
  // The ideal world: this test is about the wire and the watchdog, not the servo's accuracy.
  const SimServeOptions serve{.pivot_executable = PIVOT_EXECUTABLE, .domain = domain_id,
                              .extra_arguments = {"--size", "240", "--conditions", "ideal"}};
  SimServeProcess sim(serve);
  RunProcess run({"--domain", std::to_string(domain_id), "--wait", "60"});
  ASSERT_TRUE(run.started());
  auto domain = std::make_shared<Domain>(domain_id);
  StatusSubscriber status(domain);
  RequestPublisher requests(domain);
  SimActClient scene(domain);
  ServoStatusSample s;
  ASSERT_TRUE(waitFor([&] { return status.latest(s) && s.state == "idle" && s.reason.empty(); }, 90.0))
      << "pivot run did not come up: " << s.state << " " << s.reason;
  ASSERT_TRUE(waitFor([&] { return requests.matched(); }, 10.0));

  requests.capture();  // view 0 here
  ASSERT_TRUE(waitFor([&] { return status.latest(s) && s.current_vertex == 0; }, 10.0)) << s.state << " " << s.reason;
  ASSERT_TRUE(scene.act("phantom", "cw").error.empty());  // the phantom turns 15° over 2 s (paper §clin_protocol_re)
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  requests.execute(0);  // back to view 0
  ASSERT_TRUE(waitFor([&] { return status.latest(s) && s.state == "servoing"; }, 10.0)) << s.state << " " << s.reason;

  ASSERT_TRUE(scene.act("camera", "off").error.empty());  // the image topic falls silent
  // abort_after_s (3 s) after the last frame; the status still flows (it is paced by the runtime then).
  ASSERT_TRUE(waitFor([&] { return status.latest(s) && s.state != "servoing"; }, 8.0)) << s.state << " " << s.reason;
  EXPECT_EQ(s.state, "aborted");
  EXPECT_EQ(s.reason, "frames_lost");
  ASSERT_TRUE(scene.act("camera", "on").error.empty());
}

}  // namespace
}  // namespace pivot::dds
