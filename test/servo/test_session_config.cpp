// The servo's parameters as configuration (servo/session_config.hpp): every key reaches its field, bad
// input is refused with the parameter's name and changes nothing, and the YAML round-trips.
#include <pivot/servo/session_config.hpp>

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace pivot::servo {
namespace {

std::string errorOf(SessionParams& p, const std::string& assignment) {
  try {
    applySessionParamOverride(p, assignment);
  } catch (const SessionConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(SessionConfig, OverridesReachTheirFields) {
  SessionParams p;
  applySessionParamOverride(p, "mpd_final_px=1.2");
  applySessionParamOverride(p, "final_confirm_frames=7");
  applySessionParamOverride(p, "trocar_following=true");
  applySessionParamOverride(p, "trocar_follower.dead_band_n=0.05");
  applySessionParamOverride(p, "trocar_follower.filter_time_constant_s=0.2");
  applySessionParamOverride(p, "breathing_compensation.enabled=on");
  applySessionParamOverride(p, "breathing_compensation.harmonics=3");
  applySessionParamOverride(p, "controller.projection=Pa");
  applySessionParamOverride(p, "controller.Kp=1,2,3,4,5,6,7");
  applySessionParamOverride(p, "task_gain_scale=0.1,0.2,0.3,0.4,0.5,0.6");
  applySessionParamOverride(p, "homography.detector=orb");
  applySessionParamOverride(p, "homography.max_features=800");
  applySessionParamOverride(p, "homography.use_magsac=false");
  applySessionParamOverride(p, "preprocess.margin_px=12.5");
  applySessionParamOverride(p, "preprocess.undistort=false");
  EXPECT_DOUBLE_EQ(p.mpd_final_px, 1.2);
  EXPECT_EQ(p.final_confirm_frames, 7);
  EXPECT_TRUE(p.trocar_following);
  EXPECT_DOUBLE_EQ(p.trocar_follower.dead_band_n, 0.05);
  EXPECT_DOUBLE_EQ(p.trocar_follower.filter_time_constant_s, 0.2);
  EXPECT_TRUE(p.breathing_compensation.enabled);
  EXPECT_EQ(p.breathing_compensation.harmonics, 3);
  EXPECT_EQ(p.controller.projection, control::Projection::Pa);
  for (int i = 0; i < 7; ++i) EXPECT_DOUBLE_EQ(p.controller.Kp[i], i + 1.0);
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(p.task_gain_scale[i], 0.1 * (i + 1));
  EXPECT_EQ(p.homography.detector, vision::Detector::Orb);
  EXPECT_EQ(p.homography.max_features, 800);
  EXPECT_FALSE(p.homography.use_magsac);
  EXPECT_DOUBLE_EQ(p.preprocess.margin_px, 12.5);
  EXPECT_FALSE(p.preprocess.undistort);
  // Everything else keeps its default.
  const SessionParams d;
  EXPECT_DOUBLE_EQ(p.mpd_intermediate_px, d.mpd_intermediate_px);
  EXPECT_DOUBLE_EQ(p.trocar_follower.admittance_m_per_n_s, d.trocar_follower.admittance_m_per_n_s);
  EXPECT_EQ(p.controller.Ki, d.controller.Ki);
  EXPECT_DOUBLE_EQ(p.homography.ratio, d.homography.ratio);
  EXPECT_DOUBLE_EQ(p.preprocess.alpha, d.preprocess.alpha);
  EXPECT_EQ(p.preprocess.output_size, d.preprocess.output_size);
}

TEST(SessionConfig, BadInputIsRefusedByNameAndChangesNothing) {
  SessionParams p;
  applySessionParamOverride(p, "trocar_follower.dead_band_n=0.1");
  const std::string before = toYaml(p);
  EXPECT_NE(errorOf(p, "nope=1").find("unknown field 'nope'"), std::string::npos);
  EXPECT_NE(errorOf(p, "trocar_follower.nope=1").find("unknown field 'trocar_follower.nope'"), std::string::npos);
  EXPECT_NE(errorOf(p, "mpd_final_px").find("is not field=value"), std::string::npos);
  EXPECT_NE(errorOf(p, "mpd_final_px=abc").find("mpd_final_px = 'abc' is not a number"), std::string::npos);
  EXPECT_NE(errorOf(p, "mpd_final_px=nan").find("is not a number"), std::string::npos);
  EXPECT_NE(errorOf(p, "trocar_follower.dead_band_n=-1").find("trocar_follower.dead_band_n = -1 is outside"), std::string::npos);
  EXPECT_NE(errorOf(p, "final_confirm_frames=2.5").find("must be an integer"), std::string::npos);
  EXPECT_NE(errorOf(p, "trocar_following=maybe").find("is not true/false"), std::string::npos);
  EXPECT_NE(errorOf(p, "controller.projection=Pc").find("is not one of Pa, Pb"), std::string::npos);
  EXPECT_NE(errorOf(p, "controller.Kp=1,2").find("controller.Kp needs 7 values, got 2"), std::string::npos);
  EXPECT_NE(errorOf(p, "controller.Kp=1,2,3,4,5,6,x").find("is not a number"), std::string::npos);
  EXPECT_NE(errorOf(p, "homography.detector=surf").find("is not one of sift, orb, akaze"), std::string::npos);
  EXPECT_NE(errorOf(p, "homography.max_features=3").find("homography.max_features = 3 is outside"), std::string::npos);
  EXPECT_NE(errorOf(p, "preprocess.alpha=2").find("preprocess.alpha = 2 is outside"), std::string::npos);
  EXPECT_NE(errorOf(p, "preprocess.output_size=640").find("unknown field 'preprocess.output_size'"), std::string::npos);
  // In range alone but inconsistent with the rest: the session's own checks.
  EXPECT_NE(errorOf(p, "mpd_intermediate_px=1").find("mpd_intermediate_px must be >= mpd_final_px"), std::string::npos);
  EXPECT_NE(errorOf(p, "abort_after_s=0.1").find("abort_after_s must be >= hold_after_s"), std::string::npos);
  EXPECT_EQ(toYaml(p), before);
}

TEST(SessionConfig, YamlRoundTripsAndIsAllOrNothing) {
  SessionParams p;
  applySessionParamsYaml(p, R"(
mpd_final_px: 1.1
trocar_following: true
controller:
  Kd: [0.1, 0.1, 0.1, 0.1, 0, 0, 0]
  projection: Pa
trocar_follower:
  dead_band_n: 0.08
breathing_compensation:
  enabled: true
  gate_fraction: 0.3
homography:
  detector: akaze
  min_inliers: 20
preprocess:
  margin_px: 8
)");
  EXPECT_DOUBLE_EQ(p.mpd_final_px, 1.1);
  EXPECT_TRUE(p.trocar_following);
  EXPECT_DOUBLE_EQ(p.controller.Kd[0], 0.1);
  EXPECT_EQ(p.controller.projection, control::Projection::Pa);
  EXPECT_DOUBLE_EQ(p.trocar_follower.dead_band_n, 0.08);
  EXPECT_DOUBLE_EQ(p.breathing_compensation.gate_fraction, 0.3);
  EXPECT_EQ(p.homography.detector, vision::Detector::Akaze);
  EXPECT_EQ(p.homography.min_inliers, 20);
  EXPECT_DOUBLE_EQ(p.preprocess.margin_px, 8.0);

  // toYaml loads back to the same values, for every key it lists.
  SessionParams q;
  applySessionParamsYaml(q, toYaml(p));
  EXPECT_EQ(toYaml(q), toYaml(p));
  const std::string text = toYaml(p);
  for (const std::string& name : sessionParamNames()) {
    const std::string key = name.substr(name.find('.') == std::string::npos ? 0 : name.find('.') + 1);
    EXPECT_NE(text.find(key + ":"), std::string::npos) << name;
  }

  // A file with one bad entry among good ones changes nothing.
  const std::string before = toYaml(p);
  auto refused = [&](const std::string& yaml, const std::string& expected) {
    try {
      applySessionParamsYaml(p, yaml);
      ADD_FAILURE() << "accepted: " << yaml;
    } catch (const SessionConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
    EXPECT_EQ(toYaml(p), before);
  };
  refused("mpd_final_px: 1.3\ntrocar_follower:\n  dead_band_n: 99\n", "trocar_follower.dead_band_n = 99 is outside");
  refused("controller:\n  Kp: [1, 2]\n", "controller.Kp needs 7 values");
  refused("controller:\n  damping: [1, 2]\n", "controller.damping must be a single value");
  refused("[1, 2]", "the YAML must be a map");
  refused("mpd_final_px: [1.3", "not valid YAML");
  refused("breathing_compensation:\n  nope: 1\n", "unknown field 'breathing_compensation.nope'");
}

TEST(SessionConfig, FilesNameTheirPath) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "pivot_test_session_config";
  std::filesystem::create_directories(dir);
  const std::filesystem::path good = dir / "servo.yaml", bad = dir / "bad.yaml";
  std::ofstream(good) << "trocar_follower:\n  dead_band_n: 0.05\n";
  std::ofstream(bad) << "trocar_follower:\n  dead_band_n: x\n";
  SessionParams p;
  applySessionParamsFile(p, good.string());
  EXPECT_DOUBLE_EQ(p.trocar_follower.dead_band_n, 0.05);
  try {
    applySessionParamsFile(p, bad.string());
    ADD_FAILURE();
  } catch (const SessionConfigError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(bad.string() + ": ", 0), 0u) << e.what();
  }
  EXPECT_THROW(applySessionParamsFile(p, (dir / "missing.yaml").string()), SessionConfigError);
  EXPECT_DOUBLE_EQ(p.trocar_follower.dead_band_n, 0.05);
  std::filesystem::remove_all(dir);
}

TEST(SessionConfig, ValidateSessionParamsNamesTheFirstProblem) {
  SessionParams p;
  EXPECT_EQ(validateSessionParams(p), "");
  p.controller.damping = -1;
  EXPECT_EQ(validateSessionParams(p).rfind("controller.", 0), 0u);
  p = {};
  p.trocar_follower.dead_band_n = -1;
  EXPECT_EQ(validateSessionParams(p).rfind("trocar_follower.", 0), 0u);
  p = {};
  p.breathing_compensation.harmonics = 4;
  EXPECT_NE(validateSessionParams(p).find("breathing compensation"), std::string::npos);
  p = {};
  p.hold_after_s = 0;
  EXPECT_EQ(validateSessionParams(p), "hold_after_s must be > 0");
}

}  // namespace
}  // namespace pivot::servo
