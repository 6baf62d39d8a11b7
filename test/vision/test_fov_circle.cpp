#include <pivot/vision/fov_circle.hpp>
#include <pivot/vision/preprocess.hpp>

#include "synthetic.hpp"

#include <gtest/gtest.h>

namespace pv = pivot::vision;

TEST(FovCircle, FindsSyntheticDiscs) {
  struct Case {
    cv::Size size;
    pv::Circle truth;
  };
  // The last disc touches the top and bottom borders: the column marginal alone gives the radius.
  for (const Case& c : {Case{{1000, 1000}, {512.3, 498.7, 400.0}}, Case{{1000, 1000}, {480.0, 530.5, 271.2}},
                        Case{{1200, 1000}, {600.0, 500.0, 520.0}}}) {
    const cv::Mat frame = pv::test::texturedDisc(c.size, c.truth);
    for (const bool reduced : {false, true}) {
      const pv::CircleParams params = reduced ? pv::perFrameCircleParams() : pv::CircleParams{};
      const double tolerance = 1.0;
      const pv::CircleDetection d = pv::detectCircle(frame, params);
      ASSERT_TRUE(d.found) << c.truth.radius << " reduced " << reduced;
      EXPECT_NEAR(d.circle.center_x, c.truth.center_x, 1.0) << reduced;
      EXPECT_NEAR(d.circle.center_y, c.truth.center_y, 1.0) << reduced;
      EXPECT_NEAR(d.circle.radius, c.truth.radius, tolerance) << reduced;
      EXPECT_GE(d.illumination, 0.99);
      EXPECT_TRUE(d.accepted);
    }
  }
}

TEST(FovCircle, BadFramesAreNotFound) {
  EXPECT_FALSE(pv::detectCircle(cv::Mat()).found);
  EXPECT_FALSE(pv::detectCircle(cv::Mat(10, 10, CV_8UC3, cv::Scalar::all(200))).found);
  EXPECT_FALSE(pv::detectCircle(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(0))).found);      // black
  EXPECT_FALSE(pv::detectCircle(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(128))).found);    // uniform
  EXPECT_FALSE(pv::detectCircle(cv::Mat(480, 640, CV_32FC3, cv::Scalar::all(0.5))).found);   // wrong type
  EXPECT_FALSE(pv::detectCircle(cv::Mat(480, 640, CV_8UC4, cv::Scalar::all(100))).found);
}

TEST(FovCircle, TrackerRejectsOutliersFollowsConfirmedMovesAndHoldsStill) {
  pv::CircleTracker tracker(pv::perFrameCircleParams());
  EXPECT_EQ(tracker.update(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(0))).status, pv::CircleStatus::NoCircleYet);
  const pv::Circle first{500.0, 500.0, 380.0};
  const pv::CircleUpdate a = tracker.update(pv::test::texturedDisc({1000, 1000}, first));
  ASSERT_EQ(a.status, pv::CircleStatus::Accepted);
  EXPECT_NEAR(a.circle.center_x, first.center_x, 1.0);
  EXPECT_NEAR(a.circle.radius, first.radius, 1.0);

  // An instrument's shadow darkens part of the view: the rim is unchanged, so is the circle (the authors'
  // illumination test rejected such frames).
  cv::Mat shadowed = pv::test::texturedDisc({1000, 1000}, first, 8);
  cv::rectangle(shadowed, cv::Rect(450, 420, 180, 180), cv::Scalar::all(2), cv::FILLED);
  const pv::CircleUpdate b = tracker.update(shadowed);
  EXPECT_EQ(b.status, pv::CircleStatus::Accepted);
  EXPECT_NEAR(b.circle.center_x, first.center_x, 1.0);

  // Consistent detections with sensor noise: the circle in use does not move (no crop flicker).
  for (unsigned seed = 20; seed < 25; ++seed) {
    const pv::CircleUpdate u = tracker.update(pv::test::texturedDisc({1000, 1000}, first, seed));
    EXPECT_EQ(u.status, pv::CircleStatus::Accepted);
    EXPECT_NEAR(u.circle.center_x, a.circle.center_x, 0.6);
    EXPECT_NEAR(u.circle.radius, a.circle.radius, 0.6);
  }

  // A black frame keeps the tracked circle.
  EXPECT_EQ(tracker.update(cv::Mat(1000, 1000, CV_8UC3, cv::Scalar::all(0))).status, pv::CircleStatus::Fallback);

  // One frame with a different circle (a glare ring, a bad frame) is an outlier: rejected.
  const pv::Circle moved{540.0, 470.0, 350.0};
  const pv::CircleUpdate c = tracker.update(pv::test::texturedDisc({1000, 1000}, moved));
  EXPECT_EQ(c.status, pv::CircleStatus::Fallback);
  EXPECT_TRUE(c.outlier);
  EXPECT_NEAR(c.circle.center_x, first.center_x, 1.0);
  // Unlike the authors' frozen circle, a real move (confirmed by three frames) is followed.
  EXPECT_EQ(tracker.update(pv::test::texturedDisc({1000, 1000}, moved, 9)).status, pv::CircleStatus::Fallback);
  const pv::CircleUpdate e = tracker.update(pv::test::texturedDisc({1000, 1000}, moved, 10));
  EXPECT_EQ(e.status, pv::CircleStatus::Accepted);
  EXPECT_NEAR(e.circle.center_x, moved.center_x, 1.0);
  EXPECT_NEAR(e.circle.center_y, moved.center_y, 1.0);
  EXPECT_NEAR(e.circle.radius, moved.radius, 1.0);
}

TEST(FovCircle, ReferenceMethodFallsBackOnLowIllumination) {
  pv::CircleParams params = pv::perFrameCircleParams();
  params.method = pv::CircleMethod::Reference;
  cv::Mat shadowed = pv::test::texturedDisc({1000, 1000}, pv::Circle{520.0, 480.0, 380.0});
  cv::rectangle(shadowed, cv::Rect(450, 420, 180, 180), cv::Scalar::all(2), cv::FILLED);
  const pv::CircleDetection d = pv::detectCircle(shadowed, params);
  EXPECT_TRUE(d.found);
  EXPECT_LT(d.illumination, 0.98);
  EXPECT_FALSE(d.accepted);
}

TEST(FovCircle, MaskIsTheDisc) {
  const cv::Mat mask = pv::circleMask({200, 100}, pv::Circle{100.0, 50.0, 40.0}, 10.0);
  EXPECT_EQ(mask.at<unsigned char>(50, 100), 255);
  EXPECT_EQ(mask.at<unsigned char>(50, 128), 255);
  EXPECT_EQ(mask.at<unsigned char>(50, 132), 0);
  EXPECT_NEAR(cv::countNonZero(mask), CV_PI * 30 * 30, 0.05 * CV_PI * 30 * 30);
}
