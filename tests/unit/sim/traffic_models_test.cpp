#include "s2d/sim_harness/traffic_models.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace s2d::sim {
namespace {

constexpr double kNoLeader = std::numeric_limits<double>::infinity();

TEST(Idm, FreeRoadAcceleratesToTheDesiredSpeed) {
  IdmParams p;
  EXPECT_DOUBLE_EQ(idm_acceleration(p, 0.0, kNoLeader, 0.0), p.max_accel);
  EXPECT_NEAR(idm_acceleration(p, p.desired_speed, kNoLeader, 0.0), 0.0, 1e-12);
  // Half the desired speed: a (1 - 0.5^4) = 1.5 * 0.9375.
  EXPECT_NEAR(idm_acceleration(p, 5.0, kNoLeader, 0.0), 1.40625, 1e-12);
  EXPECT_LT(idm_acceleration(p, 12.0, kNoLeader, 0.0), 0.0);  // too fast: slows down
}

TEST(Idm, InteractionTermByHand) {
  IdmParams p;
  // v = 10, leader 8, gap 20: s* = 2 + 15 + 10 * 2 / (2 sqrt(3)) = 22.7735
  const double s_star = 2.0 + 15.0 + 20.0 / (2.0 * std::sqrt(3.0));
  const double expected = 1.5 * (1.0 - 1.0 - (s_star / 20.0) * (s_star / 20.0));
  EXPECT_NEAR(idm_acceleration(p, 10.0, 20.0, 8.0), expected, 1e-9);
}

TEST(Idm, StandingQueueHoldsTheMinimumGap) {
  IdmParams p;
  // At rest behind a standing leader exactly s0 away the model neither creeps nor brakes
  // beyond the free-road term: a = a_max (1 - 0 - 1) = 0.
  EXPECT_NEAR(idm_acceleration(p, 0.0, p.min_gap, 0.0), 0.0, 1e-12);
  EXPECT_LT(idm_acceleration(p, 0.0, 1.0, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(idm_acceleration(p, 5.0, 0.0, 0.0), -p.max_decel);
  EXPECT_GE(idm_acceleration(p, 20.0, 0.5, 0.0), -p.max_decel);  // clamped to the physical limit
}

TEST(TrafficModels, StoppingAndGapAcceptance) {
  EXPECT_DOUBLE_EQ(stopping_decel(10.0, 25.0), 2.0);
  EXPECT_DOUBLE_EQ(stopping_decel(0.0, 0.0), 0.0);
  EXPECT_TRUE(std::isinf(stopping_decel(1.0, 0.0)));
  GapAcceptance g;
  EXPECT_TRUE(accepts_gap(g, 2.0, 5.0));
  EXPECT_FALSE(accepts_gap(g, 2.0, 4.0));
}

}  // namespace
}  // namespace s2d::sim
