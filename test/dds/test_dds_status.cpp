// pivot on the bus: ServoStatus on rt/pivot/status and the capture / execute / stop / clear_fault
// request topics, between two endpoints on loopback.
#include "dds_test_env.hpp"

#include <pivot/dds/peers.hpp>

#include <gtest/gtest.h>

#include <atomic>

namespace pivot::dds {
namespace {

using test::waitFor;

class DdsStatus : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { test::useLoopback(); }
  void SetUp() override { domain_ = std::make_shared<Domain>(test::testDomainId()); }
  std::shared_ptr<Domain> domain_;
};

TEST_F(DdsStatus, StatusFromTheSessionFeedbackArrives) {
  const std::string topic = "/" + test::testNamespace("pivot") + "/status";
  StatusSubscriber subscriber(domain_, topic);
  StatusPublisher publisher(domain_, topic);
  servo::Feedback feedback;
  feedback.state = servo::SessionState::Aborted;
  feedback.reason = servo::Reason::FramesLost;
  feedback.current_vertex = 1;
  feedback.target_vertex = 3;
  feedback.mpd_px = 7.5;
  feedback.rcm_deviation_m = 0.0012;
  feedback.lambda = 0.75;
  feedback.task_error << 1, 2, 3, 4, 5, 6;
  feedback.time_s = 12.0;
  ServoStatusSample sent = statusFromFeedback(feedback, 1234.5);
  sent.refused_frames = 2;
  sent.last_refusal = "image encoding 'yuv422'";
  // Reliable, keep-last 10: a status published before discovery completes may be missed; publish until seen.
  ASSERT_TRUE(waitFor([&] {
    publisher.publish(sent);
    return subscriber.received() > 0;
  }));
  ServoStatusSample got;
  ASSERT_TRUE(subscriber.latest(got));
  EXPECT_EQ(got.state, servo::toString(servo::SessionState::Aborted));
  EXPECT_EQ(got.reason, "frames_lost");
  EXPECT_EQ(got.current_vertex, 1);
  EXPECT_EQ(got.target_vertex, 3);
  EXPECT_DOUBLE_EQ(got.mpd_px, 7.5);
  EXPECT_DOUBLE_EQ(got.rcm_deviation_m, 0.0012);
  EXPECT_DOUBLE_EQ(got.lambda, 0.75);
  EXPECT_DOUBLE_EQ(got.task_error[5], 6.0);
  EXPECT_DOUBLE_EQ(got.time_s, 12.0);
  EXPECT_NEAR(got.stamp_s, 1234.5, 1e-9);
  EXPECT_EQ(got.refused_frames, 2u);
  EXPECT_EQ(got.last_refusal, "image encoding 'yuv422'");
}

TEST_F(DdsStatus, RequestsReachTheirHandlers) {
  const std::string prefix = "/" + test::testNamespace("pivot");
  std::atomic<int> captures{0}, stops{0}, clears{0}, target{-1};
  RequestSubscriber subscriber(domain_, {.capture = [&] { ++captures; },
                                         .execute = [&](int t) { target = t; },
                                         .stop = [&] { ++stops; },
                                         .clear_fault = [&] { ++clears; }},
                               prefix);
  RequestPublisher publisher(domain_, prefix);
  ASSERT_TRUE(waitFor([&] { return publisher.matched(); }));
  publisher.capture();
  publisher.execute(4);
  publisher.stop();
  publisher.clearFault();
  ASSERT_TRUE(waitFor([&] { return captures == 1 && target == 4 && stops == 1 && clears == 1; }))
      << captures << " " << target << " " << stops << " " << clears;
}

}  // namespace
}  // namespace pivot::dds
