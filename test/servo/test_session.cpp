// Servo session state machine without a simulator: synthetic frames, a kinematic arm (q integrates the
// command). Closed-loop behaviour with images is tested in test/apps (simulator scenarios).
#include <pivot/servo/session.hpp>

#include "synthetic_frames.hpp"
#include "test_data.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <numbers>
#include <optional>

namespace pivot::servo {
namespace {

struct Rig {
  robot::RobotModel model = robot::loadEndoscopeRobot(test::urdfPath(), robot::tiltEndoscope());
  vision::CameraModel camera = vision::makeCameraModel(
      (Eigen::Matrix3d() << 400, 0, 240, 0, 400, 240, 0, 0, 1).finished(), vision::Vector5d::Zero(), {480, 480});
  cv::Mat tex = test::texture(900, 11);
  SessionParams params;
  ServoSession session{model, robot::tiltEndoscope(), camera, params};
  JointState js;
  std::uint64_t sequence = 0;
  double t = 0.0;

  explicit Rig(const SessionParams& p = {}) : params(p) {
    js.position = robot::authorsStartConfiguration();
    js.velocity = Eigen::VectorXd::Zero(7);
    js.valid = true;
  }
  Frame frame(double dx, double dy) {
    return Frame{test::endoscopeFrame(tex, 480, dx, dy), t, ++sequence};
  }
  // RCM at the trocar, view 0 stored, servoing towards it.
  void startServoToFirstView() {
    ASSERT_TRUE(session.initialiseRcm(js));
    ASSERT_TRUE(session.capture(frame(0, 0), js));
    ASSERT_TRUE(session.execute(0));
  }
  ControlCommand tick(double dt = 0.005) {
    t += dt;
    js.time_s = t;
    ControlCommand c = session.controlStep(js);
    if (c.q_command.allFinite() && c.q_command.size() == 7) js.position = c.q_command;
    return c;
  }
};

Vector6d twistVz(double vz) {
  Vector6d v = Vector6d::Zero();
  v[2] = vz;
  return v;
}

TEST(ServoSession, RefusesGoalsWithReasonAndChangesNothing) {
  Rig r;
  EXPECT_EQ(r.session.execute(0).reason, Reason::RcmNotInitialised);
  EXPECT_EQ(r.session.setManualTwist(twistVz(0.01), 0).reason, Reason::RcmNotInitialised);
  ASSERT_TRUE(r.session.initialiseRcm(r.js));
  EXPECT_EQ(r.session.execute(0).reason, Reason::UnknownVertex);
  ASSERT_TRUE(r.session.capture(r.frame(0, 0), r.js));
  EXPECT_EQ(r.session.execute(5).reason, Reason::UnknownVertex);
  EXPECT_EQ(r.session.execute(-1).reason, Reason::UnknownVertex);
  const Feedback before = r.session.feedback();
  EXPECT_EQ(before.state, SessionState::Idle);
  EXPECT_EQ(before.current_vertex, 0);
  // Unreachable vertex: a loaded graph without edges and no current vertex.
  ViewGraph g = r.session.graphSnapshot();
  ASSERT_TRUE(r.session.replaceGraph(g));
  EXPECT_EQ(r.session.execute(0).reason, Reason::NoCurrentVertex);
  EXPECT_EQ(r.session.feedback().state, SessionState::Idle);
  EXPECT_EQ(r.session.feedback().target_vertex, -1);
  EXPECT_FALSE(r.session.setManualTwist(Vector6d::Constant(std::numeric_limits<double>::quiet_NaN()), 0));
  EXPECT_STRNE(describe(Reason::NoPath), "");
}

TEST(ServoSession, NanJointStateFaultsWithZeroVelocityAndRefusesGoals) {
  Rig r;
  ASSERT_TRUE(r.session.initialiseRcm(r.js));
  ASSERT_TRUE(r.session.capture(r.frame(0, 0), r.js));
  ASSERT_TRUE(r.session.setManualTwist(twistVz(0.01), r.t));
  EXPECT_TRUE(r.tick().moving);
  const Eigen::VectorXd q_good = r.js.position;  // the last command (the kinematic test arm is there)
  r.js.position[2] = std::numeric_limits<double>::quiet_NaN();
  const ControlCommand c = r.tick();
  EXPECT_FALSE(c.moving);
  EXPECT_TRUE(c.qd_command.isZero(0.0));
  EXPECT_TRUE(c.q_command.isApprox(q_good));  // holds the last commanded position
  EXPECT_EQ(r.session.feedback().state, SessionState::Fault);
  EXPECT_EQ(r.session.feedback().reason, Reason::InvalidJointState);
  EXPECT_EQ(r.session.execute(0).reason, Reason::FaultActive);
  EXPECT_EQ(r.session.setManualTwist(twistVz(0.01), r.t).reason, Reason::FaultActive);
  r.js.position = q_good;
  EXPECT_TRUE(r.session.clearFault());
  EXPECT_EQ(r.session.feedback().state, SessionState::Idle);
}

TEST(ServoSession, ManualTwistMovesAndDeadManStops) {
  Rig r;
  ASSERT_TRUE(r.session.initialiseRcm(r.js));
  ASSERT_TRUE(r.session.setManualTwist(twistVz(0.01), r.t));
  EXPECT_EQ(r.session.feedback().state, SessionState::Manual);
  const Eigen::VectorXd q0 = r.js.position;
  for (int k = 0; k < 20; ++k) EXPECT_TRUE(r.tick().moving);
  EXPECT_GT((r.js.position - q0).norm(), 1e-5);
  // No refresh: after the 0.2 s dead-man timeout the command is exactly zero velocity.
  ControlCommand c;
  for (int k = 0; k < 60; ++k) c = r.tick();
  EXPECT_FALSE(c.moving);
  EXPECT_TRUE(c.qd_command.isZero(0.0));
  // Inserting 10 mm along the shaft keeps the RCM at the trocar.
  EXPECT_LT(r.session.feedback().rcm_deviation_m, 2e-4);
  r.session.cancel();
  EXPECT_EQ(r.session.feedback().state, SessionState::Idle);
}

TEST(ServoSession, ServoesToAStoredViewAndConvergesWithZeroVelocity) {
  Rig r;
  ASSERT_TRUE(r.session.initialiseRcm(r.js));
  ASSERT_TRUE(r.session.capture(r.frame(0, 0), r.js));       // vertex 0
  ASSERT_TRUE(r.session.capture(r.frame(25, -10), r.js));    // vertex 1, overlapping
  const ViewGraph g = r.session.graphSnapshot();
  ASSERT_EQ(g.numViews(), 2);
  ASSERT_TRUE(g.hasEdge(0, 1));
  EXPECT_GT(g.edges()[0].inliers, 25);  // linked by a valid homography, not only by capture order

  ASSERT_TRUE(r.session.execute(0));
  EXPECT_EQ(r.session.feedback().state, SessionState::Servoing);
  EXPECT_EQ(r.session.feedback().path, (std::vector<int>{1, 0}));
  // Teleoperation and capture wait until the servo stops; the refusal changes nothing.
  EXPECT_EQ(r.session.setManualTwist(twistVz(0.01), r.t).reason, Reason::Servoing);
  EXPECT_EQ(r.session.capture(r.frame(0, 0), r.js).reason, Reason::Servoing);
  EXPECT_EQ(r.session.feedback().state, SessionState::Servoing);
  EXPECT_EQ(r.session.graphSnapshot().numViews(), 2);
  // The synthetic image does not move with the arm: showing view 1 first, the servo passes vertex 1
  // (MPD < 5 px), then showing view 0, it converges.
  r.session.processFrame(r.frame(25, -10));
  EXPECT_EQ(r.session.feedback().path_index, 1);
  EXPECT_EQ(r.session.feedback().current_vertex, 1);
  r.session.processFrame(r.frame(3, 0));  // 3 px away: servoing, moving
  EXPECT_TRUE(r.session.feedback().homography_valid);
  EXPECT_NEAR(r.session.feedback().mpd_px, 3.0, 0.5);
  EXPECT_TRUE(r.tick().moving);
  for (int k = 0; k < r.session.params().final_confirm_frames; ++k) r.session.processFrame(r.frame(0, 0));
  EXPECT_EQ(r.session.feedback().state, SessionState::Converged);
  EXPECT_EQ(r.session.feedback().current_vertex, 0);
  const ControlCommand c = r.tick();
  EXPECT_FALSE(c.moving);
  EXPECT_TRUE(c.qd_command.isZero(0.0));
  EXPECT_TRUE(r.session.feedback().task_error.isZero(0.0));  // filter cleared
  EXPECT_GE(r.session.finalMpd().first, 0.0);
  EXPECT_LT(r.session.finalMpd().first, 1.5);
}

// The runtime's frames in flight: a frame handed over before an earlier frame's result moved the servo to the
// next vertex is analysed for the vertex of its hand-off, and its result is then dropped as stale.
TEST(ServoSession, AFrameIsAnalysedForTheGoalOfItsHandOff) {
  Rig r;
  EXPECT_FALSE(r.session.analysisTarget().servoing);  // idle: nothing to analyse for
  EXPECT_FALSE(r.session.analyseFrame(r.frame(0, 0), r.session.analysisTarget()).relevant);
  ASSERT_TRUE(r.session.initialiseRcm(r.js));
  ASSERT_TRUE(r.session.capture(r.frame(0, 0), r.js));     // vertex 0
  ASSERT_TRUE(r.session.capture(r.frame(25, -10), r.js));  // vertex 1
  ASSERT_TRUE(r.session.execute(0));
  ASSERT_EQ(r.session.feedback().path, (std::vector<int>{1, 0}));
  const AnalysisTarget first = r.session.analysisTarget();
  EXPECT_TRUE(first.servoing);
  EXPECT_EQ(first.vertex, 1);
  // Two frames in flight, both handed over while the next vertex is 1.
  const Frame at_vertex_1 = r.frame(25, -10), later = r.frame(25, -10);
  const AnalysisTarget second = r.session.analysisTarget();
  const FrameAnalysis a = r.session.analyseFrame(at_vertex_1, first);
  r.session.applyAnalysis(a);  // MPD < 5 px: the servo passes vertex 1, the goal is vertex 0 now
  ASSERT_EQ(r.session.feedback().path_index, 1);
  EXPECT_EQ(r.session.analysisTarget().vertex, 0);
  EXPECT_NE(r.session.analysisTarget().generation, second.generation);
  // The second frame, analysed only now, is analysed for vertex 1 (it matches it: ~0 px) …
  const FrameAnalysis b = r.session.analyseFrame(later, second);
  EXPECT_TRUE(b.relevant);
  EXPECT_TRUE(b.valid);
  EXPECT_EQ(b.generation, second.generation);
  EXPECT_LT(b.mpd_px, 1.0);
  // … and its result changes nothing: the goal moved on meanwhile.
  r.session.applyAnalysis(b);
  EXPECT_EQ(r.session.feedback().path_index, 1);
  EXPECT_EQ(r.session.feedback().state, SessionState::Servoing);
  EXPECT_NE(r.session.feedback().mpd_px, b.mpd_px);
  // The session's own goal is what the one-argument form analyses for: vertex 0, 25 px away.
  const FrameAnalysis c = r.session.analyseFrame(r.frame(25, -10));
  EXPECT_EQ(c.generation, r.session.analysisTarget().generation);
  EXPECT_GT(c.mpd_px, 10.0);
}

TEST(ServoSession, FinalConvergenceOnTheServoMpdWithThePapersMpdReported) {
  // docs/method.md §D20: final convergence needs MPD_servo below mpd_final_px (1.5 px) on 5 frames.
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.startServoToFirstView());
  EXPECT_DOUBLE_EQ(r.session.params().mpd_final_px, 1.5);
  for (int k = 0; k < 2 * r.session.params().final_confirm_frames; ++k) r.session.processFrame(r.frame(1.75, 0));
  EXPECT_NEAR(r.session.feedback().mpd_px, 1.75, 0.2);
  EXPECT_EQ(r.session.feedback().state, SessionState::Servoing);
  EXPECT_EQ(r.session.finalMpd().first, -1.0);
  EXPECT_EQ(r.session.finalPaperMpd().first, -1.0);
  for (int k = 0; k < r.session.params().final_confirm_frames; ++k) r.session.processFrame(r.frame(0.5, 0));
  EXPECT_EQ(r.session.feedback().state, SessionState::Converged);
  EXPECT_NEAR(r.session.finalMpd().first, 0.5, 0.15);
  // the paper's MPD over the inliers on the same frames: reported, about the same displacement
  EXPECT_GT(r.session.finalPaperMpd().first, 0.0);
  EXPECT_NEAR(r.session.finalPaperMpd().first, 0.5, 0.5);
}

TEST(ServoSession, WatchdogsHoldThenAbort) {
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.startServoToFirstView());
  r.session.processFrame(r.frame(4, 0));
  EXPECT_TRUE(r.tick().moving);
  // Black frames: no valid homography. Within 0.5 s it holds still, after 3 s it aborts.
  const cv::Mat black(480, 480, CV_8UC3, cv::Scalar::all(0));
  ControlCommand c;
  for (int k = 0; k < 700; ++k) {  // 3.5 s at 200 Hz, a frame every 6 ticks
    if (k % 6 == 0) r.session.processFrame(Frame{black, r.t, ++r.sequence});
    c = r.tick();
    if (k == 110) {  // 0.555 s
      EXPECT_FALSE(c.moving);
      EXPECT_TRUE(c.qd_command.isZero(0.0));
      EXPECT_EQ(r.session.feedback().state, SessionState::Servoing);
    }
  }
  EXPECT_FALSE(c.moving);
  EXPECT_EQ(r.session.feedback().state, SessionState::Aborted);
  EXPECT_EQ(r.session.feedback().reason, Reason::HomographyLost);
}

// The divergence watchdog (SessionParams::divergence_*, docs/method.md §divergence): a servo whose image error
// grows away from its lowest since the goal was set is stopped with zero velocity and Reason::Diverging; the
// swings of breathing and a single outlying estimate are not divergence.
TEST(ServoSession, AGrowingImageErrorAbortsAsDivergingWithZeroVelocity) {
  EXPECT_EQ(SessionParams{}.divergence_frames, 0);  // off by default (docs/method.md §divergence)
  SessionParams on;
  on.divergence_frames = 2;
  Rig r(on);
  ASSERT_NO_FATAL_FAILURE(r.startServoToFirstView());
  const SessionParams& p = r.session.params();
  EXPECT_DOUBLE_EQ(p.divergence_rise_px, 12.0);
  EXPECT_EQ(p.divergence_frames, 2);
  // Converging from 20 px to 14 px, then a breathing-like swing of 4 px about it, twice: still servoing.
  for (double dx : {20.0, 18.0, 16.0, 14.0, 18.0, 14.0, 18.0, 14.0}) {
    r.session.processFrame(r.frame(dx, 0));
    ASSERT_TRUE(r.session.feedback().homography_valid) << dx;
    r.tick();
  }
  EXPECT_EQ(r.session.feedback().state, SessionState::Servoing);
  // One estimate 14 px above the lowest, then back: one is not a trend.
  r.session.processFrame(r.frame(28, 0));
  EXPECT_EQ(r.session.feedback().state, SessionState::Servoing);
  r.session.processFrame(r.frame(14, 0));
  EXPECT_TRUE(r.tick().moving);
  // Away from the view (the MPD is 0.97 of the shift on these frames, so the lowest is 13.6 px): 24 px is 9.7
  // above it, 28 px 13.5 (the first past both thresholds), 31 px the second.
  for (double dx : {17.0, 20.0, 24.0, 28.0}) {
    r.session.processFrame(r.frame(dx, 0));
    EXPECT_EQ(r.session.feedback().state, SessionState::Servoing) << dx;
  }
  r.session.processFrame(r.frame(31, 0));
  EXPECT_EQ(r.session.feedback().state, SessionState::Aborted);
  EXPECT_EQ(r.session.feedback().reason, Reason::Diverging);
  EXPECT_STREQ(toString(Reason::Diverging), "diverging");
  const ControlCommand c = r.tick();
  EXPECT_FALSE(c.moving);
  EXPECT_TRUE(c.qd_command.isZero(0.0));
  // Off (0 frames, the default): the same estimates do not stop the servo …
  Rig q;
  ASSERT_NO_FATAL_FAILURE(q.startServoToFirstView());
  for (double dx : {14.0, 17.0, 20.0, 23.0, 26.0, 29.0, 32.0}) q.session.processFrame(q.frame(dx, 0));
  EXPECT_EQ(q.session.feedback().state, SessionState::Servoing);
  EXPECT_TRUE(q.tick().moving);
  // … but a frame without a homography right after them holds at once (not after hold_after_s) …
  const cv::Mat black(480, 480, CV_8UC3, cv::Scalar::all(0));
  q.session.processFrame(Frame{black, q.t, ++q.sequence});
  ControlCommand held = q.tick();
  EXPECT_FALSE(held.moving);
  EXPECT_TRUE(held.qd_command.isZero(0.0));
  EXPECT_EQ(q.session.feedback().state, SessionState::Servoing);
  // … and a valid estimate that is not rising (23 px: less than 12 above the lowest) lets it go on.
  q.session.processFrame(q.frame(24, 0));
  ASSERT_TRUE(q.session.feedback().homography_valid);
  q.tick();  // the task state resets after a hold
  EXPECT_TRUE(q.tick().moving);
  // Without the rise, a lost frame steers on on the last estimates until hold_after_s.
  Rig w;
  ASSERT_NO_FATAL_FAILURE(w.startServoToFirstView());
  for (double dx : {20.0, 18.0, 16.0}) w.session.processFrame(w.frame(dx, 0));
  w.session.processFrame(Frame{black, w.t, ++w.sequence});
  EXPECT_TRUE(w.tick().moving);
  // Bad values are refused with the parameter's name.
  SessionParams bad;
  bad.divergence_ratio = 0.9;
  EXPECT_NE(validateSessionParams(bad).find("divergence_ratio"), std::string::npos);
  bad = {};
  bad.divergence_frames = -1;
  EXPECT_NE(validateSessionParams(bad).find("divergence_frames"), std::string::npos);
}

TEST(ServoSession, FrozenFrameAbortsAsFramesLost) {
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.startServoToFirstView());
  const Frame frozen = r.frame(4, 0);
  for (int k = 0; k < 700; ++k) {
    if (k % 6 == 0) r.session.processFrame(frozen);  // same sequence number: the same frame again
    r.tick();
  }
  EXPECT_EQ(r.session.feedback().state, SessionState::Aborted);
  EXPECT_EQ(r.session.feedback().reason, Reason::FramesLost);
}

TEST(ServoSession, CameraFallingSilentAbortsAsFramesLostNotHomographyLost) {
  // The last valid homography is older than the last frame (here by 0.1 s: one frame it could not match),
  // so its timer runs out first; the cause is still the silent camera.
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.startServoToFirstView());
  r.session.processFrame(r.frame(4, 0));
  for (int k = 0; k < 20; ++k) r.tick();  // 0.1 s
  const cv::Mat black(480, 480, CV_8UC3, cv::Scalar::all(0));
  r.session.processFrame(Frame{black, r.t, ++r.sequence});
  ControlCommand c;
  for (int k = 0; k < 700; ++k) c = r.tick();  // 3.5 s without a frame
  EXPECT_FALSE(c.moving);
  EXPECT_EQ(r.session.feedback().state, SessionState::Aborted);
  EXPECT_EQ(r.session.feedback().reason, Reason::FramesLost);
}

TEST(ServoSession, CancelStopsWithinOneControlPeriod) {
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.startServoToFirstView());
  r.session.processFrame(r.frame(4, 0));
  EXPECT_TRUE(r.tick().moving);
  r.session.cancel();
  const ControlCommand c = r.tick();
  EXPECT_FALSE(c.moving);
  EXPECT_TRUE(c.qd_command.isZero(0.0));
  EXPECT_EQ(r.session.feedback().state, SessionState::Aborted);
  EXPECT_EQ(r.session.feedback().reason, Reason::Cancelled);
  EXPECT_STREQ(toString(r.session.feedback().state), "aborted");
}

}  // namespace
}  // namespace pivot::servo

namespace pivot::servo {
namespace {

// Trocar following in the session (docs/method.md §trocar-following): a lateral wall force, measured only
// as external joint torques τ = J_cᵀ F at the model's RCM point, moves the session's x_trocar towards the
// force while the controller steps; off (the default) or without torques, x_trocar stays where it was
// initialised.
Eigen::Vector3d trocarAfterTeleoperation(bool following, bool with_torque) {
  SessionParams params;
  params.trocar_following = following;
  Rig r;
  ServoSession session{r.model, robot::tiltEndoscope(), r.camera, params};
  EXPECT_TRUE(session.initialiseRcm(r.js));
  const Eigen::Vector3d p0 = session.feedback().p_trocar_world;
  robot::KinematicsData kin(r.model);
  const robot::LinkId optical = r.model.linkId(robot::tiltEndoscope().link_optical);
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, r.model.nq());
  const Eigen::Vector3d F(1.0, 0.0, 0.0);  // N, lateral to the (vertical) shaft
  for (int k = 0; k < 100; ++k) {          // 0.5 s of slow insertion
    EXPECT_TRUE(session.setManualTwist(twistVz(0.001), r.t));
    if (with_torque) {
      robot::forwardKinematics(r.model, kin, r.js.position);
      robot::linkJacobian(r.model, kin, optical, J);  // λ = 1 at the start: the RCM point is x_{i+1}
      r.js.external_torque = J.topRows<3>().transpose() * F;
    }
    r.t += 0.005;
    r.js.time_s = r.t;
    const ControlCommand c = session.controlStep(r.js);
    EXPECT_TRUE(c.moving);
    r.js.position = c.q_command;
  }
  return session.feedback().p_trocar_world - p0;
}

TEST(ServoSessionTrocarFollowing, MovesTheRcmTargetTowardsTheMeasuredWallForceOnlyWhenOn) {
  const Eigen::Vector3d moved = trocarAfterTeleoperation(true, true);
  // K_a (‖F‖ − dead band) = 0.01 × 0.85 = 8.5 mm/s once the 50 ms filter has risen: ≈ 3.8 mm in 0.5 s.
  EXPECT_GT(moved.x(), 2e-3);
  EXPECT_LT(moved.x(), 5e-3);
  EXPECT_LT(std::abs(moved.y()), 0.1 * moved.x());
  EXPECT_EQ(trocarAfterTeleoperation(false, true), Eigen::Vector3d::Zero());   // the paper's fixed RCM
  EXPECT_EQ(trocarAfterTeleoperation(true, false), Eigen::Vector3d::Zero());   // no torque measurement
  EXPECT_FALSE(SessionParams{}.trocar_following);
}

// One 5 ms control step with the external torques of a 1 N wall force along world y at the RCM point
// (λ = 1: x_{i+1}); the arm goes where it was commanded.
ControlCommand stepWithWallForce(Rig& r, ServoSession& session) {
  robot::KinematicsData kin(r.model);
  const robot::LinkId optical = r.model.linkId(robot::tiltEndoscope().link_optical);
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, r.model.nq());
  robot::forwardKinematics(r.model, kin, r.js.position);
  robot::linkJacobian(r.model, kin, optical, J);
  r.js.external_torque = J.topRows<3>().transpose() * Eigen::Vector3d(0.0, 1.0, 0.0);
  r.t += 0.005;
  r.js.time_s = r.t;
  const ControlCommand c = session.controlStep(r.js);
  r.js.position = c.q_command;
  return c;
}

// Teleoperation paused (keys released, then the dead-man timing out): with trocar following on the camera
// holds (zero twist) while the RCM keeps following the measured force; STOP (cancel) gives exactly zero
// velocity. Off (the paper), a paused teleoperation is exactly zero velocity.
TEST(ServoSessionTrocarFollowing, PausedTeleoperationKeepsFollowingUntilStop) {
  for (const bool following : {true, false}) {
    SCOPED_TRACE(following ? "following" : "fixed RCM");
    SessionParams params;
    params.trocar_following = following;
    Rig r;
    ServoSession session{r.model, robot::tiltEndoscope(), r.camera, params};
    ASSERT_TRUE(session.initialiseRcm(r.js));
    ASSERT_TRUE(session.setManualTwist(Vector6d::Zero(), r.t));  // keys pressed and released
    const Eigen::Vector3d p0 = session.feedback().p_trocar_world;
    const auto tick = [&] { return stepWithWallForce(r, session); };
    ControlCommand c;
    for (int k = 0; k < 100; ++k) c = tick();  // 0.5 s: past the 0.2 s dead-man timeout
    ASSERT_EQ(session.feedback().state, SessionState::Manual);
    if (following) {
      EXPECT_TRUE(c.moving);
      EXPECT_GT((session.feedback().p_trocar_world - p0).y(), 1e-3);
    } else {
      EXPECT_FALSE(c.moving);
      EXPECT_TRUE(c.qd_command.isZero(0.0));
      EXPECT_EQ(session.feedback().p_trocar_world, p0);
    }
    session.cancel();  // STOP
    const Eigen::Vector3d stopped = session.feedback().p_trocar_world;
    for (int k = 0; k < 20; ++k) {
      c = tick();
      EXPECT_FALSE(c.moving);
      EXPECT_TRUE(c.qd_command.isZero(0.0));
    }
    EXPECT_EQ(session.feedback().p_trocar_world, stopped);
    EXPECT_EQ(session.feedback().state, SessionState::Idle);
  }
}

}  // namespace
}  // namespace pivot::servo

namespace pivot::servo {
namespace {

// Converged with trocar following on, the view holds (zero camera twist) while the RCM target keeps
// following the measured force, so the arm moves; STOP (cancel) gives exactly zero velocity. Off (the
// paper), converged is exactly zero velocity (ServoesToAStoredViewAndConvergesWithZeroVelocity).
TEST(ServoSessionTrocarFollowing, ConvergedKeepsFollowingUntilStop) {
  SessionParams params;
  params.trocar_following = true;
  Rig r;
  ServoSession session{r.model, robot::tiltEndoscope(), r.camera, params};
  ASSERT_TRUE(session.initialiseRcm(r.js));
  ASSERT_TRUE(session.capture(r.frame(0, 0), r.js));
  ASSERT_TRUE(session.execute(0));
  for (int k = 0; k < session.params().final_confirm_frames; ++k) session.processFrame(r.frame(0, 0));
  ASSERT_EQ(session.feedback().state, SessionState::Converged);
  const Eigen::Vector3d p0 = session.feedback().p_trocar_world;
  const auto tick = [&] { return stepWithWallForce(r, session); };
  ControlCommand c;
  for (int k = 0; k < 100; ++k) c = tick();
  EXPECT_TRUE(c.moving);
  EXPECT_GT((session.feedback().p_trocar_world - p0).y(), 1e-3);  // ≈ 2 mm in 0.5 s (filter rise, dead band)
  EXPECT_EQ(session.feedback().state, SessionState::Converged);
  session.cancel();  // STOP
  c = tick();
  EXPECT_FALSE(c.moving);
  EXPECT_TRUE(c.qd_command.isZero(0.0));
  const Eigen::Vector3d stopped = session.feedback().p_trocar_world;
  for (int k = 0; k < 20; ++k) c = tick();
  EXPECT_TRUE(c.qd_command.isZero(0.0));
  EXPECT_EQ(session.feedback().p_trocar_world, stopped);
  EXPECT_EQ(session.feedback().state, SessionState::Converged);
}

}  // namespace
}  // namespace pivot::servo

namespace pivot::servo {
namespace {

// Respiratory compensation (docs/method.md §respiratory-compensation) on synthetic frames: the camera is still
// and the organs breathe, 3 px × (sin φ − sin φ_v) in the image. The paper's servo sees a view error that comes
// and goes with the breath and converges the first time the breath carries the image through 1.5 px. With the
// compensation the fitted breathing is removed from the task error, and convergence waits for the fit, its
// settling and the gate around the capture's phase.
struct BreathingRig {
  static constexpr double kPeriod = 5.0, kPhaseView = 0.9, kAmplitudePx = 3.0, kFrameDt = 1.0 / 15.0;
  Rig r;
  VentilatorSync sync{0.0, kPeriod, 1, true};
  bool ventilator_on = true;
  double offset_px = 0.0;  ///< a camera error the servo cannot remove (the synthetic image does not follow the arm)
  double offset_x_px = 0.0;  ///< the same, across the breathing's image motion
  explicit BreathingRig(const SessionParams& p) : r(p) {}
  double phase() const { return ventilatorPhase(0.0, kPeriod, r.t); }
  void advanceTo(double t) {
    while (r.t < t) {
      r.tick();
      if (r.t - sync.cycle_start_s >= kPeriod) {  // the ventilator's next cycle onset
        sync.cycle_start_s += kPeriod;
        ++sync.sequence;
      }
      if (ventilator_on) r.session.noteVentilator(sync);
    }
  }
  // Frames until convergence or @p until_s; returns the convergence time (−1: none) and the largest |e_vy| of
  // the filtered task error over its last period.
  std::pair<double, double> servo(double until_s) {
    double worst = 0.0;
    while (r.t < until_s) {
      advanceTo(r.t + kFrameDt);
      r.session.processFrame(r.frame(offset_x_px, offset_px + kAmplitudePx * (std::sin(phase()) - std::sin(kPhaseView))));
      const Feedback f = r.session.feedback();
      if (f.state == SessionState::Converged) return {r.t, worst};
      EXPECT_EQ(f.state, SessionState::Servoing);
      if (f.state != SessionState::Servoing) return {-1.0, worst};
      if (r.t > until_s - kPeriod) worst = std::max(worst, std::abs(f.task_error(1)));
    }
    return {-1.0, worst};
  }
  // The view is captured at the ventilator phase kPhaseView; the servo to it starts there.
  void captureAndExecute() {
    ASSERT_TRUE(r.session.initialiseRcm(r.js));
    advanceTo(kPhaseView / (2 * std::numbers::pi) * kPeriod);
    ASSERT_TRUE(r.session.capture(r.frame(0, 0), r.js));
    ASSERT_TRUE(r.session.execute(0));
  }
};

SessionParams compensated(bool on, double mpd_final_px = SessionParams{}.mpd_final_px) {
  SessionParams p;
  p.breathing_compensation.enabled = on;
  p.mpd_final_px = mpd_final_px;
  return p;
}

TEST(ServoSessionBreathing, CompensationRemovesTheBreathingAndConvergesOnlyNearTheCapturePhase) {
  BreathingRig plain(compensated(false));
  ASSERT_NO_FATAL_FAILURE(plain.captureAndExecute());
  const double t_start = plain.r.t;
  const std::optional<double> captured = plain.r.session.graphSnapshot().view(0).breathing_phase_rad;
  ASSERT_TRUE(captured.has_value()) << "a view captured with a ventilator signal carries its phase";
  EXPECT_NEAR(*captured, BreathingRig::kPhaseView, 0.01);
  const double t_plain = plain.servo(20.0).first;
  ASSERT_GE(t_plain, 0.0);
  EXPECT_LT(t_plain - t_start, 1.0) << "the paper's servo converges while the breath is near the capture";

  BreathingRig comp(compensated(true));
  ASSERT_NO_FATAL_FAILURE(comp.captureAndExecute());
  const auto [t_converged, e_vy_compensated] = comp.servo(30.0);
  ASSERT_GE(t_converged, 0.0) << "converges";
  EXPECT_GE(t_converged - t_start, 2 * BreathingRig::kPeriod - 0.2) << "one period of fit, one of settling";
  // Converged inside the gate: the organs near where they were at the capture (the image displacement at most
  // 20 % of its peak-to-peak 3 px × (1 + sin φ_v)).
  const double displacement_px = BreathingRig::kAmplitudePx * std::abs(std::sin(comp.phase()) - std::sin(BreathingRig::kPhaseView));
  EXPECT_LT(displacement_px, 0.25 * BreathingRig::kAmplitudePx * (1 + std::sin(BreathingRig::kPhaseView)))
      << "phase at convergence " << comp.phase();

  // Over the period before that, the compensated error had the breathing removed; the plain servo's (never
  // allowed to converge) swings with it.
  BreathingRig never(compensated(false, 0.1));
  ASSERT_NO_FATAL_FAILURE(never.captureAndExecute());
  const double e_vy_plain = never.servo(t_converged).second;
  EXPECT_GT(e_vy_plain, 3.0 * e_vy_compensated) << "plain " << e_vy_plain << ", compensated " << e_vy_compensated;
}

// The view at the capture's phase stays 3 px off (inside the gate at least 1.9 px), while elsewhere in the breath
// the organs' displacement cancels it: the gate never confirms, and after gate_timeout_periods the paper's
// criterion on every frame ends the servo.
TEST(ServoSessionBreathing, AGateThatNeverConfirmsFallsBackToEveryFrameAfterItsTimeout) {
  BreathingRig rig(compensated(true));
  rig.offset_px = 3.0;
  ASSERT_NO_FATAL_FAILURE(rig.captureAndExecute());
  const double t_start = rig.r.t;
  const double t_converged = rig.servo(40.0).first;
  const BreathingCompensationParams& bc = rig.r.session.params().breathing_compensation;
  ASSERT_GE(t_converged, 0.0);
  EXPECT_GE(t_converged - t_start, (bc.min_fit_periods + bc.settle_periods + bc.gate_timeout_periods) * BreathingRig::kPeriod - 0.2);
  EXPECT_LT(t_converged - t_start, (bc.min_fit_periods + bc.settle_periods + bc.gate_timeout_periods + 1) * BreathingRig::kPeriod);
  // Converged where the breathing cancels the offset, far from the capture's phase, to the paper's threshold.
  const double mpd_final_px = rig.r.session.params().mpd_final_px;
  EXPECT_LT(std::abs(rig.offset_px + BreathingRig::kAmplitudePx * (std::sin(rig.phase()) - std::sin(BreathingRig::kPhaseView))),
            mpd_final_px);
  EXPECT_DOUBLE_EQ(rig.r.session.feedback().mpd_final_px, mpd_final_px);
}

// On the gate's frames final convergence needs BreathingCompensationParams::mpd_final_px (1.0 px), stricter than
// the paper's 1.5 px, which the gate's fallback applies; the session's own threshold counts when it is the
// stricter. The view is 1.25 px off across the breathing's image motion, so no phase of the breath brings the MPD
// below 1.25 px.
TEST(ServoSessionBreathing, TheGateNeedsTheStricterThreshold) {
  SessionParams loose = compensated(true);
  loose.breathing_compensation.mpd_final_px = loose.mpd_final_px;
  BreathingRig at_paper(loose);
  at_paper.offset_x_px = 1.25;
  ASSERT_NO_FATAL_FAILURE(at_paper.captureAndExecute());
  const double t_start = at_paper.r.t;
  const BreathingCompensationParams& bc = at_paper.r.session.params().breathing_compensation;
  const double t_timeout = t_start + (bc.min_fit_periods + bc.settle_periods + bc.gate_timeout_periods) * BreathingRig::kPeriod;
  const double t_loose = at_paper.servo(40.0).first;
  ASSERT_GE(t_loose, 0.0) << "1.25 px passes 1.5 px";
  EXPECT_LT(t_loose, t_timeout) << "in the gate";
  EXPECT_GT(at_paper.r.session.finalMpd().first, 1.2);
  EXPECT_LT(at_paper.r.session.finalMpd().first, 1.5);

  BreathingRig strict(compensated(true));
  ASSERT_DOUBLE_EQ(strict.r.session.params().breathing_compensation.mpd_final_px, 1.0);
  strict.offset_x_px = 1.25;
  ASSERT_NO_FATAL_FAILURE(strict.captureAndExecute());
  EXPECT_LT(strict.servo(t_timeout - 0.5).first, 0.0) << "1.25 px never passes 1.0 px in the gate";
  EXPECT_TRUE(strict.r.session.feedback().breathing_compensating);
  EXPECT_DOUBLE_EQ(strict.r.session.feedback().mpd_final_px, 1.0);
  const double t_strict = strict.servo(40.0).first;
  ASSERT_GE(t_strict, t_timeout - 0.2) << "the fallback, the paper's 1.5 px on every frame, converges";
  EXPECT_GT(strict.r.session.finalMpd().first, 1.2);
  EXPECT_DOUBLE_EQ(strict.r.session.feedback().mpd_final_px, 1.5);

  SessionParams session_stricter = loose;
  session_stricter.mpd_final_px = 1.2;  // the compensation's 1.5 px is the looser here (it converged above)
  BreathingRig stricter(session_stricter);
  stricter.offset_x_px = 1.25;
  ASSERT_NO_FATAL_FAILURE(stricter.captureAndExecute());
  EXPECT_LT(stricter.servo(t_timeout - 0.5).first, 0.0) << "1.25 px never passes 1.2 px in the gate";
  EXPECT_DOUBLE_EQ(stricter.r.session.feedback().mpd_final_px, 1.2);
}

// The gate's integral (BreathingCompensationParams::gate_integral_gain): the view is 1.25 px off across the
// breathing's image motion and the synthetic image does not follow the arm, so the camera's error in the gate stays
// e₀. Each passage through the gate, once settled, adds gain × e₀ to the servo's input; the offset is bounded by
// max_correction; off (the default), nothing is added.
TEST(ServoSessionBreathing, TheGateIntegralAddsEachPassagesMeanErrorToTheServosInput) {
  const auto filtered_error_at = [](double gain, double max_correction, double periods_after_settling) {
    SessionParams p = compensated(true);
    p.breathing_compensation.gate_integral_gain = gain;
    p.breathing_compensation.max_correction = max_correction;
    p.breathing_compensation.gate_timeout_periods = 0;  // the gate only: no fallback to end the servo
    BreathingRig rig(p);
    rig.offset_x_px = 1.25;
    rig.captureAndExecute();
    const BreathingCompensationParams& bc = rig.r.session.params().breathing_compensation;
    const double t_end =
        rig.r.t + (bc.min_fit_periods + bc.settle_periods + periods_after_settling) * BreathingRig::kPeriod;
    EXPECT_LT(rig.servo(t_end).first, 0.0) << "1.25 px never passes 1.0 px in the gate";
    return rig.r.session.feedback().task_error;
  };
  EXPECT_EQ(SessionParams{}.breathing_compensation.gate_integral_gain, 0.0);
  const Vector6d e0 = filtered_error_at(0.0, 0.1, 3.5);
  ASSERT_GT(std::abs(e0(0)), 1e-3) << e0.transpose();
  // Off: the filtered error is the same a breath later.
  EXPECT_NEAR(filtered_error_at(0.0, 0.1, 4.5)(0), e0(0), 0.05 * std::abs(e0(0)));
  // On: a whole number of passages, each adding gain × e₀ (3 or 4 of them in 3.5 periods after settling).
  const double gain = 0.5;
  const double passages = (filtered_error_at(gain, 0.1, 3.5)(0) - e0(0)) / (gain * e0(0));
  EXPECT_NEAR(passages, std::round(passages), 0.1) << passages;
  EXPECT_GE(std::round(passages), 3.0);
  EXPECT_LE(std::round(passages), 4.0);
  // Bounded: the offset stops at max_correction (the correction itself is ≈ 0 across the breathing's motion).
  const double bound = 0.5 * std::abs(e0(0));
  const double bounded = filtered_error_at(1.0, bound, 6.5)(0) - e0(0);
  EXPECT_NEAR(std::abs(bounded), bound, 0.05 * bound);
  // Bad input.
  BreathingCompensationParams bad;
  bad.gate_integral_gain = -0.1;
  EXPECT_THROW(BreathingCompensator{bad}, std::invalid_argument);
  bad.gate_integral_gain = 1.5;
  EXPECT_THROW(BreathingCompensator{bad}, std::invalid_argument);
}

TEST(ServoSessionBreathing, WithoutAVentilatorSignalTheServoIsThePapers) {
  // The signal stops after the capture: two periods later it is stale, the phase unknown, and the session
  // converges as the paper's servo does on a still image.
  BreathingRig stale(compensated(true));
  ASSERT_NO_FATAL_FAILURE(stale.captureAndExecute());
  stale.ventilator_on = false;
  const double t_stale = stale.sync.cycle_start_s + 2 * BreathingRig::kPeriod;  // ventilator_timeout_periods
  while (stale.r.session.feedback().state == SessionState::Servoing && stale.r.t < 30.0) {
    stale.advanceTo(stale.r.t + BreathingRig::kFrameDt);
    stale.r.session.processFrame(stale.r.frame(0, 0));  // a still image: no breathing to see
  }
  EXPECT_EQ(stale.r.session.feedback().state, SessionState::Converged);
  EXPECT_GE(stale.r.t, t_stale) << "compensation waits for its fit while the signal is fresh";
  EXPECT_LT(stale.r.t, t_stale + 1.0) << "then the paper's criterion applies at once";
  // Only malformed signals: ignored, and a view captured then has no phase.
  Rig r(compensated(true));
  ASSERT_TRUE(r.session.initialiseRcm(r.js));
  r.session.noteVentilator(VentilatorSync{std::nan(""), 5.0, 1, true});
  r.session.noteVentilator(VentilatorSync{0.0, -1.0, 2, true});
  r.session.noteVentilator(VentilatorSync{0.0, 5.0, 3, false});
  ASSERT_TRUE(r.session.capture(r.frame(0, 0), r.js));
  EXPECT_FALSE(r.session.graphSnapshot().view(0).breathing_phase_rad.has_value());
}

}  // namespace
}  // namespace pivot::servo
