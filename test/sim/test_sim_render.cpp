// Rendering and optics: frames at 30 Hz, the field of view where the optics put it, determinism,
// repositioning and instruments in the image, and enough texture for a homography.
#include <pivot/sim/simulation.hpp>

#include <pivot/sim/backend.hpp>

#include <pivot/vision/camera_model.hpp>
#include <pivot/vision/fov_circle.hpp>
#include <pivot/vision/homography.hpp>
#include <pivot/vision/preprocess.hpp>
#include <pivot/vision/target_tracker.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

namespace pivot::sim {
namespace {

Options testOptions() {
  Options o;  // defaults: tilt scope, 480 × 480 raw frame, texture seed 7, noise seed 1
  o.conditions = loadConditions("ideal");  // the exact world; the conditions' image effects: test_sim_effects
  return o;
}

/// Puts the scope 7 cm past the trocar (plus an offset) and lets the arm arrive.
void driveTo(Simulation& sim, double insertion, double pan = 0.0, double tilt = 0.0) {
  ASSERT_TRUE(sim.robot().commandJointPositions(sim.configurationAboutTrocar(insertion, pan, tilt)));
  sim.step(2.0);
}

double meanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  return cv::norm(a, b, cv::NORM_L1) / static_cast<double>(a.total() * a.channels());
}

TEST(SimRender, FramesAreCapturedAt30HzWithTheirTime) {
  Simulation sim(testOptions());
  servo::Frame first;
  ASSERT_TRUE(sim.endoscopeCamera().latestFrame(first));
  EXPECT_EQ(first.sequence, 1u);
  EXPECT_EQ(first.time_s, 0.0);
  EXPECT_EQ(first.image.size(), sim.endoscopeCameraModel().image_size);
  EXPECT_EQ(first.image.type(), CV_8UC3);
  sim.step(1.0);
  servo::Frame later;
  ASSERT_TRUE(sim.endoscopeCamera().latestFrame(later));
  EXPECT_EQ(later.sequence, 31u);  // t = 0, 1/30, ..., 30/30
  EXPECT_LE(later.time_s, sim.time());
  EXPECT_GT(later.time_s, sim.time() - 1.0 / 30.0);
  servo::Frame again;
  ASSERT_TRUE(sim.endoscopeCamera().latestFrame(again));
  EXPECT_EQ(again.sequence, later.sequence);
  EXPECT_FALSE(sim.glBackend().empty());
  std::printf("GL backend: %s\n", sim.glBackend().c_str());
}

TEST(SimRender, FieldOfViewIsWhereTheOpticsPutIt) {
  Simulation sim(testOptions());
  driveTo(sim, 0.07);
  const cv::Mat frame = sim.renderEndoscope();
  const EndoscopeCameraModel& camera = sim.endoscopeCameraModel();
  const vision::CircleDetection detection = vision::detectCircle(frame);
  ASSERT_TRUE(detection.found);
  EXPECT_NEAR(detection.circle.center_x, camera.fov_centre_px.x, 2.0);
  EXPECT_NEAR(detection.circle.center_y, camera.fov_centre_px.y, 2.0);
  EXPECT_NEAR(detection.circle.radius, camera.fov_radius_px, 2.0);
  // Black outside (noise only), lit inside.
  const cv::Mat mask = vision::circleMask(frame.size(), {camera.fov_centre_px.x, camera.fov_centre_px.y, camera.fov_radius_px + 3});
  cv::Mat outside_mask;
  cv::bitwise_not(mask, outside_mask);
  EXPECT_LT(cv::mean(frame, outside_mask)[1], 3.0);
  EXPECT_GT(cv::mean(frame, mask)[2], 40.0);
}

TEST(SimRender, SameSeedSameBytesOtherSeedOtherNoiseOnly) {
  auto capture = [](std::uint64_t noise_seed, double sigma) {
    Options o = testOptions();
    o.noise_seed = noise_seed;
    o.noise_sigma = sigma;
    Simulation sim(o);
    driveTo(sim, 0.06, 0.05, 0.0);
    sim.setInstrumentPath(0, {{2.1, {0.0, 0.0, 0.14}}, {2.5, {0.1, 0.05, 0.16}}});
    sim.step(0.4);
    servo::Frame frame;
    EXPECT_TRUE(sim.endoscopeCamera().latestFrame(frame));
    return frame.image.clone();
  };
  const cv::Mat a = capture(1, 2.0), b = capture(1, 2.0), c = capture(2, 2.0);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << "same seed must give byte-identical frames";
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0.0);
  const double noise_difference = meanAbsDiff(a, c);
  EXPECT_GT(noise_difference, 0.5);
  EXPECT_LT(noise_difference, 4.0);  // |n1 − n2| for σ = 2: mean ≈ 2.3 (less where clipped at 0)
  // Without noise the seeds agree exactly: the seed changes the noise and nothing else.
  EXPECT_EQ(cv::norm(capture(1, 0.0), capture(2, 0.0), cv::NORM_INF), 0.0);
}

TEST(SimRender, RotatingThePhantomChangesTheViewNotTheTrocar) {
  Simulation sim(testOptions());
  driveTo(sim, 0.07);
  const cv::Mat before = sim.renderEndoscope();
  const Eigen::Vector3d trocar = sim.groundTruth().p_trocar_world;
  sim.setPhantomPose({10.0 * M_PI / 180.0, 0.0});  // CCW
  const cv::Mat ccw = sim.renderEndoscope();
  EXPECT_GT(meanAbsDiff(before, ccw), 8.0);
  EXPECT_LT((sim.groundTruth().p_trocar_world - trocar).norm(), 1e-12);
  sim.setPhantomPose({0.0, 5.0 * M_PI / 180.0});  // tilt
  EXPECT_GT(meanAbsDiff(before, sim.renderEndoscope()), 4.0);
  EXPECT_LT((sim.groundTruth().p_trocar_world - trocar).norm(), 1e-12);
  sim.setPhantomPose({});
  EXPECT_EQ(cv::norm(before, sim.renderEndoscope(), cv::NORM_INF), 0.0);
}

TEST(SimRender, MovingAnInstrumentChangesPixelsOnlyWhereItIs) {
  Simulation sim(testOptions());
  driveTo(sim, 0.07);
  const EndoscopeCameraModel& camera = sim.endoscopeCameraModel();
  const cv::Mat without = sim.renderEndoscope();

  // Insert instrument 0 until its tip is well inside the field of view (ground truth + calibration).
  auto project = [&](const std::vector<cv::Point3d>& world, std::vector<cv::Point2d>& pixels, std::vector<double>& depth) {
    const GroundTruth truth = sim.groundTruth();
    const Eigen::Isometry3d T_cw = truth.T_world_camera.inverse();
    std::vector<cv::Point3d> in_camera;
    depth.clear();
    for (const auto& p : world) {
      const Eigen::Vector3d c = T_cw * Eigen::Vector3d(p.x, p.y, p.z);
      in_camera.emplace_back(c.x(), c.y(), c.z());
      depth.push_back(c.z());
    }
    cv::projectPoints(in_camera, cv::Vec3d::zeros(), cv::Vec3d::zeros(), cv::Mat(camera.K), cv::Mat(camera.D), pixels);
  };
  double chosen = -1.0;
  for (double insertion = 0.08; insertion <= 0.25 && chosen < 0; insertion += 0.005) {
    sim.setInstrumentPose(0, {0.0, 0.0, insertion});
    const Eigen::Vector3d tip = sim.groundTruth().T_world_instrument_tip[0].translation();
    std::vector<cv::Point2d> px;
    std::vector<double> z;
    project({{tip.x(), tip.y(), tip.z()}}, px, z);
    if (z[0] > 0.01 && cv::norm(px[0] - camera.fov_centre_px) < 0.6 * camera.fov_radius_px) chosen = insertion;
  }
  ASSERT_GT(chosen, 0.0) << "instrument 0 never reaches the middle of the view";
  const cv::Mat with = sim.renderEndoscope();

  // Silhouette of the instrument: the shaft (radius 2.5 mm, jaws within 5 mm) projected and widened.
  const Eigen::Isometry3d tip = sim.groundTruth().T_world_instrument_tip[0];
  cv::Mat silhouette(with.size(), CV_8U, cv::Scalar(0));
  for (double s = -0.004; s < 0.30; s += 0.001) {
    const Eigen::Vector3d p = tip * Eigen::Vector3d(0, 0, -s);
    std::vector<cv::Point2d> px;
    std::vector<double> z;
    project({{p.x(), p.y(), p.z()}}, px, z);
    if (z[0] < 0.003) continue;
    const double radius_px = 0.005 * camera.K(0, 0) / z[0] + 3.0;
    if (std::abs(px[0].x) > 4 * with.cols || std::abs(px[0].y) > 4 * with.rows) continue;
    cv::circle(silhouette, cv::Point(cvRound(px[0].x), cvRound(px[0].y)), cvRound(radius_px), cv::Scalar(255), cv::FILLED);
  }
  cv::Mat difference, changed;
  cv::absdiff(with, without, difference);
  cv::cvtColor(difference, difference, cv::COLOR_BGR2GRAY);
  cv::threshold(difference, changed, 0, 255, cv::THRESH_BINARY);
  const int changed_pixels = cv::countNonZero(changed);
  cv::Mat outside;
  cv::bitwise_and(changed, ~silhouette, outside);
  EXPECT_GT(changed_pixels, 500) << "the instrument should be visible";
  EXPECT_EQ(cv::countNonZero(outside), 0) << "pixels changed away from the instrument (of " << changed_pixels << ")";
}

TEST(SimRender, NearbyViewsGiveAHomographyWithManyInliers) {
  Simulation sim(testOptions());
  vision::Preprocessor preprocessor(toVisionCameraModel(sim.endoscopeCameraModel()));
  const vision::HomographyEstimator estimator;  // SIFT, ratio 0.7
  auto working = [&](double insertion, double pan, double tilt) {
    driveTo(sim, insertion, pan, tilt);
    vision::ProcessedFrame processed;
    EXPECT_EQ(preprocessor.process(sim.renderEndoscope(), processed), vision::PreprocessStatus::Ok);
    EXPECT_EQ(processed.image.size(), cv::Size(320, 240));
    return processed.image.clone();
  };
  // 3 mm deeper and about 2 mm sideways at the tip.
  const cv::Mat a = working(0.07, 0.0, 0.0);
  const cv::Mat b = working(0.073, 0.03, -0.02);
  const vision::ViewFeatures fa = estimator.describe(a), fb = estimator.describe(b);
  const vision::HomographyResult result = estimator.estimate(fa, fb);
  std::printf("features %d / %d, matches %d, inliers %d, MPD %.1f px\n", result.target_features,
              result.current_features, result.matches, result.inliers, result.mpd_px);
  ASSERT_TRUE(result.ok()) << vision::toString(result.status);
  EXPECT_GE(result.inliers, 100);
}

TEST(SimRender, TheTextureFilterIsInvisibleToTheServo) {
  // Bilinear minification in the nearest mipmap level against MuJoCo's trilinear one (ImageConditions::
  // texture_filter): the renders differ, but the servo's homography between the two renders of one pose is the
  // identity to within 0.05 px: a twentieth of the 1 px the servo converges to, and of the order of two frames
  // of a still view with other sensor noise (README). The default is the trilinear one.
  for (const char* world : {"ideal", "realistic"}) {
    EndoscopeCameraModel camera;
    auto render = [&](const char* filter) {
      Options o = testOptions();
      o.conditions = loadConditions(world);
      o.conditions.image.texture_filter = filter;
      o.conditions.arm.command_guard = false;  // driveTo's one jump of the set-point
      Simulation sim(o);
      camera = sim.endoscopeCameraModel();
      driveTo(sim, 0.07, 0.03, -0.02);
      return sim.renderEndoscope();
    };
    const cv::Mat bilinear = render("bilinear"), trilinear = render("trilinear");
    EXPECT_EQ(loadConditions(world).image.texture_filter, "trilinear") << world;
    const double difference = meanAbsDiff(bilinear, trilinear);
    EXPECT_GT(difference, 0.0) << world << ": the filter must change the render";
    vision::Preprocessor preprocessor(toVisionCameraModel(camera));
    vision::ProcessedFrame target, live;
    ASSERT_EQ(preprocessor.process(trilinear, target), vision::PreprocessStatus::Ok) << world;
    ASSERT_EQ(preprocessor.process(bilinear, live), vision::PreprocessStatus::Ok) << world;
    vision::TargetTracker tracker;
    ASSERT_TRUE(tracker.setTarget(target.image));
    const vision::HomographyResult result = tracker.update(live.image);
    std::printf("%s: mean |difference| %.3f grey levels, servo MPD %.4f px (%d inliers)\n", world, difference,
                result.servo_mpd_px, result.inliers);
    ASSERT_TRUE(result.ok()) << world << ": " << vision::toString(result.status);
    EXPECT_LT(result.servo_mpd_px, 0.05) << world;
  }
  ImageConditions image;
  EXPECT_TRUE(trilinearTextureFilter(image));
  image.texture_filter = "bilinear";
  EXPECT_FALSE(trilinearTextureFilter(image));
  Conditions bad;
  EXPECT_THROW(applyConditionOverride(bad, "image.texture_filter=auto"), ConditionsError);
}

// Options::cull_outside_field_stop (default on) masks the render's pixels no frame reads, so the renderer
// shades fewer: the raw frame must be the same, bit for bit, in the exact world and in the realistic one
// (whose field stop is larger, shifted and clipped by the frame, and whose highlights read the render's depth
// around each pixel), near the tissue and far from it, with either scope. And the mask must be there: the
// ideal render is black where it lies.
TEST(SimRender, TheFieldStopMaskDoesNotChangeTheFrame) {
  struct Pose {
    double insertion, pan, tilt;
  };
  for (const char* world : {"ideal", "realistic"})
    for (const char* scope : {"tilt", "straight"})
      for (const Pose pose : {Pose{0.07, 0.03, -0.02}, Pose{0.11, -0.05, 0.04}}) {
        auto render = [&](bool cull, cv::Mat* ideal) {
          Options o = testOptions();
          o.scope = scope;
          o.conditions = loadConditions(world);
          o.conditions.arm.command_guard = false;  // driveTo's one jump of the set-point
          o.cull_outside_field_stop = cull;
          Simulation sim(o);
          driveTo(sim, pose.insertion, pose.pan, pose.tilt);
          *ideal = sim.renderEndoscopeIdeal();
          return sim.renderEndoscope();
        };
        cv::Mat ideal_culled, ideal_full;
        const cv::Mat culled = render(true, &ideal_culled), full = render(false, &ideal_full);
        const std::string what = std::string(world) + ", " + scope + " scope, insertion " + std::to_string(pose.insertion);
        ASSERT_EQ(culled.size(), full.size()) << what;
        EXPECT_EQ(cv::norm(culled, full, cv::NORM_INF), 0.0) << what << ": the mask changed the frame";
        // The mask covers the render's corners (and not all of it).
        cv::Mat grey_culled, grey_full;
        cv::cvtColor(ideal_culled, grey_culled, cv::COLOR_BGR2GRAY);
        cv::cvtColor(ideal_full, grey_full, cv::COLOR_BGR2GRAY);
        const double black_culled = cv::countNonZero(grey_culled == 0) / static_cast<double>(grey_culled.total());
        const double black_full = cv::countNonZero(grey_full == 0) / static_cast<double>(grey_full.total());
        std::printf("%s: black in the ideal render %.1f %% with the mask, %.1f %% without\n", what.c_str(),
                    100 * black_culled, 100 * black_full);
        EXPECT_GT(black_culled, black_full + 0.1) << what;
        EXPECT_LT(black_culled, 0.6) << what;
      }
}

TEST(SimRender, OverviewShowsTheScene) {
  Simulation sim(testOptions());
  const cv::Mat overview = sim.overviewImage();
  EXPECT_EQ(overview.size(), cv::Size(sim.options().overview_width_px, sim.options().overview_height_px));
  EXPECT_GT(cv::mean(overview)[0], 15.0);
}

// The wall-clock world (the GUI's): its camera renders the endoscope frames and the overview on the camera's
// threads while the simulation thread keeps stepping the physics, so joint states keep coming during a
// render; frames arrive with pixels, in order, stamped no later than the world's time; overviews arrive.
TEST(SimRender, TheRealTimeWorldStepsItsPhysicsWhileItsCameraRenders) {
  BackendOptions o;  // the realistic world, as `pivot gui` runs it (its renders are the heavier)
  o.realtime = true;
  o.overview_rate_hz = 10.0;  // the GUI's
  runtime::Backends b = makeBackends(o);
  // The first frame, whenever it comes: the camera's first render loads and compiles the GL driver, which a
  // loaded machine makes slow (and which holds the dynamic loader's lock, so the world may wait then too).
  runtime::Frame first;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!(b.camera->latestFrame(first) && !first.image.empty()) && std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_FALSE(first.image.empty()) << "no endoscope frame in 60 s";
  // Then 1.5 s of frames and joint states.
  std::uint64_t last_frame = first.sequence, last_state = 0;
  int frames = 0, states = 0;
  double max_state_gap_ms = 0.0;
  const auto start = std::chrono::steady_clock::now();
  auto last_state_wall = start;
  const auto end = start + std::chrono::milliseconds(1500);
  while (std::chrono::steady_clock::now() < end) {
    runtime::JointState state;
    if (b.robot->latestJointState(state) && state.sequence != last_state) {
      const auto now = std::chrono::steady_clock::now();
      if (states > 0) {
        max_state_gap_ms = std::max(max_state_gap_ms, std::chrono::duration<double, std::milli>(now - last_state_wall).count());
      }
      last_state_wall = now;
      last_state = state.sequence;
      ++states;
    }
    runtime::Frame frame;
    if (b.camera->latestFrame(frame) && frame.sequence != last_frame) {
      EXPECT_GT(frame.sequence, last_frame);
      EXPECT_EQ(frame.image.size(), b.camera->cameraModel().size());
      EXPECT_LE(frame.time_s, b.clock->now());
      last_frame = frame.sequence;
      ++frames;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  std::printf("after the first frame: %d frames, %d joint states in 1.5 s; the longest wait for a joint state %.1f ms\n",
              frames, states, max_state_gap_ms);
  // Frames keep coming and the physics keeps stepping (a loaded machine slows both; no rate is asserted).
  EXPECT_GE(frames, 2);
  EXPECT_GE(states, 50);
  cv::Mat overview;
  while (overview.empty() && std::chrono::steady_clock::now() < give_up) {
    overview = b.world->overviewImage();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_FALSE(overview.empty());
  EXPECT_EQ(overview.type(), CV_8UC3);
}

}  // namespace
}  // namespace pivot::sim
