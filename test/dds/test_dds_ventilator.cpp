// The ventilator backend ros2[:TOPIC]: pivot_msgs/VentilatorCycle from a bridge (here a peer in the same
// process) becomes the runtime's VentilatorPort, each onset on the runtime's clock as (arrival − delay);
// malformed cycles are refused and counted, the last good one stays. Through the factory by name.
#include "dds_test_env.hpp"
#include "test_dds_peers.hpp"
#include "test_dds_support.hpp"

#include <pivot/dds/backends.hpp>
#include <pivot/dds/peers.hpp>
#include <pivot/dds/ventilator_backend.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

namespace pivot::dds {
namespace {

using test::waitFor;

class DdsVentilatorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { test::useLoopback(); }
  void SetUp() override {
    domain_ = std::make_shared<Domain>(test::testDomainId());
    clock_ = std::make_shared<test::SteadyClock>();
    topic_ = "/" + test::testNamespace("pivot") + "/ventilator";
  }
  std::shared_ptr<Domain> domain_;
  std::shared_ptr<test::SteadyClock> clock_;
  std::string topic_;
};

TEST_F(DdsVentilatorTest, CyclesArriveOnTheRuntimesClockAndBadOnesAreRefused) {
  auto ventilator = makeRos2Ventilator(domain_, topic_, clock_);
  EXPECT_EQ(ventilator->name(), "ros2:" + topic_);
  VentilatorPublisher publisher(domain_, topic_);
  ASSERT_TRUE(waitFor([&] { return publisher.matchedReaders() > 0; })) << "discovery";
  servo::VentilatorSync sync;
  EXPECT_FALSE(ventilator->latestSync(sync)) << "nothing before the first cycle";

  // The sender's clock is far from ours (stamp 1e9 s): only arrival − delay counts.
  double before = clock_->now();
  publisher.publish({1e9, 7, 5.0, 0.2});
  ASSERT_TRUE(waitFor([&] { return ventilator->stats().cycles_received == 1; }));
  double after = clock_->now();
  ASSERT_TRUE(ventilator->latestSync(sync));
  EXPECT_TRUE(sync.valid);
  EXPECT_EQ(sync.sequence, 7u);
  EXPECT_DOUBLE_EQ(sync.period_s, 5.0);
  EXPECT_GE(sync.cycle_start_s, before - 0.2);
  EXPECT_LE(sync.cycle_start_s, after - 0.2);
  // Its phase on our clock, as the session computes it.
  const double phase = servo::ventilatorPhase(sync.cycle_start_s, sync.period_s, after);
  EXPECT_NEAR(phase, 2 * std::numbers::pi * (after - sync.cycle_start_s) / 5.0, 1e-9);

  // Refused, each for its own reason: the accepted cycle stays.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<std::pair<VentilatorCycleSample, std::string>> bad{
      {{0, 8, nan, 0.0}, "period"},  {{0, 8, 0.0, 0.0}, "period"},  {{0, 8, 61.0, 0.0}, "period"},
      {{0, 8, 5.0, -0.1}, "delay"},  {{0, 8, 5.0, 5.0}, "delay"},   {{0, 8, 5.0, nan}, "delay"},
      {{0, 7, 5.0, 0.0}, "sequence"}, {{0, 3, 5.0, 0.0}, "sequence"}};
  for (std::size_t k = 0; k < bad.size(); ++k) {
    publisher.publish(bad[k].first);
    ASSERT_TRUE(waitFor([&] { return ventilator->stats().cycles_refused == k + 1; })) << "bad cycle " << k;
    EXPECT_NE(ventilator->stats().last_refusal.find(bad[k].second), std::string::npos)
        << ventilator->stats().last_refusal;
  }
  ASSERT_TRUE(ventilator->latestSync(sync));
  EXPECT_EQ(sync.sequence, 7u);
  EXPECT_EQ(ventilator->stats().cycles_received, 1u);

  // The next breath.
  before = clock_->now();
  publisher.publish({1e9 + 5, 8, 4.0, 0.0});
  ASSERT_TRUE(waitFor([&] { return ventilator->stats().cycles_received == 2; }));
  after = clock_->now();
  ASSERT_TRUE(ventilator->latestSync(sync));
  EXPECT_EQ(sync.sequence, 8u);
  EXPECT_DOUBLE_EQ(sync.period_s, 4.0);
  EXPECT_GE(sync.cycle_start_s, before);
  EXPECT_LE(sync.cycle_start_s, after);
}

TEST_F(DdsVentilatorTest, ByNameThroughTheFactory) {
  runtime::BackendFactory factory;
  registerBackends(factory);
  runtime::BackendRequest request;
  request.model = &test::lbrModel();
  request.options["domain"] = std::to_string(test::testDomainId());
  request.options["wait_s"] = "0.2";
  request.robot = "lbr:" + test::testNamespace("nobody");
  // An unknown ventilator is refused before anything waits for the robot.
  request.ventilator = "serial:/dev/ttyS0";
  try {
    factory.make(request);
    ADD_FAILURE() << "an unknown ventilator backend was accepted";
  } catch (const runtime::BackendError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown ventilator backend 'serial:/dev/ttyS0' (known: none, ros2)"),
              std::string::npos)
        << e.what();
  }
  const std::vector<std::string> schemes = factory.ventilatorSchemes();
  ASSERT_EQ(schemes.size(), 2u);
  EXPECT_EQ(schemes[0].rfind("none", 0), 0u);
  EXPECT_EQ(schemes[1].rfind("ros2", 0), 0u);

  // With an arm and a camera answering, ros2:TOPIC gives the port, and it does not wait for a breath.
  const std::string ns = test::testNamespace("lbr");
  const std::string image_topic = "/" + test::testNamespace("scope") + "/image_raw";
  test::ArmAndCameraPeers peers(sharedDomain(test::testDomainId()), ns, image_topic);
  request.robot = "lbr:" + ns;
  request.camera = "ros2:" + image_topic;
  request.ventilator = "ros2:" + topic_;
  request.options["wait_s"] = "10";
  std::string error;
  runtime::Backends b;
  try {
    b = factory.make(request);
  } catch (const runtime::BackendError& e) {
    error = e.what();
  }
  peers.stop();
  ASSERT_TRUE(error.empty()) << error;
  ASSERT_TRUE(b.ventilator);
  EXPECT_EQ(b.ventilator->name(), "ros2:" + topic_);
  servo::VentilatorSync sync;
  EXPECT_FALSE(b.ventilator->latestSync(sync)) << "no breath yet: the port is there, the compensation off";
  EXPECT_FALSE(b.world);
}

}  // namespace
}  // namespace pivot::dds
