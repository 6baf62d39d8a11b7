// Verified homographies, direct refinement and target tracking on the shared real images
// (docs/method.md §homography-verification, §direct-refinement, §target-tracking).
#include <pivot/vision/crop.hpp>
#include <pivot/vision/direct_alignment.hpp>
#include <pivot/vision/homography.hpp>
#include <pivot/vision/target_tracker.hpp>

#include "jacobian_check.hpp"
#include "test_data.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <cstdlib>
#include <random>

namespace pv = pivot::vision;

namespace {

cv::Mat sequenceFrame(const std::filesystem::path& dir, int i) {
  char name[32];
  std::snprintf(name, sizeof name, "frame_%02d.png", i);
  return cv::imread((dir / name).string(), cv::IMREAD_COLOR);
}

cv::Mat toCv(const Eigen::Matrix3d& G) {
  cv::Mat m(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m.at<double>(r, c) = G(r, c);
  return m;
}

Eigen::Matrix3d toEigen(const cv::Mat& m) {
  Eigen::Matrix3d G;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) G(r, c) = m.at<double>(r, c);
  return G / G(2, 2);
}

cv::Mat addNoise(const cv::Mat& image, double sigma, std::uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat noise(image.size(), CV_32FC(image.channels()));
  rng.fill(noise, cv::RNG::NORMAL, 0.0, sigma);
  cv::Mat f;
  image.convertTo(f, CV_32F);
  f += noise;
  cv::Mat out;
  f.convertTo(out, CV_8U);
  return out;
}

/// A 320×240 working image from the 960×540 clinical frame (inside its field of view).
cv::Mat workingView(const cv::Mat& lap) {
  cv::Mat out;
  cv::resize(lap(cv::Rect(180, 60, 600, 450)), out, {320, 240}, 0, 0, cv::INTER_AREA);
  return out;
}

/// An instrument: a grey metallic shaft with a dark edge, in @p image only.
void drawInstrument(cv::Mat& image, cv::Point a, cv::Point b) {
  cv::line(image, a, b, cv::Scalar(40, 40, 40), 26, cv::LINE_AA);
  cv::line(image, a, b, cv::Scalar(190, 195, 200), 18, cv::LINE_AA);
}

}  // namespace

TEST(DirectAlignment, WarpParameterJacobianMatchesFiniteDifferences) {
  // W(u, v; p) = π((I + P(p)) [u v 1]ᵀ), at p = 0; samples (u, v) ∈ [−1, 1]², seed 5.
  const auto samples = pivot::test::uniformSamples(Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, 1), 200, 5);
  for (const Eigen::VectorXd& x : samples) {
    auto warp = [&](const Eigen::VectorXd& p) {
      Eigen::Matrix3d H;
      H << 1 + p(0), p(1), p(2), p(3), 1 + p(4), p(5), p(6), p(7), 1;
      const Eigen::Vector3d y = H * Eigen::Vector3d(x(0), x(1), 1.0);
      return Eigen::VectorXd(y.head<2>() / y.z());
    };
    const Eigen::MatrixXd numeric = pivot::test::numericJacobian(warp, Eigen::VectorXd::Zero(8));
    const Eigen::MatrixXd analytic = pv::warpParameterJacobian(x(0), x(1));
    EXPECT_LT((numeric - analytic).cwiseAbs().maxCoeff(), 1e-7) << x.transpose();
  }
}

TEST(DirectAlignment, RecoversKnownWarpsOfARealViewDespiteAnInstrumentAndLight) {
  PIVOT_REQUIRE_DATA(path, "laparoscopy/laparoscopic_view.png");
  const cv::Mat target = workingView(cv::imread(path.string(), cv::IMREAD_COLOR));
  const pv::HomographyEstimator estimator;
  pv::DirectAligner aligner;
  ASSERT_TRUE(aligner.setTarget(target));
  const pv::ViewFeatures target_features = estimator.describe(target);
  std::mt19937 rng(77);  // seed 77
  std::uniform_real_distribution<float> jitter(-12.0f, 12.0f);
  const std::vector<cv::Point2f> corners{{0, 0}, {320, 0}, {320, 240}, {0, 240}};
  double worst_feature = 0.0, worst_refined = 0.0;
  for (int k = 0; k < 10; ++k) {
    std::vector<cv::Point2f> moved = corners;
    for (auto& p : moved) p += cv::Point2f(jitter(rng), jitter(rng));
    const cv::Mat G_cv = cv::getPerspectiveTransform(corners, moved);
    cv::Mat live;
    cv::warpPerspective(target, live, G_cv, target.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    live.convertTo(live, -1, 0.85, 6.0);  // the light moved with the scope: gain and bias
    drawInstrument(live, {330, 60 + 10 * k}, {150, 200});
    live = addNoise(live, 2.0, 100 + static_cast<std::uint64_t>(k));
    const Eigen::Matrix3d G_true = toEigen(G_cv);
    const pv::HomographyResult h = estimator.estimate(target_features, estimator.describe(live));
    ASSERT_TRUE(h.ok()) << k << " " << pv::toString(h.status);
    const pv::RefineResult r = aligner.refine(live, h.G);
    ASSERT_TRUE(r.ok()) << k << " " << pv::toString(r.status);
    const double e_feature = pv::cornerDistance(h.G, G_true, target.size());
    const double e_refined = pv::cornerDistance(r.G, G_true, target.size());
    worst_feature = std::max(worst_feature, e_feature);
    worst_refined = std::max(worst_refined, e_refined);
    EXPECT_LT(e_refined, 0.15) << k;
    EXPECT_NEAR(r.gain, 1.0 / 0.85, 0.05) << k;
  }
  std::printf("10 warps (seed 77) with an instrument, gain 0.85, σ 2: worst corner error features %.3f px, "
              "refined %.3f px\n", worst_feature, worst_refined);
}

TEST(DirectAlignment, MpdFloorOfTwoNoisyFramesOfAStaticView) {
  // Two frames of a still view that differ only by sensor noise (σ = 2 grey levels): the paper's MPD has
  // the keypoint jitter; the servo's MPD (refined G over the grid) must be ≤ 0.3 px.
  PIVOT_REQUIRE_DATA(path, "laparoscopy/laparoscopic_view.png");
  PIVOT_REQUIRE_DATA(seq, "laparoscopy/sequence_240x320");
  for (const cv::Mat& view : {workingView(cv::imread(path.string(), cv::IMREAD_COLOR)), sequenceFrame(seq, 0)}) {
    ASSERT_FALSE(view.empty());
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      const cv::Mat a = addNoise(view, 2.0, 2 * seed), b = addNoise(view, 2.0, 2 * seed + 1);
      pv::TargetTracker tracker;
      ASSERT_TRUE(tracker.setTarget(a));
      const pv::HomographyResult h = tracker.update(b);
      ASSERT_TRUE(h.ok()) << pv::toString(h.status);
      EXPECT_TRUE(h.refined);
      std::printf("static view, noise seeds %llu/%llu: paper MPD %.3f px (%d inliers), servo MPD %.3f px\n",
                  static_cast<unsigned long long>(2 * seed), static_cast<unsigned long long>(2 * seed + 1), h.mpd_px,
                  h.inliers, h.servo_mpd_px);
      EXPECT_LE(h.servo_mpd_px, 0.3);
    }
  }
}

TEST(HomographyVerification, NoAcceptedEstimateOnTheSequenceIsOffByMoreThan5px) {
  // Reference: the chain of refined consecutive estimates (each with many inliers). Every pair (i, j) of
  // the 20 frames: an estimate the servo accepts (TargetTracker: features, checks, direct refinement) must
  // be within 5 px of it.
  PIVOT_REQUIRE_DATA(seq, "laparoscopy/sequence_240x320");
  const pv::HomographyEstimator estimator;
  std::vector<cv::Mat> frames;
  std::vector<pv::ViewFeatures> features;
  for (int i = 0; i < 20; ++i) {
    frames.push_back(sequenceFrame(seq, i));
    ASSERT_FALSE(frames.back().empty());
    features.push_back(estimator.describe(frames.back()));
  }
  std::vector<Eigen::Matrix3d> chain(20, Eigen::Matrix3d::Identity());  // 0 → i
  for (int i = 1; i < 20; ++i) {
    pv::DirectAligner aligner;
    ASSERT_TRUE(aligner.setTarget(frames[static_cast<std::size_t>(i - 1)]));
    const pv::HomographyResult h = estimator.estimate(features[static_cast<std::size_t>(i - 1)], features[static_cast<std::size_t>(i)]);
    ASSERT_TRUE(h.ok()) << i;
    const pv::RefineResult r = aligner.refine(frames[static_cast<std::size_t>(i)], h.G);
    ASSERT_TRUE(r.ok()) << i << " " << pv::toString(r.status);
    chain[static_cast<std::size_t>(i)] = r.G * chain[static_cast<std::size_t>(i - 1)];
  }
  int accepted = 0, rejected = 0;
  double worst = 0.0;
  for (const int i : {0, 5, 10, 15, 19})  // targets; every other frame live
    for (int j = 0; j < 20; ++j) {
      if (i == j) continue;
      const Eigen::Matrix3d reference = chain[static_cast<std::size_t>(j)] * chain[static_cast<std::size_t>(i)].inverse();
      pv::TargetTracker tracker;
      ASSERT_TRUE(tracker.setTarget(frames[static_cast<std::size_t>(i)], features[static_cast<std::size_t>(i)]));
      const pv::HomographyResult h = tracker.update(frames[static_cast<std::size_t>(j)]);
      if (!h.ok()) {
        if (std::getenv("PIVOT_VERBOSE")) std::printf("%d→%d %s\n", i, j, pv::toString(h.status));
        ++rejected;
        continue;
      }
      ++accepted;
      const double e = pv::cornerDistance(h.G, reference / reference(2, 2), frames[0].size());
      worst = std::max(worst, e);
      EXPECT_LE(e, 5.0) << i << "→" << j << ": " << h.inliers << " inliers of " << h.matches << ", coverage "
                        << h.coverage;
    }
  std::printf("sequence, 95 pairs: %d accepted (worst corner error %.2f px vs the refined chain), %d rejected\n",
              accepted, worst, rejected);
  EXPECT_GE(accepted, 80);
}

TEST(HomographyVerification, WarpsWithOutlierClutter) {
  // Known warps of a real view, with repeated texture pasted at wrong places (matches that agree with
  // each other, not with G), an instrument and noise; seed 4242. No accepted estimate off by > 5 px.
  PIVOT_REQUIRE_DATA(path, "laparoscopy/laparoscopic_view.png");
  const cv::Mat target = workingView(cv::imread(path.string(), cv::IMREAD_COLOR));
  pv::TargetTracker tracker;  // features, checks, direct refinement: what the servo accepts
  ASSERT_TRUE(tracker.setTarget(target));
  std::mt19937 rng(4242);
  const std::vector<cv::Point2f> corners{{0, 0}, {320, 0}, {320, 240}, {0, 240}};
  int accepted = 0, rejected = 0;
  double worst = 0.0;
  for (int k = 0; k < 60; ++k) {
    const float amplitude = 10.0f + 1.5f * static_cast<float>(k);  // up to 100 px corner motion
    std::uniform_real_distribution<float> jitter(-amplitude, amplitude);
    std::vector<cv::Point2f> moved = corners;
    for (auto& p : moved) p += cv::Point2f(jitter(rng), jitter(rng));
    const cv::Mat G_cv = cv::getPerspectiveTransform(corners, moved);
    cv::Mat live;
    cv::warpPerspective(target, live, G_cv, target.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    // clutter: up to 4 patches of the target (60×50, 4 % of the image each) copied unwarped to random places
    std::uniform_int_distribution<int> px(0, 320 - 60), py(0, 240 - 50), count(0, 4);
    const int n = count(rng);
    for (int c = 0; c < n; ++c) target(cv::Rect(px(rng), py(rng), 60, 50)).copyTo(live(cv::Rect(px(rng), py(rng), 60, 50)));
    drawInstrument(live, {320, px(rng) % 240}, {px(rng), 240});
    live = addNoise(live, 2.0, 900 + static_cast<std::uint64_t>(k));
    tracker.reset();  // independent frames
    const pv::HomographyResult h = tracker.update(live);
    if (!h.ok()) {
      ++rejected;
      continue;
    }
    ++accepted;
    const double e = pv::cornerDistance(h.G, toEigen(G_cv), target.size());
    worst = std::max(worst, e);
    EXPECT_LE(e, 5.0) << k << ": " << h.inliers << " inliers of " << h.matches << ", coverage " << h.coverage << ", condition " << h.condition << ", tracked " << h.tracked << ", paper MPD " << h.mpd_px << ", servo MPD " << h.servo_mpd_px;
    if (std::getenv("PIVOT_DUMP") && e > 5.0) cv::imwrite("/tmp/clutter_" + std::to_string(k) + ".png", live);
  }
  std::printf("60 cluttered warps (seed 4242): %d accepted (worst corner error %.2f px), %d rejected\n", accepted,
              worst, rejected);
  EXPECT_GE(accepted, 30);
}

/// The chain of refined consecutive estimates 0 → i of the sequence (each with many inliers): the reference
/// for estimates between distant frames.
std::vector<Eigen::Matrix3d> refinedChain(const std::vector<cv::Mat>& frames) {
  const pv::HomographyEstimator estimator;
  std::vector<Eigen::Matrix3d> chain(frames.size(), Eigen::Matrix3d::Identity());
  for (std::size_t i = 1; i < frames.size(); ++i) {
    pv::DirectAligner aligner;
    EXPECT_TRUE(aligner.setTarget(frames[i - 1]));
    const pv::HomographyResult h = estimator.estimate(estimator.describe(frames[i - 1]), estimator.describe(frames[i]));
    EXPECT_TRUE(h.ok()) << i;
    const pv::RefineResult r = aligner.refine(frames[i], h.G);
    EXPECT_TRUE(r.ok()) << i << " " << pv::toString(r.status);
    chain[i] = r.G * chain[i - 1];
  }
  return chain;
}

TEST(TargetTracker, TracksTheWholeSequenceAndAgreesWithDetectionAndTheRefinedChain) {
  PIVOT_REQUIRE_DATA(seq, "laparoscopy/sequence_240x320");
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 20; ++i) frames.push_back(sequenceFrame(seq, i));
  const std::vector<Eigen::Matrix3d> chain = refinedChain(frames);
  // a live stream: forwards and back, twice (76 frames), target frame 0. Every accepted estimate within
  // 1 px of detection against the target where that succeeds, and within 5 px (the verification bound,
  // the chain drifts by a few px over 19 steps) of the refined chain everywhere.
  std::vector<int> order;
  for (int pass = 0; pass < 2; ++pass) {
    for (int i = 1; i < 20; ++i) order.push_back(i);
    for (int i = 18; i >= 0; --i) order.push_back(i);
  }
  pv::TargetTracker tracker;
  pv::TrackerParams every_frame;
  every_frame.tracking_enabled = false;
  pv::TargetTracker detector(every_frame);
  ASSERT_TRUE(tracker.setTarget(frames[0]));
  ASSERT_TRUE(detector.setTarget(frames[0]));
  int ok = 0, detector_ok = 0;
  double worst_detected = 0.0, worst_chain = 0.0;
  for (const int i : order) {
    const pv::HomographyResult t = tracker.update(frames[static_cast<std::size_t>(i)]);
    const pv::HomographyResult d = detector.update(frames[static_cast<std::size_t>(i)]);
    detector_ok += d.ok();
    if (!t.ok()) continue;
    ++ok;
    EXPECT_TRUE(t.refined);
    const Eigen::Matrix3d reference = chain[static_cast<std::size_t>(i)] / chain[static_cast<std::size_t>(i)](2, 2);
    const double e_chain = pv::cornerDistance(t.G, reference, frames[0].size());
    worst_chain = std::max(worst_chain, e_chain);
    EXPECT_LT(e_chain, 5.0) << "frame " << i << (t.tracked ? " tracked" : " detected");
    if (d.ok()) {
      const double e = pv::cornerDistance(t.G, d.G, frames[0].size());
      worst_detected = std::max(worst_detected, e);
      EXPECT_LT(e, 1.0) << "frame " << i << (t.tracked ? " tracked" : " detected");
    }
  }
  std::printf("sequence as a live stream: %d/%zu ok (detection alone: %d), %d detections, %d tracked; worst vs "
              "detected %.3f px, vs the refined chain %.3f px\n",
              ok, order.size(), detector_ok, tracker.detections(), tracker.trackedFrames(), worst_detected, worst_chain);
  EXPECT_EQ(ok, static_cast<int>(order.size()));
  EXPECT_GT(tracker.trackedFrames(), static_cast<int>(order.size()) * 3 / 4);
  EXPECT_LE(tracker.detections(), static_cast<int>(order.size()) / 10);
}

TEST(TargetTracker, AFailedScheduledDetectionKeepsAHealthyTrack) {
  // With a feature cap of 60, detection against frame 0 fails on the distant frames of the sequence while
  // the points tracked since frame 0 still verify: the tracker stays ok there (detections every 5 frames).
  PIVOT_REQUIRE_DATA(seq, "laparoscopy/sequence_240x320");
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 20; ++i) frames.push_back(sequenceFrame(seq, i));
  pv::TrackerParams params;
  params.homography.max_features = 60;
  params.min_tracked = 15;
  params.redetect_every = 5;
  pv::TrackerParams every_frame = params;
  every_frame.tracking_enabled = false;
  pv::TargetTracker tracker(params), detector(every_frame);
  ASSERT_TRUE(tracker.setTarget(frames[0]));
  ASSERT_TRUE(detector.setTarget(frames[0]));
  int tracker_ok = 0, detector_ok = 0;
  for (std::size_t i = 1; i < frames.size(); ++i) {
    const pv::HomographyResult t = tracker.update(frames[i]);
    const pv::HomographyResult d = detector.update(frames[i]);
    tracker_ok += t.ok();
    detector_ok += d.ok();
    if (std::getenv("PIVOT_VERBOSE")) std::printf("%zu tracker %s %d, detector %s %d\n", i, pv::toString(t.status), t.inliers, pv::toString(d.status), d.inliers);
  }
  std::printf("cap 60: tracker %d/19 ok (%d detections), detection alone %d/19\n", tracker_ok, tracker.detections(), detector_ok);
  EXPECT_LT(detector_ok, 19);
  EXPECT_EQ(tracker_ok, 19);
  EXPECT_GE(tracker.detections(), 4);
}

TEST(TargetTracker, RejectsAJumpInconsistentWithThePreviousFrame) {
  PIVOT_REQUIRE_DATA(path, "laparoscopy/laparoscopic_view.png");
  const cv::Mat target = workingView(cv::imread(path.string(), cv::IMREAD_COLOR));
  pv::TargetTracker tracker;
  ASSERT_TRUE(tracker.setTarget(target));
  cv::Mat live = addNoise(target, 2.0, 1);
  ASSERT_TRUE(tracker.update(live).ok());
  // the next frame is a view shifted by 40 px: not the previous frame's G → inconsistent, not used
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 40, 0, 1, 0);
  cv::Mat jumped;
  cv::warpAffine(target, jumped, shift, target.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  jumped = addNoise(jumped, 2.0, 2);
  const pv::HomographyResult a = tracker.update(jumped);
  EXPECT_EQ(a.status, pv::HomographyStatus::Inconsistent);
  // confirmed by the next frame: accepted (the view did move)
  const pv::HomographyResult b = tracker.update(addNoise(jumped, 2.0, 3));
  EXPECT_TRUE(b.ok()) << pv::toString(b.status);
  EXPECT_NEAR(b.G(0, 2), 40.0, 0.5);
  // wrong sizes and no target are statuses, not exceptions
  EXPECT_EQ(tracker.update(cv::Mat(100, 100, CV_8UC3, cv::Scalar::all(0))).status, pv::HomographyStatus::InvalidImage);
  pv::TargetTracker empty;
  EXPECT_EQ(empty.update(target).status, pv::HomographyStatus::NoTarget);
}

TEST(ServoMpd, DoesNotCountTheDifferenceOfTheTwoCrops) {
  // docs/method.md §mpd: each processed image is its own crop of the undistorted frame, and the crop follows
  // the field-of-view circle frame by frame in whole pixels. The same clinical view cropped twice, the second
  // crop one pixel lower and one pixel wider (each resized to 320 × 240, as the Preprocessor does): G between
  // them is the crops' affine difference, which the servo's MPD in the live image's pixels reports as more
  // than a pixel; expressed in the target's pixels (servoMpdPx, K′ of each crop) it is the view's: zero.
  PIVOT_REQUIRE_DATA(path, "laparoscopy/laparoscopic_view.png");
  const cv::Mat lap = cv::imread(path.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(lap.empty());
  Eigen::Matrix3d K;  // any intrinsics of the full frame: only the crops' difference matters
  K << 700, 0, 480, 0, 700, 270, 0, 0, 1;
  const cv::Size size(320, 240);
  const cv::Rect crop_target(180, 60, 600, 450), crop_live(180, 61, 601, 450);
  cv::Mat target, live;
  cv::resize(lap(crop_target), target, size, 0, 0, cv::INTER_AREA);
  cv::resize(lap(crop_live), live, size, 0, 0, cv::INTER_AREA);
  const Eigen::Matrix3d K_target = pv::cropAndScaleIntrinsics(K, crop_target, size);
  const Eigen::Matrix3d K_live = pv::cropAndScaleIntrinsics(K, crop_live, size);
  pv::TargetTracker tracker;
  ASSERT_TRUE(tracker.setTarget(target));
  const pv::HomographyResult h = tracker.update(live);
  ASSERT_TRUE(h.ok()) << pv::toString(h.status);
  ASSERT_TRUE(h.refined);
  const double mpd = pv::servoMpdPx(h, K_live, K_target, size);
  std::printf("crops 1 px apart: servo MPD in the live image's pixels %.3f px, in the target's %.3f px\n",
              h.servo_mpd_px, mpd);
  EXPECT_GT(h.servo_mpd_px, 0.4);  // a 1 px shift of a 450 px crop is 0.53 px at 240 rows
  EXPECT_LT(mpd, 0.1);
  // and the identity when the crops coincide
  const Eigen::Matrix3d same = pv::inTargetPixels(Eigen::Matrix3d::Identity(), K_target, K_target);
  EXPECT_LT((same - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  // the crops' affine difference itself maps to the identity
  const Eigen::Matrix3d crops = K_live * K_target.inverse();
  EXPECT_LT((pv::inTargetPixels(crops, K_live, K_target) - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_DOUBLE_EQ(pv::servoMpdPx(pv::HomographyResult{}, K_live, K_target, size), -1.0);
}
