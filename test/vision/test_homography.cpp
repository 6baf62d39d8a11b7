#include <pivot/vision/homography.hpp>

#include "homography_util.hpp"
#include "test_data.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>

namespace pv = pivot::vision;

namespace {

cv::Mat sequenceFrame(const std::filesystem::path& dir, int i) {
  char name[32];
  std::snprintf(name, sizeof name, "frame_%02d.png", i);
  return cv::imread((dir / name).string(), cv::IMREAD_COLOR);
}

}  // namespace

TEST(Homography, DetectorNames) {
  EXPECT_EQ(pv::detectorFromName("sift"), pv::Detector::Sift);
  EXPECT_EQ(pv::detectorFromName("orb"), pv::Detector::Orb);
  EXPECT_EQ(pv::detectorFromName("akaze"), pv::Detector::Akaze);
  EXPECT_THROW(pv::detectorFromName("surf"), std::invalid_argument);
  EXPECT_STREQ(pv::toString(pv::HomographyStatus::TooFewInliers), "too_few_inliers");
}

TEST(Homography, ConsecutiveRealFrames) {
  // docs/method.md §real-data: frame 0→1 with SIFT, ratio 0.7, RANSAC 5 px: 70 good, 69 inliers, MPD 3.98 px.
  PIVOT_REQUIRE_DATA(dir, "laparoscopy/sequence_240x320");
  const pv::HomographyEstimator estimator;  // SIFT, MAGSAC, 5 px
  const cv::Mat f0 = sequenceFrame(dir, 0), f1 = sequenceFrame(dir, 1);
  ASSERT_FALSE(f0.empty());
  ASSERT_FALSE(f1.empty());
  const pv::HomographyResult r = estimator.estimate(estimator.describe(f0), estimator.describe(f1));
  ASSERT_TRUE(r.ok()) << pv::toString(r.status);
  EXPECT_GE(r.inliers, 50);
  EXPECT_LE(r.inliers, r.matches);
  EXPECT_GE(r.mpd_px, 3.5);
  EXPECT_LE(r.mpd_px, 4.5);
  EXPECT_GT(r.mpd_std_px, 0.0);
  EXPECT_DOUBLE_EQ(r.G(2, 2), 1.0);
  std::printf("frame 0→1: features %d/%d, matches %d, inliers %d, MPD %.3f ± %.3f px\n", r.target_features,
              r.current_features, r.matches, r.inliers, r.mpd_px, r.mpd_std_px);
  // RANSAC instead of MAGSAC agrees.
  pv::HomographyParams ransac;
  ransac.use_magsac = false;
  const pv::HomographyEstimator plain(ransac);
  const pv::HomographyResult q = plain.estimate(plain.describe(f0), plain.describe(f1));
  ASSERT_TRUE(q.ok());
  EXPECT_LT(pv::test::cornerError(q.G, r.G, f0.size()), 1.0);
}

TEST(Homography, ChainComposesToTheDirectEstimate) {
  PIVOT_REQUIRE_DATA(dir, "laparoscopy/sequence_240x320");
  const pv::HomographyEstimator estimator;
  std::vector<pv::ViewFeatures> views;
  for (int i = 0; i <= 9; ++i) {
    const cv::Mat frame = sequenceFrame(dir, i);
    ASSERT_FALSE(frame.empty()) << i;
    views.push_back(estimator.describe(frame));
  }
  Eigen::Matrix3d chain = Eigen::Matrix3d::Identity();
  for (int i = 0; i < 9; ++i) {
    const pv::HomographyResult step = estimator.estimate(views[static_cast<std::size_t>(i)], views[static_cast<std::size_t>(i + 1)]);
    ASSERT_TRUE(step.ok()) << i << ": " << pv::toString(step.status);
    chain = step.G * chain;  // target 0 → i+1
  }
  const pv::HomographyResult direct = estimator.estimate(views[0], views[9]);
  ASSERT_TRUE(direct.ok()) << pv::toString(direct.status);
  const double error = pv::test::cornerError(chain, direct.G, views[0].image_size);
  std::printf("0→9: direct %d inliers, MPD %.2f px; chain vs direct corner error %.3f px\n", direct.inliers,
              direct.mpd_px, error);
  EXPECT_LT(error, 3.0);
}

TEST(Homography, OrbAndAkazeOnRealFrames) {
  PIVOT_REQUIRE_DATA(dir, "laparoscopy/sequence_240x320");
  const cv::Mat f0 = sequenceFrame(dir, 0), f1 = sequenceFrame(dir, 1);
  for (const pv::Detector detector : {pv::Detector::Orb, pv::Detector::Akaze}) {
    pv::HomographyParams params;
    params.detector = detector;
    const pv::HomographyEstimator estimator(params);
    const pv::HomographyResult r = estimator.estimate(estimator.describe(f0), estimator.describe(f1));
    ASSERT_TRUE(r.ok()) << pv::toString(detector) << ": " << pv::toString(r.status);
    EXPECT_GE(r.inliers, 15) << pv::toString(detector);
    EXPECT_GT(r.mpd_px, 2.0);
    EXPECT_LT(r.mpd_px, 6.0);
  }
}

TEST(Homography, FeatureCapAndMask) {
  PIVOT_REQUIRE_DATA(dir, "laparoscopy/laparoscopic_view.png");
  const cv::Mat view = cv::imread(dir.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(view.empty());
  pv::HomographyParams params;
  params.max_features = 100;
  const pv::HomographyEstimator estimator(params);
  const pv::ViewFeatures all = estimator.describe(view);
  EXPECT_LE(all.keypoints.size(), 100u);
  EXPECT_EQ(all.descriptors.rows, static_cast<int>(all.keypoints.size()));
  cv::Mat mask = cv::Mat::zeros(view.size(), CV_8U);
  mask(cv::Rect(0, 0, view.cols / 2, view.rows)).setTo(255);
  const pv::ViewFeatures left = estimator.describe(view, mask);
  ASSERT_FALSE(left.keypoints.empty());
  for (const auto& k : left.keypoints) EXPECT_LT(k.pt.x, view.cols / 2 + 1);
}

TEST(Homography, BadInputGivesStatusNeverThrows) {
  const pv::HomographyEstimator estimator;
  cv::Mat texture(240, 320, CV_8UC3);
  cv::randu(texture, cv::Scalar::all(0), cv::Scalar::all(256));
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 1.5);
  const pv::ViewFeatures good = estimator.describe(texture);
  ASSERT_GT(good.keypoints.size(), 20u);

  EXPECT_EQ(estimator.estimate(estimator.describe(cv::Mat()), good).status, pv::HomographyStatus::InvalidImage);
  EXPECT_EQ(estimator.estimate(good, estimator.describe(cv::Mat(10, 10, CV_8UC3, cv::Scalar::all(7)))).status,
            pv::HomographyStatus::InvalidImage);
  EXPECT_EQ(estimator.estimate(good, estimator.describe(cv::Mat(240, 320, CV_8UC3, cv::Scalar::all(0)))).status,
            pv::HomographyStatus::TooFewFeatures);  // black
  EXPECT_EQ(estimator.estimate(estimator.describe(cv::Mat(240, 320, CV_8UC1, cv::Scalar::all(128))), good).status,
            pv::HomographyStatus::TooFewFeatures);  // uniform
  EXPECT_EQ(estimator.estimate(good, estimator.describe(texture, cv::Mat(10, 10, CV_8U))).status,
            pv::HomographyStatus::InvalidImage);  // mask of the wrong size
  pv::HomographyParams orb;
  orb.detector = pv::Detector::Orb;
  EXPECT_EQ(estimator.estimate(good, pv::HomographyEstimator(orb).describe(texture)).status,
            pv::HomographyStatus::DetectorMismatch);
  // Unrelated textures: no consistent G.
  cv::Mat other(240, 320, CV_8UC3);
  cv::randu(other, cv::Scalar::all(0), cv::Scalar::all(256));
  cv::GaussianBlur(other, other, cv::Size(0, 0), 1.5);
  const pv::HomographyResult unrelated = estimator.estimate(good, estimator.describe(other));
  EXPECT_FALSE(unrelated.ok());
  EXPECT_TRUE(unrelated.G.isIdentity());
  // Self-match: identity, MPD 0.
  const pv::HomographyResult self = estimator.estimate(good, good);
  ASSERT_TRUE(self.ok());
  EXPECT_LT(pv::test::cornerError(self.G, Eigen::Matrix3d::Identity(), texture.size()), 1e-6);
  EXPECT_DOUBLE_EQ(self.mpd_px, 0.0);
}
