// The runtime's vision worker on test doubles of the ports (SIFT on synthetic frames: integration, not run
// under the sanitizers): the newest-frame policy and determinism on a simulated clock.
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


TEST(Runtime, SameInputsGiveTheSameRecording) {
  const auto record = [] {
    Rig rig;
    rig.startServo(10.0, -6.0);
    rig.rt->runFor(1.5);
    return rig.rt->recorder().samples();
  };
  const auto a = record(), b = record();
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 250u);
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].time_s, b[k].time_s);
    ASSERT_EQ(a[k].q_command, b[k].q_command) << "sample " << k;
    ASSERT_EQ(a[k].task_error, b[k].task_error) << "sample " << k;
  }
}


}  // namespace
}  // namespace pivot
