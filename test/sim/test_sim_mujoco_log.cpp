// MuJoCo's log (issue 14): its default handlers write MUJOCO_LOG.TXT into the working directory, and the
// error handler prints "Press Enter to exit" and waits on stdin before exiting. Once a Simulation exists,
// warnings go to stderr and errors become a SimError; nothing is written to the working directory.
#include <pivot/sim/simulation.hpp>

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <unistd.h>

#include <filesystem>

namespace pivot::sim {
namespace {

namespace fs = std::filesystem;

TEST(MujocoLog, WarningsAndErrorsGoToTheLogNotTheWorkingDirectory) {
  const fs::path before = fs::current_path();
  const fs::path dir = fs::temp_directory_path() / ("pivot-mujoco-log-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  fs::current_path(dir);
  {
    Options options;
    options.texture_size_px = 128;  // keep construction quick
    Simulation simulation(options);
    ::testing::internal::CaptureStderr();
    mju_warning("pivot test warning");
    const std::string log = ::testing::internal::GetCapturedStderr();
    EXPECT_NE(log.find("MuJoCo warning: pivot test warning"), std::string::npos) << log;
    try {
      mju_error("pivot test error");
      ADD_FAILURE() << "mju_error returned";
    } catch (const SimError& e) {
      EXPECT_NE(std::string(e.what()).find("pivot test error"), std::string::npos);
    }
  }
  EXPECT_FALSE(fs::exists(dir / "MUJOCO_LOG.TXT"));
  fs::current_path(before);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace pivot::sim
