#include <pivot/servo/view_graph.hpp>

#include "synthetic_frames.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace pivot::servo {
namespace {
namespace fs = std::filesystem;

View makeView(const vision::HomographyEstimator& estimator, std::uint64_t seed) {
  View v;
  v.image = test::texture(320, seed)(cv::Rect(0, 0, 320, 240)).clone();
  v.K << 300, 0, 160, 0, 300, 120, 0, 0, 1;
  v.features = estimator.describe(v.image);
  v.joint_positions = Eigen::VectorXd::Constant(7, 0.1 * static_cast<double>(seed));
  v.capture_time_s = static_cast<double>(seed);
  return v;
}

fs::path freshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("pivot_test_" + name);
  fs::remove_all(dir);
  return dir;
}

TEST(ViewGraph, DijkstraAtConstantCost) {
  vision::HomographyEstimator estimator;
  ViewGraph g;
  for (int k = 0; k < 5; ++k) EXPECT_EQ(g.addView(makeView(estimator, 1 + static_cast<std::uint64_t>(k))), k);
  // chain 0-1-2-3 and a shortcut 0-3; 4 isolated
  EXPECT_TRUE(g.addEdge(0, 1));
  EXPECT_TRUE(g.addEdge(1, 2));
  EXPECT_TRUE(g.addEdge(2, 3));
  EXPECT_TRUE(g.addEdge(3, 0, 40));
  EXPECT_FALSE(g.addEdge(0, 3));  // exists
  EXPECT_FALSE(g.addEdge(2, 2));
  EXPECT_FALSE(g.addEdge(0, 9));
  EXPECT_EQ(g.shortestPath(1, 3).size(), 3u);  // 1-0-3 or 1-2-3: two edges either way
  EXPECT_EQ(g.shortestPath(0, 3), (std::vector<int>{0, 3}));
  EXPECT_EQ(g.shortestPath(2, 2), (std::vector<int>{2}));
  EXPECT_TRUE(g.shortestPath(0, 4).empty());
  EXPECT_TRUE(g.shortestPath(0, 7).empty());
  EXPECT_FALSE(g.addEdge(1, 4, 0, 0.0));  // costs must be positive
  // A costly (unverified) shortcut is avoided while a cheaper path exists.
  EXPECT_TRUE(g.addEdge(1, 4, 0, 100.0));
  EXPECT_TRUE(g.addEdge(3, 4, 30, 1.0));
  EXPECT_EQ(g.shortestPath(1, 4), (std::vector<int>{1, 0, 3, 4}));
  EXPECT_THROW(g.view(7), GraphError);
}

TEST(ViewGraph, SaveLoadRoundTrip) {
  vision::HomographyEstimator estimator;
  ViewGraph g;
  g.addView(makeView(estimator, 1));
  g.addView(makeView(estimator, 2));
  g.addView(makeView(estimator, 3));
  g.addEdge(0, 1, 55);
  g.addEdge(1, 2, 0, 100.0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() << 0.1, 0.2, 0.3;
  ASSERT_TRUE(g.setGroundTruth(2, T, T.inverse()));
  View with_phase = makeView(estimator, 4);
  with_phase.breathing_phase_rad = 2.25;  // captured with a ventilator signal
  g.addView(std::move(with_phase));
  const fs::path dir = freshDir("roundtrip");
  g.save(dir.string());
  const ViewGraph h = ViewGraph::load(dir.string(), estimator);
  ASSERT_EQ(h.numViews(), 4);
  ASSERT_EQ(h.edges().size(), 2u);
  ASSERT_TRUE(h.view(3).breathing_phase_rad.has_value());
  EXPECT_EQ(*h.view(3).breathing_phase_rad, 2.25);
  EXPECT_FALSE(h.view(0).breathing_phase_rad.has_value());
  EXPECT_EQ(h.edges()[0].inliers, 55);
  EXPECT_EQ(h.edges()[1].cost, 100.0);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(cv::norm(g.view(k).image, h.view(k).image, cv::NORM_INF), 0.0);  // PNG is lossless
    EXPECT_TRUE(g.view(k).K.isApprox(h.view(k).K));
    EXPECT_TRUE(g.view(k).joint_positions.isApprox(h.view(k).joint_positions));
    EXPECT_EQ(h.view(k).features.keypoints.size(), g.view(k).features.keypoints.size());
  }
  ASSERT_TRUE(h.view(2).ground_truth_camera_world.has_value());
  EXPECT_TRUE(h.view(2).ground_truth_camera_world->isApprox(T));
  EXPECT_FALSE(h.view(0).ground_truth_camera_world.has_value());
  EXPECT_EQ(h.shortestPath(0, 2), (std::vector<int>{0, 1, 2}));
}

TEST(ViewGraph, InterruptedSaveLeavesPreviousGraphLoadable) {
  vision::HomographyEstimator estimator;
  ViewGraph g;
  g.addView(makeView(estimator, 1));
  g.addView(makeView(estimator, 2));
  g.addEdge(0, 1);
  const fs::path dir = freshDir("interrupted");
  g.save(dir.string());

  // A bigger graph whose save is interrupted just before its commit point: the temporary index cannot
  // be written (a directory is in the way), after all new images were written.
  ViewGraph bigger = g;
  bigger.addView(makeView(estimator, 3));
  bigger.addEdge(1, 2);
  fs::create_directory(dir / "graph.json.tmp");
  EXPECT_THROW(bigger.save(dir.string()), GraphError);
  fs::remove(dir / "graph.json.tmp");

  const ViewGraph loaded = ViewGraph::load(dir.string(), estimator);
  EXPECT_EQ(loaded.numViews(), 2);
  EXPECT_EQ(loaded.edges().size(), 1u);
  // And a later save succeeds and cleans up the orphaned images.
  bigger.save(dir.string());
  EXPECT_EQ(ViewGraph::load(dir.string(), estimator).numViews(), 3);
  int pngs = 0;
  for (const auto& e : fs::directory_iterator(dir)) pngs += e.path().extension() == ".png";
  EXPECT_EQ(pngs, 3);
}

TEST(ViewGraph, CorruptFoldersAreRefused) {
  vision::HomographyEstimator estimator;
  EXPECT_THROW(ViewGraph::load(freshDir("missing").string(), estimator), GraphError);

  ViewGraph g;
  g.addView(makeView(estimator, 1));
  g.addView(makeView(estimator, 2));
  g.addEdge(0, 1);
  const fs::path dir = freshDir("corrupt");
  g.save(dir.string());
  const auto write = [&](const std::string& name, const std::string& text) { std::ofstream(dir / name) << text; };

  // Truncated JSON.
  std::ifstream in(dir / "graph.json");
  const std::string good((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  write("graph.json", good.substr(0, good.size() / 2));
  EXPECT_THROW(ViewGraph::load(dir.string(), estimator), GraphError);
  // Wrong format tag.
  write("graph.json", R"({"format": "something-else", "version": 1, "views": [], "edges": []})");
  EXPECT_THROW(ViewGraph::load(dir.string(), estimator), GraphError);
  // An edge to a missing view.
  write("graph.json", R"({"format": "pivot-view-graph", "version": 1, "views": [], "edges": [{"a": 0, "b": 1}]})");
  EXPECT_THROW(ViewGraph::load(dir.string(), estimator), GraphError);
  // A corrupt image.
  write("graph.json", good);
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() == ".png") {
      std::ofstream(e.path(), std::ios::trunc) << "not a png";
      break;
    }
  }
  try {
    ViewGraph::load(dir.string(), estimator);
    ADD_FAILURE() << "corrupt image accepted";
  } catch (const GraphError& e) {
    EXPECT_NE(std::string(e.what()).find("missing or corrupt"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pivot::servo
