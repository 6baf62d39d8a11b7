// The paper's clinical scenarios, closed loop in the simulator (seed 1, SIFT): the CI subset of
// `pivot scenario all`. The accuracy tests run in the `ideal` world, where the only errors are the
// controller's and the vision's own (the comparison); RealisticWorld* run the default `realistic` world
// (true arm ≠ model, FRI response, breathing, compliant wall, image effects) with the tolerances it allows.
#include "scenario.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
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
  EXPECT_LT(m.rcm_true_max_mm, 1.0);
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
  // The return to the overview before the repositioning has its own time series (timeseries_return.csv), in no
  // metric: it ends at the overview, where the measured servo then starts.
  ASSERT_FALSE(m.earlier_samples.empty());
  ASSERT_FALSE(m.samples.empty());
  EXPECT_EQ(m.earlier_samples.back().target_vertex, m.samples.front().target_vertex);
  EXPECT_LT(m.earlier_samples.back().tip_deviation_m, 0.003);
  const std::string csv = timeseriesCsvText(m.earlier_samples);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), static_cast<std::ptrdiff_t>(m.earlier_samples.size() + 1));
}

// The divergence watchdog in closed loop (SessionParams::divergence_*, docs/method.md §divergence). Rendered with
// the bilinear texture filter, which aliases on the ideal world's unblurred texture (README §Conditions), the
// return of reposition-cw seed 1 starts on a wrong rotation estimate, and the servo turns the camera away from
// the view until no homography is found. By default (the abort off) the servo holds as soon as the homography is
// lost after a rising estimate; with the abort on (2 estimates) it stops about a second in; with neither (the
// rise threshold out of reach) it steers on for hold_after_s after the view is lost, the tip farther from it.
TEST(Scenario, AServoFollowingAWrongEstimateIsStoppedAsDiverging) {
  Options o = ciOptions();
  o.condition_overrides = {"image.texture_filter=bilinear"};
  const Metrics held = run(Kind::RepositionCw, o);  // the defaults
  print(held);
  EXPECT_FALSE(held.success);
  EXPECT_NE(held.failure.find(servo::describe(servo::Reason::HomographyLost)), std::string::npos) << held.failure;
  o.servo_overrides = {"divergence_frames=2"};
  const Metrics stopped = run(Kind::RepositionCw, o);
  print(stopped);
  EXPECT_FALSE(stopped.success);
  EXPECT_NE(stopped.failure.find(servo::describe(servo::Reason::Diverging)), std::string::npos) << stopped.failure;
  EXPECT_LT(stopped.execution_time_s, 2.0);
  o.servo_overrides = {"divergence_rise_px=1000"};
  const Metrics unwatched = run(Kind::RepositionCw, o);
  print(unwatched);
  EXPECT_FALSE(unwatched.success);
  std::fprintf(stderr, "tip from the view at the end: %.2f mm stopped, %.2f mm held at the loss, %.2f mm unwatched\n",
               stopped.tip_deviation_mm, held.tip_deviation_mm, unwatched.tip_deviation_mm);
  EXPECT_LT(stopped.tip_deviation_mm, held.tip_deviation_mm);
  EXPECT_LT(held.tip_deviation_mm, unwatched.tip_deviation_mm - 2.0);
  EXPECT_EQ(held.limit_violations, 0);
  EXPECT_EQ(stopped.limit_violations, 0);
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
  EXPECT_LT(m.rcm_true_max_mm, 3.0);
  EXPECT_GE(m.final_mpd_mean_px, 0.0);
  EXPECT_LT(m.final_mpd_mean_px, servo::SessionParams{}.mpd_final_px);
  EXPECT_LT(m.tip_deviation_mm, 3.0);
  EXPECT_EQ(m.limit_violations, 0);
}

// The default world: the servo converges through the errors of real hardware and a breathing patient, with
// the paper's fixed RCM and with trocar following (the same seeded run). The paper's RCM deviation (model
// shaft to the controller's x_trocar) and the true one (true shaft to the true, breathing port) are both
// reported; with the fixed RCM the true one is dominated by the port's 2 mm breathing, which trocar
// following tracks from the measured external torques: the true deviation and the wall force both fall.
// Breathing compensation from the ventilator's phase (docs/method.md §respiratory-compensation), in the same
// seeded run with trocar following, brings the camera back to where the view was captured: the tip deviation
// at the view's breathing phase falls below 0.5 mm, from 2.1 mm with the plain servo.
TEST(Scenario, RealisticWorldAnyToAnyTrocarFollowingAndBreathingCompensation) {
  Options o = ciOptions();
  o.conditions = "realistic";
  const Metrics fixed = run(Kind::AnyToAny, o);
  print(fixed);
  o.trocar_following = true;
  const Metrics following = run(Kind::AnyToAny, o);
  print(following);
  o.breathing_compensation = true;
  const Metrics compensated = run(Kind::AnyToAny, o);
  print(compensated);
  for (const Metrics* m : {&fixed, &following, &compensated}) {
    EXPECT_TRUE(m->success) << m->failure;
    EXPECT_EQ(m->limit_violations, 0);
    EXPECT_GE(m->final_mpd_mean_px, 0.0);
    EXPECT_LT(m->final_mpd_mean_px, 1.5);
    EXPECT_LT(m->rcm_true_max_mm, 3.0);
    EXPECT_LT(m->tip_deviation_mm, 3.0);
    // The tip deviation at the capture of the frame that completed convergence (docs/method.md
    // §periodic-convergence): measured, and of the size of the one 0.1 s later (no systematic latency error).
    EXPECT_GE(m->tip_deviation_image_mm, 0.0);
    EXPECT_LT(std::abs(m->tip_deviation_image_mm - m->tip_deviation_mm), 0.5);
    // Both RCM metrics measured, and they differ: the model's is not the truth.
    EXPECT_GT(m->rcm_true_mean_mm, 0.0);
    EXPECT_GT(m->wall_force_mean_n, 0.0);
    EXPECT_NE(m->rcm_mean_mm, m->rcm_true_mean_mm);
    // Convergence over a breath (docs/method.md §periodic-convergence): one 5 s period at 12 /min observed
    // after convergence, one analysed frame per 0.1 s of vision latency.
    EXPECT_DOUBLE_EQ(m->breath_period_s, 5.0);
    EXPECT_GE(m->final_mpd_breath_frames, 40);
    EXPECT_GE(m->final_mpd_breath_median_px, 0.0);
    EXPECT_GE(m->final_mpd_breath_max_px, m->final_mpd_breath_median_px);
    EXPECT_GE(m->tip_deviation_phase_mm, 0.0);  // the breath after convergence passed the view's phase
  }
  // The compensated servo converges later (fit, settling, gate: at least two breaths on the last view) and
  // closer to the view's pose at its phase of the breath. 0.1 s after convergence (tip_deviation_mm, tissue
  // frame) the organs are off their capture-phase position by up to the gate's edge (a fifth of the 2 mm
  // breathing) plus their motion over the image latency and 0.1 s (≤ 2.5 mm/s × 0.25 s at 12 /min): that
  // metric is bounded by it, not compared with the plain servo's (docs/method.md §respiratory-compensation).
  EXPECT_TRUE(compensated.breathing_compensation);
  EXPECT_FALSE(following.breathing_compensation);
  EXPECT_GT(compensated.execution_time_s, following.execution_time_s);
  EXPECT_LT(compensated.tip_deviation_phase_mm, 0.5);
  EXPECT_LT(compensated.tip_deviation_phase_mm, 0.5 * following.tip_deviation_phase_mm);
  EXPECT_LT(compensated.tip_deviation_mm, compensated.tip_deviation_phase_mm + 1.0);
  // … and to the compensation's stricter final threshold (BreathingCompensationParams::mpd_final_px, 1.0 px).
  EXPECT_LT(compensated.final_mpd_mean_px, 1.0);
  // With the fixed RCM the model sees almost no deviation while the truth is off by the breathing.
  EXPECT_LT(fixed.rcm_mean_mm, 0.5 * fixed.rcm_true_mean_mm);
  EXPECT_FALSE(fixed.trocar_following);
  EXPECT_TRUE(following.trocar_following);
  EXPECT_LT(following.rcm_true_mean_mm, 0.7 * fixed.rcm_true_mean_mm);
  EXPECT_LT(following.rcm_true_max_mm, fixed.rcm_true_max_mm);
  EXPECT_LT(following.wall_force_mean_n, 0.7 * fixed.wall_force_mean_n);
  EXPECT_LT(following.wall_force_max_n, fixed.wall_force_max_n);

  // metrics.json carries both metrics, the wall force, the conditions and the following flag.
  const std::string json = metricsJsonText(following);
  for (const char* key : {"\"rcm_deviation_mm\"", "\"rcm_deviation_true_mm\"", "\"wall_force_n\"", "\"conditions\": \"realistic\"",
                          "\"trocar_following\": true", "\"final_mpd_breath_px\"", "\"median\"", "\"tip_deviation_image_mm\"",
                          "\"tip_deviation_phase_mm\"", "\"breathing_compensation\": false"}) {
    EXPECT_NE(json.find(key), std::string::npos) << key << " missing from\n" << json;
  }
  // The time series: the follower's target moves and its force estimate is that of the wall (the truth's wall
  // force, within 0.1 N on average); with the fixed RCM the target stays and the follower estimates nothing.
  // The camera ends within 10 mrad of the view's orientation (rotation_deviation, ground truth).
  for (const Metrics* m : {&fixed, &following}) {
    ASSERT_FALSE(m->samples.empty());
    double moved = 0.0, estimate_error = 0.0;
    for (const Sample& s : m->samples) {
      moved = std::max(moved, (s.rcm_target - m->samples.front().rcm_target).norm());
      estimate_error += std::abs(s.lateral_force_estimate.norm() - s.wall_force_n) / static_cast<double>(m->samples.size());
      if (!m->trocar_following) {
        EXPECT_EQ(s.lateral_force_estimate, Eigen::Vector3d::Zero());
      }
    }
    if (m->trocar_following) {
      EXPECT_GT(moved, 1e-4);
      EXPECT_LT(estimate_error, 0.1);
    } else {
      EXPECT_EQ(moved, 0.0);
    }
    EXPECT_GT(m->samples.back().port.norm(), 0.0);
    EXPECT_LT(m->samples.back().rotation_deviation.norm(), 0.01);
    // Each row's MPD is from a frame captured at least the image latency earlier (applied then), and at most the
    // latency, the wait for the next frame and its latency earlier (the next result not applied yet); 5 ms for
    // the control step.
    const double period = 1.0 / sim::Options{}.camera_rate_hz;
    int with_mpd = 0;
    for (const Sample& s : m->samples) {
      if (s.mpd_px < 0) {
        EXPECT_EQ(s.mpd_frame_age_s, -1.0);
        continue;
      }
      ++with_mpd;
      EXPECT_GE(s.mpd_frame_age_s, o.vision_latency_s - 1e-9) << "at " << s.time_s;
      EXPECT_LE(s.mpd_frame_age_s, 2 * o.vision_latency_s + period + 0.005 + 1e-9) << "at " << s.time_s;
    }
    EXPECT_GT(with_mpd, 100);
    const std::string csv = timeseriesCsvText(m->samples);
    EXPECT_EQ(static_cast<std::size_t>(std::count(csv.begin(), csv.end(), '\n')), m->samples.size() + 1);
    const std::string header = csv.substr(0, csv.find('\n'));
    for (const char* column : {"time_s,", ",tip_deviation_mm,", ",rotation_deviation_z_mrad,", ",rcm_target_x,", ",port_z,",
                               ",lateral_force_estimate_z", ",mpd_frame_age_s"}) {
      EXPECT_NE(header.find(column), std::string::npos) << column << " missing from " << header;
    }
  }

  // The printed table shows both RCM deviations.
  const std::string table = summaryTable({following});
  EXPECT_NE(table.find("RCM dev. (model, paper)"), std::string::npos);
  EXPECT_NE(table.find("RCM dev. (true)"), std::string::npos);
}

// Simulated time and seeds make a run repeatable to the bit: the same numbers on a slow and a fast machine.
TEST(Scenario, SameSeedGivesTheSameRun) {
  Options o = ciOptions();
  o.progress = nullptr;
  {  // every frame analysed, three in flight: each frame is analysed for the goal of its hand-off
    Options every = o;
    every.vision_pipeline_depth = 0;
    const Metrics a = run(Kind::RepositionTilt, every), b = run(Kind::RepositionTilt, every);
    EXPECT_TRUE(a.success) << a.failure;
    ASSERT_EQ(a.samples.size(), b.samples.size());
    for (std::size_t k = 0; k < a.samples.size(); ++k) {
      ASSERT_EQ(a.samples[k].q, b.samples[k].q) << "every frame, sample " << k;
      ASSERT_EQ(a.samples[k].mpd_px, b.samples[k].mpd_px) << "every frame, sample " << k;
    }
  }
  const Metrics a = run(Kind::RepositionTilt, o);
  const Metrics b = run(Kind::RepositionTilt, o);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  for (std::size_t k = 0; k < a.samples.size(); ++k) {
    ASSERT_EQ(a.samples[k].q, b.samples[k].q) << "sample " << k;
    ASSERT_EQ(a.samples[k].mpd_px, b.samples[k].mpd_px) << "sample " << k;
  }
  EXPECT_EQ(a.tip_deviation_mm, b.tip_deviation_mm);
  EXPECT_EQ(a.final_mpd_mean_px, b.final_mpd_mean_px);
  // Without breathing (the ideal world) there is no breath to observe: the paper's final MPD alone.
  EXPECT_EQ(a.breath_period_s, 0.0);
  EXPECT_EQ(a.final_mpd_breath_frames, 0);
  EXPECT_EQ(a.final_mpd_breath_median_px, -1.0);
  EXPECT_NE(metricsJsonText(a).find("\"median\": null"), std::string::npos);
}

// The session's gain scale is chosen for image latency: 0.2 s of image processing (frames skipped
// meanwhile; 6 camera periods, the default is one) still converges, only slower.
TEST(Scenario, AnyToAnyToleratesThreeTimesTheImageLatency) {  // 0.2 s against the default 2/30 s
  Options o = ciOptions();
  o.vision_latency_s = 0.2;
  const Metrics m = run(Kind::AnyToAny, o);
  print(m);
  EXPECT_TRUE(m.success) << m.failure;
  EXPECT_LT(m.tip_deviation_mm, 1.0);
  EXPECT_LT(m.rcm_max_mm, 1.0);
  EXPECT_LT(m.rcm_true_max_mm, 1.0);
}

}  // namespace
}  // namespace pivot::scenario
