// The image effects of the realistic conditions, rendered (headless GL): highlights present and moving
// with the camera, motion blur proportional to speed, the clipped field of view still found by the vision
// layer, black level and auto exposure, JPEG, the feature density of real laparoscopy, and the ideal
// conditions' frame unchanged.
#include <pivot/sim/simulation.hpp>

#include "test_data.hpp"

#include <pivot/vision/fov_circle.hpp>
#include <pivot/vision/preprocess.hpp>

#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <thread>
#include <vector>

namespace pivot::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

Options realistic() {
  Options o;  // realistic conditions, seed 1
  return o;
}

/// Set-up: the arm placed at a view about the trocar, the world settled.
void placeAt(Simulation& sim, double insertion, double pan = 0.0, double tilt = 0.0) {
  sim.placeArm(sim.configurationAboutTrocar(insertion, pan, tilt));
  sim.step(0.2);
}

cv::Mat saturatedMask(const cv::Mat& bgr) {
  cv::Mat mask;
  cv::inRange(bgr, cv::Scalar(250, 250, 250), cv::Scalar(255, 255, 255), mask);
  return mask;
}

cv::Mat fovMask(const Simulation& sim, double margin = 0.0) {
  const EndoscopeCameraModel& c = sim.endoscopeCameraModel();
  return vision::circleMask(c.image_size, {c.fov_centre_px.x, c.fov_centre_px.y, c.fov_radius_px}, margin);
}

TEST(SimEffects, HighlightsArePresentAndMoveWithTheCamera) {
  Options o = realistic();
  o.conditions.image.jpeg_quality = 0;
  o.conditions.image.ae_rate = 0.0;  // the same gain for every render
  Simulation sim(o);
  placeAt(sim, 0.07);
  const cv::Mat a = sim.renderEndoscope();
  const double fraction_a = sim.frameTruth().saturated_fraction;
  EXPECT_GT(fraction_a, 0.005);
  EXPECT_LT(fraction_a, 0.08);
  EXPECT_EQ(cv::norm(a, sim.renderEndoscope(), cv::NORM_INF), 0.0) << "same state, same highlights";
  placeAt(sim, 0.07, 2.0 * kDeg, 1.0 * kDeg);
  const cv::Mat b = sim.renderEndoscope();
  const cv::Mat ma = saturatedMask(a), mb = saturatedMask(b);
  cv::Mat both, either;
  cv::bitwise_and(ma, mb, both);
  cv::bitwise_or(ma, mb, either);
  const double iou = cv::countNonZero(both) / std::max(1.0, static_cast<double>(cv::countNonZero(either)));
  EXPECT_LT(iou, 0.5) << "the highlights stay where they were when the camera moved";
  EXPECT_GT(cv::countNonZero(mb), 0);
  // The ideal world's matte tissue has none.
  Options ideal;
  ideal.conditions = loadConditions("ideal");
  Simulation matte(ideal);
  placeAt(matte, 0.07);
  matte.renderEndoscope();
  EXPECT_LT(matte.frameTruth().saturated_fraction, 0.0005);
  // The stage times of each render (bench_sim's BM_EndoscopeFrameStages): the highlights stage runs only
  // where there are highlights.
  const FrameTruth shiny = sim.frameTruth(), dull = matte.frameTruth();
  EXPECT_GT(shiny.render_s, 0.0);
  EXPECT_GT(shiny.highlights_s, 0.0);
  EXPECT_GT(shiny.optics_s, 0.0);
  EXPECT_GT(shiny.finish_s, 0.0);
  EXPECT_GT(dull.render_s, 0.0);
  EXPECT_EQ(dull.highlights_s, 0.0);
}

double sharpness(const cv::Mat& bgr, const cv::Mat& mask) {
  cv::Mat grey, lap;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  cv::Laplacian(grey, lap, CV_32F);
  return cv::mean(cv::abs(lap), mask)[0];
}

TEST(SimEffects, MotionBlurLengthIsProportionalToSpeed) {
  // The arm turns A7 (≈ the scope's roll) and A6 at constant speed; the frame captured meanwhile is
  // blurred over the 16 ms exposure by the camera's motion. Exact world except the exposure.
  auto frameAt = [](double speed, cv::Point2d& blur, cv::Mat& frame) {
    Options o;
    o.conditions = loadConditions("ideal");
    o.conditions.image.exposure_time_s = 0.016;
    o.noise_sigma = 0.0;
    Simulation sim(o);
    sim.placeArm(sim.configurationAboutTrocar(0.07));
    Eigen::VectorXd q = sim.robot().readJointState().position;
    for (int k = 0; k < 20; ++k) {  // 0.1 s of commands at 200 Hz
      q[5] += speed * 0.005;
      ASSERT_TRUE(sim.robot().commandJointPositions(q));
      sim.step(0.005);
    }
    servo::Frame f;
    ASSERT_TRUE(sim.endoscopeCamera().latestFrame(f));
    blur = sim.frameTruth().motion_blur_px;
    frame = f.image;
  };
  cv::Point2d still, slow, fast;
  cv::Mat f0, f1, f2;
  frameAt(0.0, still, f0);
  frameAt(0.15, slow, f1);
  frameAt(0.3, fast, f2);
  const double l0 = std::hypot(still.x, still.y), l1 = std::hypot(slow.x, slow.y), l2 = std::hypot(fast.x, fast.y);
  std::printf("blur: %.2f, %.2f, %.2f px\n", l0, l1, l2);
  EXPECT_LT(l0, 1e-6);
  EXPECT_GT(l1, 1.5);
  EXPECT_NEAR(l2 / l1, 2.0, 0.1);
  Simulation geometry{Options{}};
  const cv::Mat mask = fovMask(geometry, 20.0);
  const double s0 = sharpness(f0, mask), s1 = sharpness(f1, mask), s2 = sharpness(f2, mask);
  std::printf("sharpness: %.2f, %.2f, %.2f\n", s0, s1, s2);
  EXPECT_GT(s0, s1 * 1.1);
  EXPECT_GT(s1, s2 * 1.1);
}

TEST(SimEffects, ClippedFieldOfViewIsStillFoundByTheVisionLayer) {
  Simulation sim(realistic());
  placeAt(sim, 0.07);
  for (int k = 0; k < 10; ++k) sim.renderEndoscope();  // auto exposure settles
  const cv::Mat frame = sim.renderEndoscope();
  const EndoscopeCameraModel& c = sim.endoscopeCameraModel();
  // The sensor clips the circle (as on the real tilt scope): it leaves the frame at the right.
  ASSERT_GT(c.fov_centre_px.x + c.fov_radius_px, frame.cols + 5);
  const vision::CircleDetection d = vision::detectCircle(frame);
  ASSERT_TRUE(d.found);
  EXPECT_NEAR(d.circle.center_x, c.fov_centre_px.x, 4.0);
  EXPECT_NEAR(d.circle.center_y, c.fov_centre_px.y, 4.0);
  EXPECT_NEAR(d.circle.radius, c.fov_radius_px, 0.03 * c.fov_radius_px);
  // And the servo's preprocessing crops inside it.
  vision::Preprocessor pre(toVisionCameraModel(c));
  vision::ProcessedFrame processed;
  const vision::PreprocessStatus status = pre.process(frame, processed);
  EXPECT_EQ(status, vision::PreprocessStatus::Ok)
      << vision::toString(status) << ", illumination " << processed.illumination << " (raw detection "
      << d.illumination << ", accepted " << d.accepted << ")";
}

TEST(SimEffects, BlackLevelAndAutoExposure) {
  Options o = realistic();
  o.light_intensity = 0.25;  // a dim light: auto exposure must raise the gain
  Simulation sim(o);
  placeAt(sim, 0.07);
  const cv::Mat first = sim.renderEndoscope();
  const double gain_first = sim.frameTruth().exposure_gain;
  cv::Mat frame;
  for (int k = 0; k < 20; ++k) frame = sim.renderEndoscope();
  EXPECT_EQ(gain_first, 1.0);
  EXPECT_GT(sim.frameTruth().exposure_gain, 1.3);
  const cv::Mat inside = fovMask(sim, 5.0);
  cv::Mat outside;
  cv::bitwise_not(fovMask(sim, -5.0), outside);
  cv::Mat grey_first, grey;
  cv::cvtColor(first, grey_first, cv::COLOR_BGR2GRAY);
  cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
  const double target = o.conditions.image.ae_target;
  EXPECT_LT(std::abs(cv::mean(grey, inside)[0] - target), std::abs(cv::mean(grey_first, inside)[0] - target));
  EXPECT_NEAR(cv::mean(grey, outside)[0], o.conditions.image.black_level, 2.0);
}

TEST(SimEffects, JpegCompressionArtefacts) {
  Options o = realistic();
  o.conditions.image.ae_rate = 0.0;
  Options raw = o;
  raw.conditions.image.jpeg_quality = 0;
  Simulation a(o), b(raw);
  placeAt(a, 0.07);
  placeAt(b, 0.07);
  const cv::Mat compressed = a.renderEndoscope(), clean = b.renderEndoscope();
  const double difference = cv::norm(compressed, clean, cv::NORM_L1) / static_cast<double>(clean.total() * 3);
  EXPECT_GT(difference, 0.5);
  EXPECT_LT(difference, 8.0);
}

/// SIFT keypoints (OpenCV defaults) of a 320×240 working image.
int siftKeypoints(const cv::Mat& bgr) {
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  std::vector<cv::KeyPoint> keypoints;
  cv::SIFT::create()->detect(grey, keypoints);
  return static_cast<int>(keypoints.size());
}

TEST(SimEffects, FeatureDensityOfRealLaparoscopy) {
  PIVOT_REQUIRE_DATA(sequence, "laparoscopy/sequence_240x320");
  double real = 0;
  int n_real = 0;
  for (const auto& entry : std::filesystem::directory_iterator(sequence)) {
    const cv::Mat image = cv::imread(entry.path().string(), cv::IMREAD_COLOR);
    if (image.empty()) continue;
    ASSERT_EQ(image.size(), cv::Size(320, 240));
    real += siftKeypoints(image);
    ++n_real;
  }
  ASSERT_GT(n_real, 10);
  real /= n_real;
  // The simulator's working images (preprocessed as the servo does) at the scenarios' views.
  auto simulated = [](const Conditions& conditions) {
    Options o;
    o.conditions = conditions;
    Simulation sim(o);
    vision::Preprocessor pre(toVisionCameraModel(sim.endoscopeCameraModel()));
    double sum = 0;
    int n = 0;
    for (const auto& [insertion, pan, tilt] : {std::tuple{0.07, 0.0, 0.0}, std::tuple{0.05, 0.1, 0.1},
                                               std::tuple{0.09, -0.1, 0.0}, std::tuple{0.06, 0.0, -0.15}}) {
      placeAt(sim, insertion, pan, tilt);
      for (int k = 0; k < 5; ++k) sim.renderEndoscope();
      vision::ProcessedFrame processed;
      if (pre.process(sim.renderEndoscope(), processed) != vision::PreprocessStatus::Ok) continue;
      sum += siftKeypoints(processed.image);
      ++n;
    }
    return n ? sum / n : 0.0;
  };
  const double realistic_density = simulated(Conditions{});
  const double ideal_density = simulated(loadConditions("ideal"));
  std::printf("SIFT keypoints per 320x240 working image: real %.0f, realistic %.0f, ideal %.0f\n", real,
              realistic_density, ideal_density);
  EXPECT_GT(realistic_density, 0.6 * real);
  EXPECT_LT(realistic_density, 1.6 * real);
}

// The camera thread (requestEndoscopeFrame, waitEndoscopeFrame): a frame whose pixels are fetched later, on
// another thread, while the world moves on, has the bytes of the frame rendered at once. The realistic
// world: motion blur, auto exposure (which depends on the frames' order) and highlights all enter.
TEST(SimEffects, AFrameFetchedLaterOnAnotherThreadIsTheFrameRenderedAtOnce) {
  Options o = realistic();
  o.light_intensity = 0.25;  // a dim light: auto exposure raises the gain from frame to frame
  Simulation at_once(o), later(o);
  for (Simulation* sim : {&at_once, &later}) {
    placeAt(*sim, 0.07);
    sim->setInstrumentPath(0, {{0.25, {0.0, 0.0, 0.14}}, {0.6, {0.1, 0.05, 0.16}}});
  }
  // The arm turning A6 at 0.2 rad/s during the frames (commands at 200 Hz): motion blur.
  Eigen::VectorXd q = at_once.robot().readJointState().position;
  auto advance = [&q](Simulation& sim, int frame) {
    Eigen::VectorXd qk = q;
    for (int i = 0; i < 6; ++i) {
      qk[5] = q[5] + 0.2 * 0.005 * (6 * frame + i + 1);
      ASSERT_TRUE(sim.robot().commandJointPositions(qk));
      sim.step(0.005);
    }
  };
  constexpr int kFrames = 10;
  std::vector<servo::Frame> expected, headers;
  for (int k = 0; k < kFrames; ++k) {
    advance(at_once, k);
    servo::Frame f;
    ASSERT_TRUE(at_once.endoscopeCamera().latestFrame(f));
    f.image = f.image.clone();
    expected.push_back(f);
    advance(later, k);
    servo::Frame h;
    later.requestEndoscopeFrame(h);
    EXPECT_TRUE(h.image.empty()) << "the request returns before the pixels";
    headers.push_back(h);
  }
  later.step(0.5);  // the world goes on
  std::vector<servo::Frame> fetched(kFrames);
  std::thread worker([&] {
    for (int k = 0; k < kFrames; ++k) {
      fetched[static_cast<std::size_t>(k)] = headers[static_cast<std::size_t>(k)];
      EXPECT_TRUE(later.waitEndoscopeFrame(fetched[static_cast<std::size_t>(k)]));
    }
  });
  worker.join();
  for (int k = 0; k < kFrames; ++k) {
    const auto i = static_cast<std::size_t>(k);
    EXPECT_EQ(fetched[i].sequence, expected[i].sequence);
    EXPECT_EQ(fetched[i].time_s, expected[i].time_s);
    ASSERT_FALSE(fetched[i].image.empty());
    EXPECT_EQ(cv::norm(fetched[i].image, expected[i].image, cv::NORM_INF), 0.0) << "frame " << k;
  }
  // The effects were there: the gain moved and the image moved (otherwise the test proves little).
  EXPECT_GT(at_once.frameTruth().exposure_gain, 1.05);
  const cv::Point2d blur = at_once.frameTruth().motion_blur_px;
  EXPECT_GT(std::hypot(blur.x, blur.y), 0.5);
  EXPECT_GT(cv::norm(expected.front().image, expected.back().image, cv::NORM_L1) /
                static_cast<double>(expected.front().image.total()),
            1.0);
}

TEST(SimEffects, AFrameNoLongerKeptIsReportedLost) {
  Options o = realistic();
  Simulation sim(o);
  placeAt(sim, 0.07);
  servo::Frame first;
  sim.requestEndoscopeFrame(first);
  for (int k = 0; k < 40; ++k) {
    sim.step(1.0 / 30.0);
    servo::Frame h;
    sim.requestEndoscopeFrame(h);
  }
  servo::Frame newest;
  sim.requestEndoscopeFrame(newest);
  ASSERT_TRUE(sim.waitEndoscopeFrame(newest));
  EXPECT_FALSE(newest.image.empty());
  EXPECT_FALSE(sim.waitEndoscopeFrame(first)) << "32 newer frames were rendered since";
  EXPECT_TRUE(first.image.empty());
}

}  // namespace
}  // namespace pivot::sim
