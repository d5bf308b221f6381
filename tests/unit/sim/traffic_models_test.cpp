#include "s2d/sim_harness/traffic_models.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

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

TEST(TrafficModels, TimeToCoverSpeedsUpThenCruises) {
  constexpr double kA = 1.5, kTop = 10.0;
  // From rest, within the ramp: d = a t^2 / 2, 12 m in 4 s.
  EXPECT_NEAR(time_to_cover(12.0, 0.0, kA, kTop), 4.0, 1e-12);
  // The ramp to 10 m/s takes 20/3 s and 100/3 m; 20 m more at 10 m/s take 2 s.
  EXPECT_NEAR(time_to_cover(100.0 / 3.0 + 20.0, 0.0, kA, kTop), 20.0 / 3.0 + 2.0, 1e-12);
  EXPECT_NEAR(time_to_cover(20.0, kTop, kA, kTop), 2.0, 1e-12);
  // Faster than the top speed: it holds the speed it has.
  EXPECT_NEAR(time_to_cover(20.0, 12.0, kA, kTop), 20.0 / 12.0, 1e-12);
  // Nothing left to drive, and a speed below zero counted as standing.
  EXPECT_EQ(time_to_cover(0.0, 5.0, kA, kTop), 0.0);
  EXPECT_EQ(time_to_cover(-3.0, 5.0, kA, kTop), 0.0);
  EXPECT_NEAR(time_to_cover(12.0, -1.0, kA, kTop), 4.0, 1e-12);
}

TEST(TrafficModels, AGridlockIsARingOfRoadUsersHeldLongEnough) {
  // 7 held by 3, 3 by 9, 9 by 7: a ring, everyone held 6 s.
  std::vector<HeldLink> ring{{7, 3, 6.0}, {3, 9, 6.0}, {9, 7, 6.0}};
  EXPECT_EQ(gridlock_to_clear(ring, 5.0), 2) << "the newest (id 9) leaves";
  EXPECT_EQ(gridlock_to_clear(ring, 6.5), -1) << "not held long enough yet";
  ring[1].held_s = 4.9;
  EXPECT_EQ(gridlock_to_clear(ring, 5.0), -1) << "one member just started to wait: not a ring of waiters";
  ring[1].held_s = 6.0;
  ring[2].may_leave = false;
  EXPECT_EQ(gridlock_to_clear(ring, 5.0), 0) << "an event road user stays: the next newest (id 7) leaves";
  for (HeldLink& l : ring) l.may_leave = false;
  EXPECT_EQ(gridlock_to_clear(ring, 5.0), -1) << "nobody may leave";

  // A queue: 4 behind 5 behind 6, and 6 waits for a body that is not a road user here (an
  // agent, or nobody): no ring, however long they wait.
  const std::vector<HeldLink> queue{{4, 5, 60.0}, {5, 6, 60.0}, {6, 99, 60.0}};
  EXPECT_EQ(gridlock_to_clear(queue, 5.0), -1);
  const std::vector<HeldLink> unheld{{4, 5, 60.0}, {5, 0, 60.0}};
  EXPECT_EQ(gridlock_to_clear(unheld, 5.0), -1);

  // Two queued behind a ring of two (10 <-> 11): only the ring's newest leaves, not the
  // newest of the queue (id 40).
  const std::vector<HeldLink> tail{{40, 30, 9.0}, {30, 10, 9.0}, {10, 11, 9.0}, {11, 10, 9.0}};
  EXPECT_EQ(gridlock_to_clear(tail, 5.0), 3);
  // Two standing nose to nose are the smallest ring.
  EXPECT_EQ(gridlock_to_clear(std::vector<HeldLink>{{2, 1, 5.0}, {1, 2, 5.0}}, 5.0), 0);
  EXPECT_EQ(gridlock_to_clear({}, 5.0), -1);
}

}  // namespace
}  // namespace s2d::sim
