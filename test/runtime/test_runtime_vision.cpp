// The runtime's vision worker on test doubles of the ports (SIFT on synthetic frames: integration, not run
// under the sanitizers): the newest-frame policy, the pipeline of frames in flight, and determinism on a
// simulated clock.
#include "runtime_rig.hpp"

namespace pivot {
namespace {

using servo::SessionState;
using test::Rig;

TEST(Runtime, VisionWorkerTakesTheNewestFrameAndDropsTheRest) {
  runtime::RuntimeOptions options;
  options.vision_latency_s = 0.1;  // three 30 Hz frames per analysis
  Rig rig(/*still_robot=*/true, options);
  rig.startServo(12.0, 0.0);
  rig.rt->runFor(2.0);
  const runtime::Telemetry t = rig.rt->telemetry();
  ASSERT_EQ(t.session.state, SessionState::Servoing) << servo::describe(t.session.reason);
  EXPECT_GE(t.frames_seen, 59u);
  EXPECT_LE(t.frames_seen, 61u);
  // One analysis per 0.1 s (plus the first), the other frames dropped — never queued.
  EXPECT_NEAR(static_cast<double>(t.frames_processed), 20.0, 1.0);
  // Every new frame is either handed to the worker or dropped; at most one is in flight at the end.
  EXPECT_LE(t.frames_processed + t.frames_dropped, t.frames_seen);
  EXPECT_LE(t.frames_seen - (t.frames_processed + t.frames_dropped), 1u);
  EXPECT_GE(t.frames_dropped, 38u);
  // The result of a frame reaches the controller 0.1 s after it was handed over (≤ one frame after capture).
  EXPECT_GE(t.vision_latency_s, 0.1 - 1e-9);
  EXPECT_LE(t.vision_latency_s, 0.1 + 1.0 / 30.0 + 0.005 + 1e-9);
  EXPECT_TRUE(t.session.homography_valid);
  EXPECT_GT(t.session.mpd_px, 5.0);
}

TEST(Runtime, VisionPipelineAnalysesEveryFrameInOrderAtTheLatency) {
  runtime::RuntimeOptions options;
  options.vision_latency_s = 0.1;
  options.vision_pipeline_depth = 4;  // ⌈0.1 s × 30 Hz⌉ + 1: every frame
  Rig rig(/*still_robot=*/true, options);
  rig.startServo(12.0, 0.0);
  // Each tick's newest applied analysis: its frame's capture time never goes back, and it is never older
  // than the latency plus one frame.
  double last_frame_time = -1.0, max_age = 0.0;
  int backwards = 0;
  std::uint64_t first_processed = 0;
  rig.rt->setTickObserver([&](const runtime::Telemetry& t) {
    const double frame_time = t.session.mpd_frame_time_s;
    if (frame_time < 0) return;
    if (frame_time < last_frame_time) ++backwards;
    last_frame_time = frame_time;
    if (first_processed == 0) first_processed = t.frames_processed;
    max_age = std::max(max_age, t.time_s - frame_time);
  });
  rig.rt->runFor(2.0);
  rig.rt->setTickObserver(nullptr);
  const runtime::Telemetry t = rig.rt->telemetry();
  ASSERT_EQ(t.session.state, SessionState::Servoing) << servo::describe(t.session.reason);
  EXPECT_GE(t.frames_seen, 59u);
  // None dropped; all but the (at most four) frames still in flight analysed.
  EXPECT_EQ(t.frames_dropped, 0u);
  EXPECT_LE(t.frames_processed, t.frames_seen);
  EXPECT_LE(t.frames_seen - t.frames_processed, 4u);
  EXPECT_GE(t.frames_seen - t.frames_processed, 3u);  // 0.1 s of frames are always in flight
  EXPECT_EQ(backwards, 0);
  EXPECT_GE(t.vision_latency_s, 0.1 - 1e-9);
  EXPECT_LE(t.vision_latency_s, 0.1 + 1.0 / 30.0 + 0.005 + 1e-9);
  EXPECT_LE(max_age, 0.1 + 2.0 / 30.0 + 0.005 + 1e-9);
  EXPECT_TRUE(t.session.homography_valid);
}

TEST(Runtime, AFullVisionPipelineDropsTheNewFrame) {
  runtime::RuntimeOptions options;
  options.vision_latency_s = 0.2;   // six frames per latency …
  options.vision_pipeline_depth = 2;  // … two in flight: one analysis per 0.1 s
  Rig rig(/*still_robot=*/true, options);
  rig.startServo(12.0, 0.0);
  rig.rt->runFor(2.0);
  const runtime::Telemetry t = rig.rt->telemetry();
  ASSERT_EQ(t.session.state, SessionState::Servoing) << servo::describe(t.session.reason);
  EXPECT_NEAR(static_cast<double>(t.frames_processed), 18.0, 1.0);  // 2 s − 0.2 s of results at 10 Hz
  EXPECT_LE(t.frames_seen - (t.frames_processed + t.frames_dropped), 2u);
  EXPECT_GE(t.frames_dropped, 36u);
  EXPECT_GE(t.vision_latency_s, 0.2 - 1e-9);
  EXPECT_LE(t.vision_latency_s, 0.2 + 1.0 / 30.0 + 0.005 + 1e-9);
}

TEST(Runtime, VisionPipelineDepthOutsideItsRangeIsRefused) {
  for (const int depth : {0, -1, runtime::kMaxVisionPipelineDepth + 1}) {
    runtime::RuntimeOptions options;
    options.vision_pipeline_depth = depth;
    EXPECT_NE(options.validate().find("vision_pipeline_depth"), std::string::npos) << depth;
    EXPECT_THROW(Rig rig(false, options), std::invalid_argument) << depth;
  }
  runtime::RuntimeOptions options;
  options.vision_pipeline_depth = runtime::kMaxVisionPipelineDepth;
  EXPECT_EQ(options.validate(), "");
}

TEST(Runtime, SameInputsGiveTheSameRecording) {
  const auto record = [](int depth) {
    runtime::RuntimeOptions options;
    options.vision_pipeline_depth = depth;
    Rig rig(false, options);
    rig.startServo(10.0, -6.0);
    rig.rt->runFor(1.5);
    return rig.rt->recorder().samples();
  };
  for (const int depth : {1, 4}) {  // one frame in flight, and the pipeline of every frame
    const auto a = record(depth), b = record(depth);
    ASSERT_EQ(a.size(), b.size());
    ASSERT_GT(a.size(), 250u);
    for (std::size_t k = 0; k < a.size(); ++k) {
      ASSERT_EQ(a[k].time_s, b[k].time_s);
      ASSERT_EQ(a[k].q_command, b[k].q_command) << "depth " << depth << ", sample " << k;
      ASSERT_EQ(a[k].task_error, b[k].task_error) << "depth " << depth << ", sample " << k;
    }
  }
}


}  // namespace
}  // namespace pivot
