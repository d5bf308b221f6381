#include "s2d/runtime/v2x/latency_estimator.hpp"

#include <gtest/gtest.h>

#include "v2x_test_util.hpp"

namespace s2d::runtime::v2x {
namespace {

using std::chrono::milliseconds;
using test::ns;

LatencyEstimator::Params params() {
  LatencyEstimator::Params p;
  p.channel.bandwidth_mhz = 20.0;
  return p;
}

TEST(LatencyEstimator, PhaseOfTheRequestersCycleIsTheAsynchrony) {
  LatencyEstimator est(params());
  // Requester's cycle starts 30 ms after ours; BSM arrives 2 ms later.
  const std::int64_t our_cycle = ns(milliseconds(10'000));
  Bsm bsm = test::make_bsm(7, 1, our_cycle + ns(milliseconds(30)));
  bsm.pose = {100.0, 0.0, 0.0F, 0.0F};
  est.observe(bsm, platform::TimePoint{platform::Duration{bsm.generation_ns + ns(milliseconds(2))}});
  const Pose2D own{0.0, 0.0, 0.0F, 0.0F};
  const LatencyEstimate e = est.estimate(7, own, platform::TimePoint{platform::Duration{our_cycle}}, 125000);
  EXPECT_TRUE(e.known_requester);
  EXPECT_TRUE(e.clock_synchronised);
  EXPECT_NEAR(e.terms.asynchrony_ms, 30.0, 1e-9);
  // 45 + 30 + propagation(125 kB, 100 m, -102.5 dBm) + 25 + 25
  const double prop = dsrc_propagation_ms(125000, 20e6, 23.0, path_loss_db(100.0, 5.9), -102.5);
  EXPECT_NEAR(e.estimate_ms, 125.0 + prop, 1e-9);
  EXPECT_EQ(e.steps, 1);
}

TEST(LatencyEstimator, PhaseWrapsIntoHalfACycle) {
  LatencyEstimator est(params());
  const std::int64_t our_cycle = ns(milliseconds(10'000));
  const Bsm bsm = test::make_bsm(7, 1, our_cycle - ns(milliseconds(130)));  // = -30 ms phase
  est.observe(bsm, platform::TimePoint{platform::Duration{our_cycle}});
  const LatencyEstimate e = est.estimate(7, bsm.pose, platform::TimePoint{platform::Duration{our_cycle}}, 1000);
  EXPECT_NEAR(e.terms.asynchrony_ms, -30.0, 1e-9);
}

TEST(LatencyEstimator, UnsynchronisedClockFallsBackToThePrior) {
  LatencyEstimator est(params());
  const std::int64_t now = ns(milliseconds(10'000));
  const Bsm bsm = test::make_bsm(7, 1, now + ns(milliseconds(40)));  // from the future
  est.observe(bsm, platform::TimePoint{platform::Duration{now}});
  const LatencyEstimate e = est.estimate(7, bsm.pose, platform::TimePoint{platform::Duration{now}}, 1000);
  EXPECT_FALSE(e.clock_synchronised);
  EXPECT_EQ(e.terms.asynchrony_ms, 0.0);
  EXPECT_EQ(est.unsynchronised_bsms(), 1U);
}

// Stamps at the ends of the int64 range (a peer's clock gone wrong, or a forged BSM) count as
// unsynchronised; neither the age nor the phase overflows (UBSan in the asan preset).
TEST(LatencyEstimator, StampsAtTheEndsOfTheRangeAreUnsynchronisedNotOverflowed) {
  LatencyEstimator est(params());
  const std::int64_t now = ns(milliseconds(10'000));
  est.observe(test::make_bsm(7, 1, INT64_MIN), platform::TimePoint{platform::Duration{now}});
  est.observe(test::make_bsm(8, 1, INT64_MAX), platform::TimePoint{platform::Duration{now}});
  EXPECT_EQ(est.unsynchronised_bsms(), 2U);
  const LatencyEstimate e = est.estimate(7, Pose2D{}, platform::TimePoint{platform::Duration{INT64_MAX}}, 1000);
  EXPECT_FALSE(e.clock_synchronised);
  // The phase alone, of a synchronised peer whose stamps sit near the top of the range.
  LatencyEstimator late(params());
  const std::int64_t top = INT64_MAX - ns(milliseconds(5));
  const Bsm bsm = test::make_bsm(9, 1, top - ns(milliseconds(130)));
  late.observe(bsm, platform::TimePoint{platform::Duration{top}});
  const LatencyEstimate p = late.estimate(9, bsm.pose, platform::TimePoint{platform::Duration{top}}, 1000);
  EXPECT_TRUE(p.clock_synchronised);
  EXPECT_NEAR(p.terms.asynchrony_ms, -30.0, 1e-6);
}

TEST(LatencyEstimator, Cv2xLatencyGivesMoreSteps) {
  LatencyEstimator::Params p = params();
  p.channel.model = LinkModel::kCv2x;
  p.channel.cv2x_latency_ms = 400.0;
  LatencyEstimator est(p);
  const LatencyEstimate e = est.estimate(99, Pose2D{}, platform::TimePoint{}, 1000);
  EXPECT_FALSE(e.known_requester);
  EXPECT_NEAR(e.estimate_ms, 45.0 + 400.0 + 25.0 + 25.0, 1e-9);
  EXPECT_EQ(e.steps, 4);
}

}  // namespace
}  // namespace s2d::runtime::v2x
