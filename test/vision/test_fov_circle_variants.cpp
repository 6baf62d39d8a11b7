// The field-of-view circle on synthetic variants of the shared real images with known circles: content of a
// real endoscope image inside a disc of known centre and radius, dimmed to a peak of 140 over a black level
// of 16 with sensor noise, vignetting, dark patches inside (some touching the rim) and the disc shifted so
// that 10–30 % of it is clipped by the frame (docs/method.md §circle).
#include <pivot/vision/fov_circle.hpp>
#include <pivot/vision/preprocess.hpp>

#include "test_data.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdlib>
#include <cstdio>

namespace pv = pivot::vision;

namespace {

struct Variant {
  cv::Mat image;
  pv::Circle truth;
  double clipped = 0.0;  ///< fraction of the disc area outside the frame
};

/// @p content (any size, BGR) stretched over the disc; rim exactly at the radius (anti-aliased analytically).
Variant makeVariant(const cv::Mat& content, cv::Size size, const pv::Circle& truth, bool dark_patches, unsigned seed) {
  cv::Mat grey_content;
  cv::resize(content, grey_content, size, 0, 0, cv::INTER_LINEAR);
  grey_content.convertTo(grey_content, CV_32FC3);
  double lo = 0.0, hi = 0.0;
  cv::minMaxLoc(grey_content.reshape(1), &lo, &hi);
  cv::RNG rng(seed);
  cv::Mat out(size, CV_32FC3);
  long inside = 0, clipped_count = 0;
  // the clipped fraction on a grid that extends beyond the frame
  for (double y = truth.center_y - truth.radius; y <= truth.center_y + truth.radius; y += 1.0)
    for (double x = truth.center_x - truth.radius; x <= truth.center_x + truth.radius; x += 1.0) {
      if (std::hypot(x - truth.center_x, y - truth.center_y) > truth.radius) continue;
      ++inside;
      clipped_count += x < 0 || y < 0 || x >= size.width || y >= size.height;
    }
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const double d = std::hypot(x - truth.center_x, y - truth.center_y);
      const double alpha = std::clamp(truth.radius - d + 0.5, 0.0, 1.0);
      const double vignette = 1.0 - 0.45 * (d / truth.radius) * (d / truth.radius);
      const cv::Vec3f c = grey_content.at<cv::Vec3f>(y, x);
      cv::Vec3f v;
      for (int k = 0; k < 3; ++k) {
        const double scene = 16.0 + (140.0 - 16.0) * (c[k] - lo) / std::max(1.0, hi - lo) * vignette;
        v[k] = static_cast<float>(16.0 + alpha * (scene - 16.0));
      }
      out.at<cv::Vec3f>(y, x) = v;
    }
  if (dark_patches) {
    // dark content inside the disc: black squares and a dark organ, two of them reaching the rim
    const double r = truth.radius;
    auto patch = [&](double ax, double ay, double w, double h) {
      cv::Rect rect(static_cast<int>(truth.center_x + ax * r), static_cast<int>(truth.center_y + ay * r),
                    static_cast<int>(w * r), static_cast<int>(h * r));
      rect &= cv::Rect(0, 0, size.width, size.height);
      cv::Mat mask = cv::Mat::zeros(size, CV_8U);
      mask(rect).setTo(255);
      mask &= pv::circleMask(size, truth, 0.0);
      out.setTo(cv::Scalar::all(18.0), mask);
    };
    patch(-0.2, -0.2, 0.25, 0.25);   // a black chessboard square at the centre
    patch(0.3, 0.1, 0.2, 0.3);
    patch(0.75, -0.15, 0.4, 0.2);    // reaches the rim
    patch(-0.6, 0.5, 0.35, 0.35);    // reaches the rim
  }
  cv::Mat noise(size, CV_32FC3);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 2.0);
  out += noise;
  Variant v;
  out.convertTo(v.image, CV_8UC3);
  v.truth = truth;
  v.clipped = static_cast<double>(clipped_count) / static_cast<double>(inside);
  return v;
}

void expectFound(const Variant& v, const pv::CircleParams& params, double tolerance, const std::string& what) {
  const pv::CircleDetection d = pv::detectCircle(v.image, params);
  std::printf("%-40s clipped %4.1f %%: found %d accepted %d centre (%.2f, %.2f) r %.2f (truth %.1f, %.1f, %.1f), "
              "residual %.2f px, confidence %.2f, arc %.0f°\n",
              what.c_str(), 100.0 * v.clipped, d.found, d.accepted, d.circle.center_x, d.circle.center_y,
              d.circle.radius, v.truth.center_x, v.truth.center_y, v.truth.radius, d.residual_px, d.confidence,
              d.arc_deg);
  ASSERT_TRUE(d.found) << what;
  EXPECT_TRUE(d.accepted) << what;
  EXPECT_NEAR(d.circle.center_x, v.truth.center_x, tolerance) << what;
  EXPECT_NEAR(d.circle.center_y, v.truth.center_y, tolerance) << what;
  EXPECT_NEAR(d.circle.radius, v.truth.radius, tolerance) << what;
}

}  // namespace

TEST(FovCircleVariants, DimClippedDarkContentVariantsOfTheSharedImages) {
  PIVOT_REQUIRE_DATA(laparoscopy, "laparoscopy/laparoscopic_view.png");
  PIVOT_REQUIRE_DATA(calibration, "storz_straight_calibration/left-0000.png");
  const cv::Mat lap = cv::imread(laparoscopy.string(), cv::IMREAD_COLOR);
  const cv::Mat cal = cv::imread(calibration.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(lap.empty());
  ASSERT_FALSE(cal.empty());
  // content: the inside of each real image's own field of view
  const cv::Mat lap_content = lap(cv::Rect(300, 100, 360, 340));
  const cv::Mat cal_content = cal(cv::Rect(300, 300, 480, 480));
  struct Case {
    const cv::Mat* content;
    cv::Size size;
    pv::Circle truth;
    bool patches;
    const char* name;
  };
  const Case cases[] = {
      {&lap_content, {1000, 1000}, {500.3, 499.6, 430.2}, false, "laparoscopy, centred, dim"},
      {&lap_content, {1000, 1000}, {230.7, 420.2, 420.5}, true, "laparoscopy, clipped left, dark patches"},
      {&cal_content, {1000, 1000}, {700.4, 330.8, 440.0}, true, "chessboard, clipped right+top, patches"},
      {&cal_content, {1080, 1080}, {534.3, 542.1, 424.2}, true, "chessboard, straight-scope geometry"},
      {&lap_content, {960, 540}, {480.5, 270.2, 360.0}, true, "laparoscopy 16:9, clipped top+bottom"},
      {&cal_content, {1000, 1000}, {260.2, 700.9, 400.3}, false, "chessboard, clipped left+bottom"},
  };
  int clipped_cases = 0;
  for (const Case& c : cases) {
    const Variant v = makeVariant(*c.content, c.size, c.truth, c.patches, 11);
    if (v.clipped >= 0.10 && v.clipped <= 0.30) ++clipped_cases;
    if (std::getenv("PIVOT_DUMP")) cv::imwrite(std::string("/tmp/variant_") + std::to_string(&c - cases) + ".png", v.image);
    expectFound(v, pv::CircleParams{}, 1.0, std::string(c.name) + " (full)");
    expectFound(v, pv::perFrameCircleParams(), 1.0, std::string(c.name) + " (360 px)");
  }
  EXPECT_GE(clipped_cases, 4);  // the variants do clip 10–30 % of the disc

  // The authors' method fails on them (as reported): it is the reason for the rim method.
  pv::CircleParams reference;
  reference.method = pv::CircleMethod::Reference;
  const Variant dim = makeVariant(lap_content, {1000, 1000}, {230.7, 420.2, 420.5}, true, 11);
  const pv::CircleDetection old = pv::detectCircle(dim.image, reference);
  EXPECT_FALSE(old.accepted && std::abs(old.circle.center_x - 230.7) < 1.0 && std::abs(old.circle.radius - 420.5) < 1.0);
}
