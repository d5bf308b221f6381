// The channel model against values computed by hand from the paper's formulas
// (Section III-A): PL = 28 + 22 log10(d) + 20 log10(f_c); propagation = size / (b log2(1 +
// 10^(0.1 (p_tx - PL - p_noise)))).

#include "s2d/runtime/v2x/channel_model.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace s2d::runtime::v2x {
namespace {

TEST(ChannelModel, PathLossAt100MetresAndCarrier5p9GHz) {
  // 28 + 22 * 2 + 20 * log10(5.9) = 28 + 44 + 15.417 = 87.417 dB
  EXPECT_NEAR(path_loss_db(100.0, 5.9), 87.417, 1e-3);
  // 28 + 0 + 15.417 at the 1 m floor, and below it
  EXPECT_NEAR(path_loss_db(1.0, 5.9), 43.417, 1e-3);
  EXPECT_NEAR(path_loss_db(0.0, 5.9), 43.417, 1e-3);
}

TEST(ChannelModel, DsrcPropagationHandValue) {
  // 125 000 B = 1e6 bit at 20 MHz, 100 m, noise -100 dBm:
  // SNR = 23 - 87.417 + 100 = 35.583 dB = 3615.4; log2(3616.4) = 11.820 bit/s/Hz;
  // rate 236.4 Mbit/s; 1e6 / 236.4e6 s = 4.230 ms.
  const double t = dsrc_propagation_ms(125000, 20e6, 23.0, path_loss_db(100.0, 5.9), -100.0);
  EXPECT_NEAR(t, 4.230, 1e-3);
}

TEST(ChannelModel, BandwidthIsSharedAmongNeighbours) {
  ChannelParams p;
  p.bandwidth_mhz = 10.0;
  p.neighbours = 2;
  const double noise = -95.0;
  MessageContext m{65536, 50.0, &noise};
  ChannelRng rng(1);
  const LatencyTerms t = sample_latency(p, m, rng);
  // b = 5 MHz; PL(50 m) = 80.794 dB; SNR = 37.206 dB; 524288 bit / (5e6 * 12.359) = 8.484 ms
  EXPECT_NEAR(t.bandwidth_per_agent_mhz, 5.0, 1e-12);
  EXPECT_NEAR(t.path_loss_db, 80.794, 1e-3);
  EXPECT_NEAR(t.snr_db, 37.206, 1e-3);
  EXPECT_NEAR(t.propagation_ms, 8.484, 1e-3);
  EXPECT_EQ(t.network_ms, 0.0);
  EXPECT_EQ(t.transmission_ms, t.propagation_ms);
}

TEST(ChannelModel, NarrowBandFarAndQuiet) {
  // 1 MB at 1 MHz, 300 m, -110 dBm: PL = 97.914, SNR = 35.086 dB, 686.35 ms
  const double t = dsrc_propagation_ms(1000000, 1e6, 23.0, path_loss_db(300.0, 5.9), -110.0);
  EXPECT_NEAR(t, 686.350, 1e-2);
}

TEST(ChannelModel, Cv2xIsFixedNetworkTime) {
  ChannelParams p;
  p.model = LinkModel::kCv2x;
  p.cv2x_latency_ms = 300.0;
  ChannelRng rng(3);
  const LatencyTerms t = sample_latency(p, MessageContext{100000, 80.0}, rng);
  EXPECT_EQ(t.propagation_ms, 0.0);
  EXPECT_EQ(t.network_ms, 300.0);
  EXPECT_EQ(t.transmission_ms, 300.0);
}

TEST(ChannelModel, DrawsStayInsideThePapersDistributionsAndSum) {
  ChannelParams p;
  ChannelRng rng(42);
  double async_sum = 0.0;
  for (int i = 0; i < 2000; ++i) {
    const LatencyTerms t = sample_latency(p, MessageContext{20000, 60.0}, rng);
    ASSERT_GE(t.extraction_ms, 40.0);
    ASSERT_LT(t.extraction_ms, 50.0);
    ASSERT_GE(t.asynchrony_ms, -100.0);
    ASSERT_LT(t.asynchrony_ms, 100.0);
    ASSERT_GE(t.decision_ms, 20.0);
    ASSERT_LT(t.decision_ms, 30.0);
    ASSERT_GE(t.queueing_ms, 0.0);
    ASSERT_LT(t.queueing_ms, 50.0);
    ASSERT_GE(t.noise_dbm, -110.0);
    ASSERT_LT(t.noise_dbm, -95.0);
    ASSERT_EQ(t.jitter_ms, 0.0);
    ASSERT_NEAR(t.overall_ms,
                t.extraction_ms + t.asynchrony_ms + t.transmission_ms + t.decision_ms + t.queueing_ms, 1e-9);
    async_sum += t.asynchrony_ms;
  }
  EXPECT_NEAR(async_sum / 2000.0, 0.0, 5.0);
}

TEST(ChannelModel, SameSeedSameChannel) {
  ChannelParams p;
  p.jitter_sigma_ms = 20.0;
  ChannelRng a(7), b(7);
  for (int i = 0; i < 50; ++i) {
    EXPECT_EQ(sample_latency(p, MessageContext{1000, 10.0}, a).overall_ms,
              sample_latency(p, MessageContext{1000, 10.0}, b).overall_ms);
  }
}

TEST(ChannelModel, JitterShiftsBothWays) {
  ChannelParams p;
  p.jitter_sigma_ms = 30.0;
  ChannelRng rng(11);
  int early = 0, late = 0;
  for (int i = 0; i < 500; ++i) {
    const double j = sample_latency(p, MessageContext{1000, 10.0}, rng).jitter_ms;
    early += j < 0.0 ? 1 : 0;
    late += j > 0.0 ? 1 : 0;
  }
  EXPECT_GT(early, 150);
  EXPECT_GT(late, 150);
}

TEST(ChannelModel, ExpectedTermsAreTheMeans) {
  ChannelParams p;
  const LatencyTerms t = expected_latency(p, MessageContext{125000, 100.0});
  EXPECT_EQ(t.extraction_ms, 45.0);
  EXPECT_EQ(t.asynchrony_ms, 0.0);
  EXPECT_EQ(t.decision_ms, 25.0);
  EXPECT_EQ(t.queueing_ms, 25.0);
  EXPECT_EQ(t.noise_dbm, -102.5);
}

TEST(ChannelModel, MeasuredStageTimesElapseForRealAndAreNotEmulated) {
  ChannelParams p;
  p.stage_times = StageTimes::kMeasured;
  p.asynchrony_ms = {0.0, 0.0};
  p.queueing_ms = {10.0, 10.0};
  ChannelRng rng(5);
  MessageContext m{1000, 10.0};
  m.measured_extraction_ms = 33.0;
  m.measured_decision_ms = 12.0;
  const LatencyTerms t = sample_latency(p, m, rng);
  EXPECT_EQ(t.extraction_ms, 33.0);
  EXPECT_EQ(t.decision_ms, 12.0);
  EXPECT_NEAR(platform::to_ms(emulated_delay(t, p)), 10.0 + t.transmission_ms, 1e-5);
}

TEST(ChannelModel, NothingArrivesBeforeItWasSent) {
  ChannelParams p;
  LatencyTerms t;
  t.overall_ms = -40.0;
  EXPECT_EQ(emulated_delay(t, p).count(), 0);
}

TEST(ChannelModel, SlotBudgetIsBandwidthTimesFiftyMilliseconds) {
  ChannelParams p;
  p.bandwidth_mhz = 20.0;
  EXPECT_EQ(slot_byte_budget(p), 125000U);  // 20e6 * 0.05 / 8
  p.neighbours = 4;
  EXPECT_EQ(slot_byte_budget(p), 31250U);
}

TEST(ChannelModel, StepsAreFloorOfEstimateOverCycle) {
  ChannelParams p;
  EXPECT_EQ(prediction_steps(99.9, p, 6), 0);
  EXPECT_EQ(prediction_steps(100.0, p, 6), 1);
  EXPECT_EQ(prediction_steps(250.0, p, 6), 2);
  EXPECT_EQ(prediction_steps(-30.0, p, 6), 0);
  EXPECT_EQ(prediction_steps(900.0, p, 6), 6);
  EXPECT_EQ(prediction_steps(std::nan(""), p, 6), 0);
}

}  // namespace
}  // namespace s2d::runtime::v2x
