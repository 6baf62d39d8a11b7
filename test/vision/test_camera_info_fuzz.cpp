// The camera_info YAML reader under bad input (issue 14): every value range-checked with the reason, and
// a seeded mutation run (seed 14) over the real calibrations in models/ that never crashes — each
// mutant either parses into a valid camera or is refused with CameraInfoError.
#include <pivot/vision/camera_model.hpp>

#include <gtest/gtest.h>

#include <fstream>
#include <random>
#include <sstream>

namespace pivot::vision {
namespace {

std::string modelText(const std::string& name) {
  std::ifstream in(std::string(PIVOT_TEST_MODELS_DIR) + "/" + name);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

void expectRefused(const std::string& text, const std::string& words) {
  try {
    parseCameraInfo(text);
    ADD_FAILURE() << "accepted a camera_info with " << words;
  } catch (const CameraInfoError& e) {
    EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
  }
}

TEST(CameraInfoChecks, OutOfRangeValuesAreRefusedWithTheReason) {
  const std::string good = modelText("storz_tilt_endoscope_camera.yaml");
  ASSERT_FALSE(good.empty());
  EXPECT_NO_THROW(parseCameraInfo(good));
  expectRefused(replaced(good, "data: [1023.50924,", "data: [1e308,"), "focal lengths");
  expectRefused(replaced(good, "image_width: 1000", "image_width: 100000"), "over 16384");
  expectRefused(replaced(good, "image_width: 1000", "image_width: 4294967296"), "bad value");
  expectRefused(replaced(good, "0.0, 1030.38833", "5.0, 1030.38833"), "upper triangular");
  expectRefused(replaced(good, "503.74181", "90000"), "principal point");
  expectRefused(replaced(good, "data: [-0.555590,", "data: [-5e6,"), "distortion");
  expectRefused(replaced(good, "data: [1.0, 0.0, 0.0, 0.0, 1.0", "data: [2.0, 0.0, 0.0, 0.0, 1.0"), "rotation");
  expectRefused(replaced(good, "data: [-0.555590,", "data: [.nan,"), "not finite");
}

TEST(CameraInfoChecks, MutatedYamlNeverCrashesTheReader) {
  std::mt19937 rng(14);
  const std::string alphabet = "0123456789-.eE,:[]{}\n #&*!|>'\"abc";
  int parsed = 0, refused = 0;
  for (const char* name : {"storz_tilt_endoscope_camera.yaml", "storz_straight_endoscope_camera.yaml"}) {
    const std::string text = modelText(name);
    ASSERT_FALSE(text.empty()) << name;
    for (int i = 0; i < 1500; ++i) {
      std::string s = text;
      for (int k = 1 + static_cast<int>(rng() % 4); k > 0; --k) {
        const std::size_t at = rng() % s.size();
        switch (rng() % 4) {
          case 0: s[at] = alphabet[rng() % alphabet.size()]; break;
          case 1: s.insert(at, 1, alphabet[rng() % alphabet.size()]); break;
          case 2: s.erase(at, 1 + rng() % 6); break;
          default: s.insert(at, s.substr(rng() % s.size(), 1 + rng() % 20)); break;
        }
      }
      try {
        const CameraModel c = parseCameraInfo(s);
        EXPECT_TRUE(c.valid());
        EXPECT_LE(c.width, 16384);
        EXPECT_GT(c.K(0, 0), 0.0);
        ++parsed;
      } catch (const CameraInfoError&) {
        ++refused;
      }
    }
  }
  EXPECT_EQ(parsed + refused, 3000);
  EXPECT_GT(refused, 0);
}

// Inputs that once broke a YAML reader (deep nesting, alias loops, huge numbers) stay refused, not fatal.
TEST(CameraInfoChecks, RegressionCases) {
  for (const std::string& text : {std::string(10000, '[') , std::string("a: &x [*x]"), std::string("image_width: 1e400"),
                                  std::string("image_width: 1000\nimage_height: 1000\ncamera_matrix: {rows: 3, cols: 3, data: [1,0,0,0,1,0,0,0,1,1]}"),
                                  std::string("{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{")}) {
    EXPECT_THROW(parseCameraInfo(text), CameraInfoError) << text.substr(0, 40);
  }
}

}  // namespace
}  // namespace pivot::vision
