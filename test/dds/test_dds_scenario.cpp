// The clinical protocol over the wire: `pivot scenario any-to-any --dds` starts the simulator as
// `pivot sim-serve` in a child process and reaches it only through DDS (LBRState / LBRJointPositionCommand,
// sensor_msgs/Image + CameraInfo, the ground truth topic, scene controls), in wall-clock time, in the
// realistic world. It must converge and write the same metrics.json as the in-process run.
#include "dds_test_env.hpp"

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <spawn.h>
#include <sys/wait.h>

extern char** environ;

namespace pivot::dds {
namespace {

int runPivot(std::vector<std::string> args) {
  args.insert(args.begin(), PIVOT_EXECUTABLE);
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawn(&pid, PIVOT_EXECUTABLE, nullptr, nullptr, argv.data(), environ) != 0) return -1;
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(DdsScenario, AnyToAnyConvergesOverTheWireInTheRealisticWorld) {
  test::useLoopback();
  const std::filesystem::path out = std::filesystem::temp_directory_path() / ("pivot_dds_scenario_" + std::to_string(getpid()));
  std::filesystem::remove_all(out);
  const int rc = runPivot({"scenario", "any-to-any", "--dds", "--dds-domain", std::to_string(test::testDomainId()),
                           "--conditions", "realistic", "--seed", "1", "--no-figures", "--quiet", "--out", out.string()});
  std::ifstream in(out / "any-to-any" / "metrics.json");
  ASSERT_TRUE(in.good()) << "no metrics.json (exit status " << rc << ")";
  const nlohmann::json m = nlohmann::json::parse(in);
  std::cout << m.dump(2) << "\n";
  EXPECT_EQ(rc, 0);
  EXPECT_TRUE(m.at("success").get<bool>());
  EXPECT_EQ(m.at("conditions").get<std::string>(), "realistic");
  EXPECT_EQ(m.at("limit_violations").get<int>(), 0);
  // The paper's hardware bound on the RCM deviation (4.6 mm max), as it measured it (the model) and as the
  // truth is (true shaft to the breathing port), and a converged view.
  EXPECT_LT(m.at("rcm_deviation_mm").at("max").get<double>(), 4.6);
  EXPECT_LT(m.at("rcm_deviation_true_mm").at("max").get<double>(), 4.6);
  EXPECT_GT(m.at("wall_force_n").at("max").get<double>(), 0.0);  // the realistic wall is there
  EXPECT_LT(m.at("final_mpd_px").at("mean").get<double>(), 2.0);
  std::filesystem::remove_all(out);
}

}  // namespace
}  // namespace pivot::dds
