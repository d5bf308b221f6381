#include "s2d/drivers/v2x/lockstep_link.hpp"

#include <gtest/gtest.h>

#include "s2d/platform/alloc_counter.hpp"
#include "v2x_test_util.hpp"

namespace s2d::drivers::v2x {
namespace {

using runtime::v2x::ChannelParams;
using runtime::v2x::FeatureMessage;
using runtime::v2x::LossMode;
using std::chrono::milliseconds;

ChannelParams fixed_channel(double loss = 0.0) {
  ChannelParams p;
  p.model = runtime::v2x::LinkModel::kCv2x;
  p.cv2x_latency_ms = 100.0;
  p.extraction_ms = {40.0, 40.0};
  p.asynchrony_ms = {0.0, 0.0};
  p.decision_ms = {20.0, 20.0};
  p.queueing_ms = {10.0, 10.0};
  p.loss_probability = loss;
  return p;  // 170 ms overall, every time
}

struct Fixture {
  explicit Fixture(const ChannelParams& channel, std::uint64_t seed = 1)
      : medium(clock, {1, 2, 3}, LockstepMedium::Config{channel, seed, 64, 8}) {}
  platform::SimClock clock{platform::TimePoint{milliseconds(1000)}};
  LockstepMedium medium;
  std::unique_ptr<FeatureMessage> rx = std::make_unique<FeatureMessage>();
  runtime::v2x::Bsm bsm_rx;
  platform::TimePoint arrival{};
};

TEST(LockstepLink, BsmReachesEveryOtherAgentAtOnce) {
  Fixture f(fixed_channel());
  ASSERT_TRUE(f.medium.endpoint(1)->publish_bsm(test::make_bsm(1, 1, 1000'000'000)).is_ok());
  for (std::uint32_t id : {2U, 3U}) {
    ASSERT_TRUE(f.medium.endpoint(id)->poll_bsm(f.bsm_rx, f.arrival).is_ok());
    EXPECT_EQ(f.bsm_rx.sender, 1U);
    EXPECT_EQ(f.arrival, f.clock.now());
  }
  EXPECT_FALSE(f.medium.endpoint(1)->poll_bsm(f.bsm_rx, f.arrival).is_ok());
}

TEST(LockstepLink, FeaturesArriveAfterTheModelledLatencyWithContentIntact) {
  Fixture f(fixed_channel());
  auto m = test::make_features(2, 1, 5, f.clock.now().time_since_epoch().count(), 300);
  ASSERT_TRUE(f.medium.endpoint(2)->publish_features(*m).is_ok());
  auto& ep = *f.medium.endpoint(1);
  f.clock.advance(milliseconds(169));
  EXPECT_FALSE(ep.poll_features(*f.rx, f.arrival).is_ok());
  f.clock.advance(milliseconds(1));
  ASSERT_TRUE(ep.poll_features(*f.rx, f.arrival).is_ok());
  EXPECT_EQ(f.arrival, platform::TimePoint{milliseconds(1170)});
  EXPECT_EQ(f.rx->cell_count, 300U);
  for (std::size_t i = 0; i < m->value_count(); ++i) ASSERT_EQ(f.rx->values[i], m->values[i]);
  for (std::size_t i = 0; i < 300; ++i) ASSERT_EQ(f.rx->cell_indices[i], m->cell_indices[i]);
  EXPECT_FALSE(f.medium.endpoint(3)->poll_features(*f.rx, f.arrival).is_ok());
}

TEST(LockstepLink, LossDropsOrReplacesWithNoise) {
  ChannelParams p = fixed_channel(1.0);
  p.loss_mode = LossMode::kDrop;
  Fixture drop(p);
  auto m = test::make_features(2, 1, 5, 0, 50);
  ASSERT_TRUE(drop.medium.endpoint(2)->publish_features(*m).is_ok());
  drop.clock.advance(milliseconds(500));
  EXPECT_FALSE(drop.medium.endpoint(1)->poll_features(*drop.rx, drop.arrival).is_ok());
  EXPECT_EQ(drop.medium.endpoint(1)->counters().features_dropped, 1U);

  p.loss_mode = LossMode::kGaussianNoise;
  p.noise_feature_sigma = 1.0F;
  Fixture noise(p);
  ASSERT_TRUE(noise.medium.endpoint(2)->publish_features(*m).is_ok());
  noise.clock.advance(milliseconds(500));
  ASSERT_TRUE(noise.medium.endpoint(1)->poll_features(*noise.rx, noise.arrival).is_ok());
  EXPECT_EQ(noise.medium.endpoint(1)->counters().features_noised, 1U);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < m->value_count(); ++i) differ += noise.rx->values[i] != m->values[i] ? 1U : 0U;
  EXPECT_GT(differ, m->value_count() / 2);
  EXPECT_EQ(noise.rx->cell_indices[7], m->cell_indices[7]);
}

TEST(LockstepLink, FivePercentLossByDefault) {
  ChannelParams p;  // the paper's defaults
  p.loss_mode = LossMode::kDrop;
  Fixture f(p, 1234);
  auto m = test::make_features(2, 1, 0, 0, 10);
  int delivered = 0;
  for (int i = 0; i < 2000; ++i) {
    m->sequence = static_cast<std::uint32_t>(i);
    ASSERT_TRUE(f.medium.endpoint(2)->publish_features(*m).is_ok());
    f.clock.advance(milliseconds(400));
    while (f.medium.endpoint(1)->poll_features(*f.rx, f.arrival).is_ok()) ++delivered;
  }
  EXPECT_NEAR(2000 - delivered, 100, 30);
}

TEST(LockstepLink, SameSeedSameArrivals) {
  ChannelParams p;
  p.jitter_sigma_ms = 10.0;
  Fixture a(p, 99), b(p, 99);
  auto m = test::make_features(2, 1, 0, 0, 10);
  for (int i = 0; i < 20; ++i) {
    ASSERT_TRUE(a.medium.endpoint(2)->publish_features(*m).is_ok());
    ASSERT_TRUE(b.medium.endpoint(2)->publish_features(*m).is_ok());
    a.clock.advance(milliseconds(400));
    b.clock.advance(milliseconds(400));
    const bool got_a = a.medium.endpoint(1)->poll_features(*a.rx, a.arrival).is_ok();
    const bool got_b = b.medium.endpoint(1)->poll_features(*b.rx, b.arrival).is_ok();
    ASSERT_EQ(got_a, got_b);
    if (got_a) {
      ASSERT_EQ(a.arrival, b.arrival);
    }
  }
}

TEST(LockstepLink, OverflowIsRefusedAndCounted) {
  Fixture f(fixed_channel());
  auto m = test::make_features(2, 1, 0, 0, 10);
  for (int i = 0; i < 8; ++i) ASSERT_TRUE(f.medium.endpoint(2)->publish_features(*m).is_ok());
  EXPECT_EQ(f.medium.endpoint(2)->publish_features(*m).code(), platform::Errc::kCapacityExceeded);
  EXPECT_EQ(f.medium.endpoint(1)->counters().overflows, 1U);
}

TEST(LockstepLink, NoAllocationOnPublishAndPoll) {
  ASSERT_TRUE(platform::counting_active());
  Fixture f(fixed_channel(0.5));
  auto m = test::make_features(2, 1, 0, 0, 500);
  const runtime::v2x::Bsm bsm = test::make_bsm(2, 1, 0);
  platform::AllocationScope scope;
  for (int i = 0; i < 50; ++i) {
    (void)f.medium.endpoint(2)->publish_bsm(bsm);
    (void)f.medium.endpoint(2)->publish_features(*m);
    f.clock.advance(milliseconds(200));
    while (f.medium.endpoint(1)->poll_features(*f.rx, f.arrival).is_ok()) {
    }
    while (f.medium.endpoint(1)->poll_bsm(f.bsm_rx, f.arrival).is_ok()) {
    }
  }
  EXPECT_EQ(scope.count(), 0U);
}

}  // namespace
}  // namespace s2d::drivers::v2x
