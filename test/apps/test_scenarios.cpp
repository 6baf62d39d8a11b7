// The paper's clinical scenarios, closed loop in the simulator (seed 1, SIFT): the CI subset of
// `pivot scenario all`. The accuracy tests run in the `ideal` world, where the only errors are the
// controller's and the vision's own (the comparison); RealisticWorld* run the default `realistic` world
// (true arm ≠ model, FRI response, breathing, compliant wall, image effects) with the tolerances it allows.
#include "scenario.hpp"

#include <gtest/gtest.h>

#include <cstdio>

namespace pivot::scenario {
namespace {

Options ciOptions() {
  Options o;
  o.seed = 1;
  o.detector = "sift";
  o.conditions = "ideal";
  o.progress = [](const std::string& line) { std::fprintf(stderr, "  %s\n", line.c_str()); };
  return o;
}

void print(const Metrics& m) {
  std::fprintf(stderr, "%s", summaryTable({m}).c_str());
}

TEST(Scenario, AnyToAnyConvergesAccuratelyAboutTheTrocar) {
  const Metrics m = run(Kind::AnyToAny, ciOptions());
  print(m);
  EXPECT_TRUE(m.success) << m.failure;
  EXPECT_GE(m.path_length, 2);
  EXPECT_LT(m.rcm_max_mm, 1.0);
  EXPECT_GE(m.final_mpd_mean_px, 0.0);
  EXPECT_LT(m.final_mpd_mean_px, servo::SessionParams{}.mpd_final_px);
  EXPECT_LT(m.tip_deviation_mm, 1.0);
  EXPECT_EQ(m.limit_violations, 0);
}

TEST(Scenario, ToolMotionConverges) {
  const Metrics m = run(Kind::ToolMotion, ciOptions());
  print(m);
  EXPECT_TRUE(m.success) << m.failure;
  EXPECT_EQ(m.limit_violations, 0);
}

TEST(Scenario, RepositionClockwiseConverges) {
  const Metrics m = run(Kind::RepositionCw, ciOptions());
  print(m);
  EXPECT_TRUE(m.success) << m.failure;
  EXPECT_GT(m.camera_rotation_deg, 5.0);  // the servo really had to readjust the view
  EXPECT_EQ(m.limit_violations, 0);
}

// Any serial arm: the 6-joint UR5e (square composite Jacobian, no null space) carrying the same tilt scope,
// its world and start pose derived from its URDF, converges within the LBR's tolerances.
// In the default (realistic) world, with the tolerances of the LBR's realistic run below.
TEST(Scenario, AnyToAnyOnTheSixJointUr5e) {
  Options o = ciOptions();
  o.conditions = "realistic";
  o.urdf_path = std::string(PIVOT_TEST_MODELS_DIR) + "/ur5e_storz.urdf";
  const Metrics m = run(Kind::AnyToAny, o);
  print(m);
  EXPECT_TRUE(m.success) << m.failure;
  ASSERT_FALSE(m.samples.empty());
  EXPECT_EQ(m.samples.front().q.size(), 6);
  EXPECT_GE(m.path_length, 2);
  EXPECT_LT(m.rcm_max_mm, 3.0);
  EXPECT_GE(m.final_mpd_mean_px, 0.0);
  EXPECT_LT(m.final_mpd_mean_px, servo::SessionParams{}.mpd_final_px);
  EXPECT_LT(m.tip_deviation_mm, 3.0);
  EXPECT_EQ(m.limit_violations, 0);
}

// The default world: the servo converges through the errors of real hardware and a breathing patient. The
// true RCM deviation (true shaft to the true, moving port) and the tip deviation are bounded by the port's
// and organs' 2 mm breathing amplitude, which the fixed RCM of the paper does not follow.
TEST(Scenario, RealisticWorldAnyToAnyConverges) {
  Options o = ciOptions();
  o.conditions = "realistic";
  const Metrics m = run(Kind::AnyToAny, o);
  print(m);
  EXPECT_TRUE(m.success) << m.failure;
  EXPECT_EQ(m.limit_violations, 0);
  EXPECT_GE(m.final_mpd_mean_px, 0.0);
  EXPECT_LT(m.final_mpd_mean_px, servo::SessionParams{}.mpd_final_px);
  EXPECT_LT(m.rcm_max_mm, 3.0);
  EXPECT_LT(m.tip_deviation_mm, 3.0);
}

// Simulated time and seeds make a run repeatable to the bit: the same numbers on a slow and a fast machine.
TEST(Scenario, SameSeedGivesTheSameRun) {
  Options o = ciOptions();
  o.progress = nullptr;
  const Metrics a = run(Kind::RepositionTilt, o);
  const Metrics b = run(Kind::RepositionTilt, o);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  for (std::size_t k = 0; k < a.samples.size(); ++k) {
    ASSERT_EQ(a.samples[k].q, b.samples[k].q) << "sample " << k;
    ASSERT_EQ(a.samples[k].mpd_px, b.samples[k].mpd_px) << "sample " << k;
  }
  EXPECT_EQ(a.tip_deviation_mm, b.tip_deviation_mm);
  EXPECT_EQ(a.final_mpd_mean_px, b.final_mpd_mean_px);
}

// The session's gain scale is chosen for image latency: 0.2 s of image processing (frames skipped
// meanwhile; 6 camera periods, the default is one) still converges, only slower.
TEST(Scenario, AnyToAnyToleratesSixTimesTheImageLatency) {
  Options o = ciOptions();
  o.vision_latency_s = 0.2;
  const Metrics m = run(Kind::AnyToAny, o);
  print(m);
  EXPECT_TRUE(m.success) << m.failure;
  EXPECT_LT(m.tip_deviation_mm, 1.0);
  EXPECT_LT(m.rcm_max_mm, 1.0);
}

}  // namespace
}  // namespace pivot::scenario
