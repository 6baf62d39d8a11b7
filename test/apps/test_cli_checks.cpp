// The `pivot` command line under careless input (issue 14), each test named after what the earlier code
// did: the real binary is run on files this test writes into a temp folder.
#include "test_data.hpp"

#include "cli_run.hpp"

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>

namespace {

namespace fs = std::filesystem;

using pivot::test::CliRun;
using pivot::test::pivot;

class CliChecks : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() / ("pivot-cli-checks-" + std::to_string(::getpid()) + "-" +
                                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  void TearDown() override { fs::remove_all(dir); }
  std::string path(const std::string& name) const { return (dir / name).string(); }
  /// An ASCII PGM of @p width × @p height with a gradient.
  std::string pgm(const std::string& name, int width, int height) const {
    std::ofstream out(path(name));
    out << "P2\n" << width << " " << height << "\n255\n";
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) out << (x * 7 + y * 3) % 256 << " ";
    return path(name);
  }
  std::string camera(const std::string& name, int width, int height) const {
    std::ofstream(path(name)) << "image_width: " << width << "\nimage_height: " << height
                              << "\ncamera_name: t\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [80, 0, " << width / 2
                              << ", 0, 80, " << height / 2
                              << ", 0, 0, 1]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n"
                                 "  data: [0, 0, 0, 0, 0]\n";
    return path(name);
  }
  fs::path dir;
};

// Why: "The CLI decodes a 20000×20000 image before any check (81–300 s, up to 15.7 GB)". The file here is
// a PNG header saying 20000 × 20000 with no pixel data: refused from its header, with the limit named.
TEST_F(CliChecks, HugeImageIsRefusedFromItsHeader) {
  const unsigned char png[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R',
                               0, 0, 0x4e, 0x20, 0, 0, 0x4e, 0x20, 8, 2, 0, 0, 0, 0, 0, 0, 0};
  std::ofstream(path("huge.png"), std::ios::binary).write(reinterpret_cast<const char*>(png), sizeof png);
  for (const std::string& command : {"circle " + path("huge.png"), "homography " + path("huge.png") + " " + path("huge.png"),
                                     "preprocess --camera " + camera("c.yaml", 96, 64) + " " + path("huge.png") + " --out " + path("o.png")}) {
    const CliRun run = pivot(command);
    EXPECT_NE(run.exit_code, 0) << command;
    EXPECT_NE(run.output.find("20000x20000"), std::string::npos) << command << "\n" << run.output;
    EXPECT_NE(run.output.find("--max-pixels"), std::string::npos) << run.output;
  }
  // Raising the limit lets it through to the decoder (which then finds no pixel data).
  const CliRun raised = pivot("circle --max-pixels 5e8 " + path("huge.png"));
  EXPECT_EQ(raised.output.find("over the limit"), std::string::npos) << raised.output;
  EXPECT_NE(raised.exit_code, 0);
}

// Why: "`--phantom-rotation nan`, `--vision-latency nan`, `--duration nan` are accepted".
TEST_F(CliChecks, NonFiniteNumbersAreRefusedNamingTheOption) {
  for (const auto& [command, option] : std::vector<std::pair<std::string, std::string>>{
           {"sim-render --out " + path("x.png") + " --phantom-rotation nan", "--phantom-rotation"},
           {"sim-render --out " + path("x.png") + " --pan inf", "--pan"},
           {"sim-render --out " + path("x.png") + " --instruments 0.01 nan", "--instruments"},
           {"scenario any-to-any --vision-latency nan", "--vision-latency"},
           {"scenario any-to-any --mpd-final nan", "--mpd-final"},
           {"scenario any-to-any --mpd-final 7", "--mpd-final"},  // above the intermediate vertices' 5 px
           {"gui --duration nan", "--duration"},
           {"gui-load --seconds nan", "--seconds"},
           {"calibrate --images " + path("*.pgm") + " --square nan --out " + path("c.yaml"), "--square"},
           {"preprocess --camera a.yaml a.png --out b.png --margin nan", "--margin"},
           {"homography a.png b.png --threshold nan", "--threshold"}}) {
    const CliRun run = pivot(command);
    EXPECT_NE(run.exit_code, 0) << command;
    EXPECT_NE(run.output.find(option), std::string::npos) << command << "\n" << run.output;
  }
}

// The servo's parameters (--servo FILE, --servo-set KEY=VALUE) on every command that runs a servo: a bad
// name, value or file is an error naming it before anything runs (gui and run would otherwise start a
// simulator or wait for an arm); the effective parameters print back as YAML.
TEST_F(CliChecks, ServoParametersAreCheckedBeforeAnythingRuns) {
  std::ofstream(path("servo.yaml")) << "trocar_follower:\n  dead_band_n: 0.05\nmpd_final_px: 1.2\n";
  std::ofstream(path("bad.yaml")) << "trocar_follower:\n  dead_band: 0.05\n";
  const CliRun printed = pivot("scenario any-to-any --trocar-following --servo " + path("servo.yaml") +
                               " --servo-set breathing_compensation.gate_fraction=0.3 --print-servo-params");
  EXPECT_EQ(printed.exit_code, 0) << printed.output;
  for (const char* line : {"trocar_following: true", "  dead_band_n: 0.05", "mpd_final_px: 1.2", "  gate_fraction: 0.3"}) {
    EXPECT_NE(printed.output.find(line), std::string::npos) << line << "\n" << printed.output;
  }
  for (const auto& [command, message] : std::vector<std::pair<std::string, std::string>>{
           {"scenario any-to-any --servo-set trocar_follower.dead_band=1", "unknown field 'trocar_follower.dead_band'"},
           {"scenario any-to-any --servo-set mpd_final_px=x", "mpd_final_px = 'x' is not a number"},
           {"scenario any-to-any --servo " + path("bad.yaml"), path("bad.yaml") + ": servo parameters: unknown field"},
           {"scenario any-to-any --servo " + path("missing.yaml"), "--servo"},
           {"evaluate --trials 1 --out " + path("ev") + " --servo-set controller.Kp=1", "controller.Kp needs 7 values"},
           {"gui --port 0 --servo-set mpd_intermediate_px=0.5", "mpd_intermediate_px must be >= mpd_final_px"},
           {"run --robot lbr --camera ros2 --wait 0.2 --servo-set abort_after_s=0.1", "abort_after_s must be >= hold_after_s"}}) {
    if (command.rfind("run ", 0) == 0 && pivot("run --help").exit_code != 0) continue;  // a build without DDS has no `run`
    const CliRun run = pivot(command);
    EXPECT_NE(run.exit_code, 0) << command;
    EXPECT_NE(run.output.find(message), std::string::npos) << command << "\n" << run.output;
  }
  EXPECT_FALSE(fs::exists(path("ev/trials")));  // evaluate refused before making its folder
}

// Why: "`sim-render --save-mjcf missing/dir/x` exits 0 having written nothing".
TEST_F(CliChecks, SaveToAMissingFolderFails) {
  const CliRun run = pivot("sim-render --out " + path("frame.png") + " --save-mjcf " + path("missing/dir/x.xml"));
  EXPECT_NE(run.exit_code, 0);
  EXPECT_NE(run.output.find("--save-mjcf"), std::string::npos) << run.output;
  EXPECT_FALSE(fs::exists(path("frame.png")));
  const CliRun out = pivot("preprocess --camera " + camera("c.yaml", 96, 64) + " " + pgm("a.pgm", 96, 64) + " --out " + path("no/such/o.png"));
  EXPECT_NE(out.exit_code, 0);
  EXPECT_NE(out.output.find("--out"), std::string::npos) << out.output;
}

// Why: "`calibrate` on a set whose first image has another size reports "no pattern" on every valid board".
TEST_F(CliChecks, CalibrateRefusesImagesOfMixedSizes) {
  pgm("a-0.pgm", 120, 90);
  pgm("a-1.pgm", 96, 64);
  const CliRun run = pivot("calibrate --images '" + path("a-*.pgm") + "' --square 0.025 --out " + path("cal.yaml"));
  EXPECT_NE(run.exit_code, 0);
  EXPECT_NE(run.output.find("mixed sizes"), std::string::npos) << run.output;
  EXPECT_FALSE(fs::exists(path("cal.yaml")));
}

// Why: "`homography --camera` with a calibration of another image size computes e_v/e_w with the wrong
// intrinsics, exit 0"; and preprocess with a camera file of another size.
TEST_F(CliChecks, CameraFileOfAnotherSizeIsAnError) {
  const std::string a = pgm("a.pgm", 120, 90), b = pgm("b.pgm", 120, 90);
  const CliRun homography = pivot("homography --camera " + camera("c.yaml", 320, 240) + " " + a + " " + b);
  EXPECT_NE(homography.exit_code, 0);
  EXPECT_NE(homography.output.find("320x240"), std::string::npos) << homography.output;
  EXPECT_NE(homography.output.find("120x90"), std::string::npos) << homography.output;
  const CliRun preprocess = pivot("preprocess --camera " + path("c.yaml") + " " + a + " --out " + path("o.png"));
  EXPECT_NE(preprocess.exit_code, 0);
  EXPECT_NE(preprocess.output.find("320x240"), std::string::npos) << preprocess.output;
}

// Why: "`preprocess` leaves its `--out` image behind when a later output fails". On a real frame (the
// Storz calibration set), with --out-camera naming a folder: neither output is left.
TEST_F(CliChecks, PreprocessLeavesNoOutputWhenALaterOneFails) {
  PIVOT_REQUIRE_DATA(data, "storz_straight_calibration");
  fs::create_directories(path("a-folder"));
  const CliRun run = pivot("preprocess --camera " + (data / "ost.yaml").string() + " " + (data / "left-0000.png").string() +
                        " --out " + path("processed.png") + " --out-camera " + path("a-folder"));
  EXPECT_NE(run.exit_code, 0) << run.output;
  EXPECT_FALSE(fs::exists(path("processed.png"))) << run.output;
  for (const auto& entry : fs::directory_iterator(dir)) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp-"), std::string::npos) << "temp file left: " << entry.path();
  }
  // The same with good outputs writes both.
  const CliRun good = pivot("preprocess --camera " + (data / "ost.yaml").string() + " " + (data / "left-0000.png").string() +
                         " --out " + path("processed.png") + " --out-camera " + path("processed.yaml"));
  EXPECT_EQ(good.exit_code, 0) << good.output;
  EXPECT_TRUE(fs::exists(path("processed.png")));
  EXPECT_TRUE(fs::exists(path("processed.yaml")));
}

}  // namespace
