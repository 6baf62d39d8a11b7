// The view graph's files under attack (issue 14): save never writes through a planted link, load checks
// every value of graph.json and refuses the graph whole, and a seeded mutation run of graph.json never
// crashes the loader. Each test names the failure of the earlier code it reproduces.
#include <pivot/robot/endoscope.hpp>
#include <pivot/servo/view_graph.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>

namespace pivot::servo {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

fs::path freshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("pivot-graph-files-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  return dir;
}

View makeView(const vision::HomographyEstimator& estimator, int seed) {
  View v;
  v.image = cv::Mat(60, 80, CV_8UC3);
  cv::RNG rng(static_cast<std::uint64_t>(seed));
  rng.fill(v.image, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(v.image, v.image, {5, 5}, 1.5);
  v.K << 100, 0, 40, 0, 100, 30, 0, 0, 1;
  v.joint_positions = Eigen::VectorXd::Constant(7, 0.1 * seed);
  v.features = estimator.describe(v.image);
  return v;
}

std::string readText(const fs::path& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class GraphFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    g.addView(makeView(estimator, 1));
    g.addView(makeView(estimator, 2));
    g.addEdge(0, 1, 40);
    dir = freshDir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    g.save(dir.string());
    good = json::parse(readText(dir / "graph.json"));
  }
  void TearDown() override { fs::remove_all(dir); }
  /// Writes @p doc as graph.json and expects load to refuse it with a message containing @p words.
  void expectRefused(const json& doc, const std::string& words, const GraphLimits& limits = {}) {
    std::ofstream(dir / "graph.json", std::ios::trunc) << doc.dump();
    try {
      ViewGraph::load(dir.string(), estimator, limits);
      ADD_FAILURE() << "accepted: " << doc.dump().substr(0, 400);
    } catch (const GraphError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  }

  vision::HomographyEstimator estimator;
  ViewGraph g;
  fs::path dir;
  json good;
};

// Why: "Graph save follows a symlink planted as graph.json.tmp and overwrites its target".
TEST_F(GraphFiles, SaveNeverWritesThroughAPlantedLink) {
  const fs::path victim = dir.parent_path() / ("pivot-graph-victim-" + std::to_string(::getpid()));
  std::ofstream(victim) << "precious";
  fs::create_symlink(victim, dir / "graph.json.tmp");
  g.save(dir.string());
  EXPECT_EQ(readText(victim), "precious");
  EXPECT_EQ(ViewGraph::load(dir.string(), estimator).numViews(), 2);
  // A link planted as graph.json itself is replaced, not written through.
  fs::remove(dir / "graph.json");
  fs::create_symlink(victim, dir / "graph.json");
  g.save(dir.string());
  EXPECT_EQ(readText(victim), "precious");
  EXPECT_FALSE(fs::is_symlink(dir / "graph.json"));
  fs::remove(victim);
}

// Why: "load accepts K = 1e308, joint vectors of any length, and integers that wrap at 2^32".
TEST_F(GraphFiles, LoadChecksEveryValue) {
  auto with = [&](auto change) {
    json doc = good;
    change(doc);
    return doc;
  };
  GraphLimits robot;
  robot.dof = 7;
  robot.q_min = Eigen::VectorXd::Constant(7, -1.0);
  robot.q_max = Eigen::VectorXd::Constant(7, 1.0);
  expectRefused(with([](json& d) { d["views"][0]["K"][0] = 1e308; }), "focal lengths");
  expectRefused(with([](json& d) { d["views"][0]["K"][4] = -100; }), "focal lengths");
  expectRefused(with([](json& d) { d["views"][0]["K"][8] = 2; }), "not a camera matrix");
  expectRefused(with([](json& d) { d["views"][0]["K"][2] = "40"; }), "not a number");
  expectRefused(with([](json& d) { d["views"][1]["joint_positions"] = json::array({0.1, 0.2}); }), "expected 7");
  expectRefused(with([](json& d) { d["views"][0]["joint_positions"] = json::array({0, 0, 0}); }), "expected 7", robot);
  expectRefused(with([](json& d) { d["views"][0]["joint_positions"][3] = 2.5; }), "outside its limits", robot);
  expectRefused(with([](json& d) { d["views"][0]["joint_positions"] = json::array(); }), "not a joint vector");
  expectRefused(with([](json& d) { d["views"][1]["id"] = 4294967297ULL; }), "out of range");  // wrapped to 1 before
  expectRefused(with([](json& d) { d["views"][0]["width"] = 4294967376ULL; }), "out of range");  // 80 + 2^32
  expectRefused(with([](json& d) { d["edges"][0]["b"] = 4294967297ULL; }), "out of range");
  expectRefused(with([](json& d) { d["edges"][0]["b"] = 5; }), "out of range");
  expectRefused(with([](json& d) { d["edges"][0]["inliers"] = -3; }), "out of range");
  expectRefused(with([](json& d) { d["edges"][0]["cost"] = 0; }), "cost");
  expectRefused(with([](json& d) { d["views"][0]["capture_time_s"] = -1; }), "negative");
  expectRefused(with([](json& d) { d["views"][0]["breathing_phase_rad"] = 6.3; }), "[0, 2π)");
  expectRefused(with([](json& d) { d["views"][1]["breathing_phase_rad"] = "1"; }), "not a number");
  expectRefused(with([](json& d) { d["views"][0]["ground_truth_camera_world"] = json::array({{2, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}); }), "rigid");
  expectRefused(with([](json& d) { d["views"][0]["image"] = ".hidden.png"; }), "outside the folder");
  expectRefused(with([](json& d) { d["views"] = json::object(); }), "not an array");
  expectRefused(json::array(), "not a JSON object");
  // pivot's own arm: 7 joints and its URDF limits.
  const GraphLimits lbr = GraphLimits::forRobot(robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope()));
  EXPECT_EQ(lbr.dof, 7);
  expectRefused(with([](json& d) { d["views"][0]["joint_positions"][0] = 3.2; }), "outside its limits", lbr);
  // The good file with the robot's limits loads.
  std::ofstream(dir / "graph.json", std::ios::trunc) << good.dump();
  EXPECT_EQ(ViewGraph::load(dir.string(), estimator, robot).numViews(), 2);
}

TEST_F(GraphFiles, ImageSizeIsCheckedInTheHeaderBeforeDecoding) {
  // A PNG whose header claims 100000 x 100000 is refused without decoding it.
  std::string png = readText(dir / good["views"][0]["image"].get<std::string>());
  png[16] = 0; png[17] = 1; png[18] = static_cast<char>(0x86); png[19] = static_cast<char>(0xA0);
  png[20] = 0; png[21] = 1; png[22] = static_cast<char>(0x86); png[23] = static_cast<char>(0xA0);
  std::ofstream(dir / good["views"][0]["image"].get<std::string>(), std::ios::binary | std::ios::trunc) << png;
  expectRefused(good, "does not have the size recorded");
}

// Seeded mutation of graph.json (seed 14): never a crash, always either a graph or a GraphError.
TEST_F(GraphFiles, MutatedIndexNeverCrashesTheLoader) {
  const std::string text = good.dump();
  std::mt19937 rng(14);
  const std::string alphabet = "0123456789-.eE,:[]{}\" natrufl";
  int loaded = 0, refused = 0;
  for (int i = 0; i < 300; ++i) {
    std::string s = text;
    for (int k = 1 + static_cast<int>(rng() % 3); k > 0; --k) {
      const std::size_t at = rng() % s.size();
      switch (rng() % 3) {
        case 0: s[at] = alphabet[rng() % alphabet.size()]; break;
        case 1: s.insert(at, 1, alphabet[rng() % alphabet.size()]); break;
        default: s.erase(at, 1 + rng() % 4); break;
      }
    }
    std::ofstream(dir / "graph.json", std::ios::trunc) << s;
    try {
      const ViewGraph h = ViewGraph::load(dir.string(), estimator);
      EXPECT_LE(h.numViews(), 2);
      ++loaded;
    } catch (const GraphError&) {
      ++refused;
    }
  }
  EXPECT_EQ(loaded + refused, 300);
  EXPECT_GT(refused, 0);
}

}  // namespace
}  // namespace pivot::servo
