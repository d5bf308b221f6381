// The safety gate: each limit and each transition is made to fire, and the counters say
// so. Built twice: into can_unit_tests, and with --coverage into can_gate_coverage, whose
// CTest test requires 100 % line coverage of safety_gate.cpp (gcovr).

#include "s2d/drivers/can/safety_gate.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace s2d::drivers::can {
namespace {

using platform::TimePoint;
using runtime::ActuationCommand;
using std::chrono::milliseconds;

constexpr double kRate = 50.0;
constexpr milliseconds kFrame{20};

TimePoint at(std::int64_t ms) { return TimePoint{milliseconds(ms)}; }

class GateTest : public ::testing::Test {
 protected:
  // A command published at `t_ms` about data taken `age_ms` earlier.
  ActuationCommand command(std::int64_t t_ms, double steer, double throttle, double brake, std::int64_t age_ms = 30) {
    ActuationCommand c;
    c.sequence = ++sequence_;
    c.plan_stamp = at(t_ms - age_ms);
    c.plan_valid = true;
    c.steer = steer;
    c.throttle = throttle;
    c.brake = brake;
    return c;
  }
  // Two fresh valid commands 100 ms apart: the gate engages on the second.
  void engage(double steer = 0.0, double throttle = 0.0) {
    gate_.on_command(command(now_, steer, throttle, 0.0), at(now_));
    ASSERT_NE(gate_.state(), GateState::kEngaged);
    frames(5);
    gate_.on_command(command(now_, steer, throttle, 0.0), at(now_));
    ASSERT_EQ(gate_.state(), GateState::kEngaged);
  }
  // Runs n frames (20 ms apart), returns the last output.
  GatedCommand frames(int n) {
    GatedCommand out;
    for (int i = 0; i < n; ++i) {
      out = gate_.next(at(now_));
      now_ += kFrame.count();
    }
    return out;
  }
  // Keeps the heartbeat and a fresh plan going for `cycles` decision cycles of 5 frames.
  GatedCommand drive(int cycles, double steer, double throttle, double brake) {
    GatedCommand out;
    for (int i = 0; i < cycles; ++i) {
      gate_.on_command(command(now_, steer, throttle, brake), at(now_));
      out = frames(5);
    }
    return out;
  }

  SafetyGate gate_{kRate};
  std::uint64_t sequence_ = 0;
  std::int64_t now_ = 1000;
};

TEST_F(GateTest, StartsInStandbyWithBrakeHeldAndNoThrottle) {
  const GatedCommand out = frames(3);
  EXPECT_EQ(gate_.state(), GateState::kStandby);
  EXPECT_FALSE(gate_.controls_allowed());
  EXPECT_EQ(out.mode, CommandMode::kStandby);
  EXPECT_DOUBLE_EQ(out.throttle, 0.0);
  EXPECT_DOUBLE_EQ(out.steer, 0.0);
  EXPECT_DOUBLE_EQ(out.brake, kLimits.standby_brake);
  // Nothing has come yet: both freshness flags are up.
  EXPECT_EQ(gate_.take_status_flags(), status_flag::kPlanStale | status_flag::kHeartbeatLost);
  EXPECT_EQ(gate_.total_interventions(), 0U);
}

TEST_F(GateTest, EngagesOnlyAfterTwoFreshValidCommands) {
  gate_.on_command(command(now_, 0.0, 0.2, 0.0), at(now_));
  EXPECT_EQ(gate_.state(), GateState::kStandby);
  EXPECT_EQ(frames(1).throttle, 0.0);
  gate_.on_command(command(now_, 0.0, 0.2, 0.0), at(now_));
  EXPECT_EQ(gate_.state(), GateState::kEngaged);
  EXPECT_EQ(gate_.engagements(), 1U);
  const GatedCommand out = frames(1);
  EXPECT_EQ(out.mode, CommandMode::kEngaged);
  EXPECT_EQ(gate_.take_status_flags(), 0);
}

TEST_F(GateTest, AStalePlanDoesNotEngage) {
  for (int i = 0; i < 5; ++i) {
    gate_.on_command(command(now_, 0.0, 0.1, 0.0, /*age_ms=*/250), at(now_));
    frames(5);
  }
  EXPECT_EQ(gate_.state(), GateState::kStandby);
  EXPECT_EQ(gate_.total_interventions(), 0U);  // nothing was engaged, nothing to intervene on
}

TEST_F(GateTest, NoPlanInStandbyResetsTheStreakWithoutCounting) {
  gate_.on_command(command(now_, 0.0, 0.1, 0.0), at(now_));
  ActuationCommand none = command(now_, 0.0, 0.0, 0.0);
  none.plan_valid = false;
  gate_.on_command(none, at(now_));
  gate_.on_command(command(now_, 0.0, 0.1, 0.0), at(now_));
  EXPECT_EQ(gate_.state(), GateState::kStandby);  // the streak started again
  EXPECT_EQ(gate_.count(Intervention::kNoPlan), 0U);
  gate_.on_command(command(now_, 0.0, 0.1, 0.0), at(now_));
  EXPECT_EQ(gate_.state(), GateState::kEngaged);
}

TEST_F(GateTest, SteeringIsRateLimitedPerFrame) {
  engage();
  gate_.on_command(command(now_, 1.0, 0.0, 0.0), at(now_));
  const double step = kLimits.steer_rate_per_s / kRate;  // 0.04
  GatedCommand out = gate_.next(at(now_));
  EXPECT_NEAR(out.steer, step, 1e-12);
  out = gate_.next(at(now_ + 20));
  EXPECT_NEAR(out.steer, 2 * step, 1e-12);
  EXPECT_EQ(gate_.count(Intervention::kSteerRateLimited), 2U);
  // The other direction is limited too.
  gate_.on_command(command(now_ + 40, -1.0, 0.0, 0.0), at(now_ + 40));
  out = gate_.next(at(now_ + 40));
  EXPECT_NEAR(out.steer, step, 1e-12);
  EXPECT_EQ(gate_.count(Intervention::kSteerRateLimited), 3U);
}

TEST_F(GateTest, ThrottleRiseIsLimitedButCutIsImmediate) {
  engage();
  gate_.on_command(command(now_, 0.0, 0.75, 0.0), at(now_));
  const double step = kLimits.throttle_rise_per_s / kRate;
  GatedCommand out = frames(1);
  EXPECT_NEAR(out.throttle, step, 1e-12);
  EXPECT_EQ(gate_.count(Intervention::kThrottleRateLimited), 1U);
  out = drive(6, 0.0, 0.75, 0.0);
  EXPECT_DOUBLE_EQ(out.throttle, 0.75);
  const std::uint64_t limited = gate_.count(Intervention::kThrottleRateLimited);
  EXPECT_EQ(limited, 18U);  // ceil(0.75 / 0.04) = 19 frames to get there, the last one not limited
  gate_.on_command(command(now_, 0.0, 0.0, 1.0), at(now_));
  out = frames(1);
  EXPECT_DOUBLE_EQ(out.throttle, 0.0);
  EXPECT_DOUBLE_EQ(out.brake, 1.0);  // braking is never slowed
  EXPECT_EQ(gate_.count(Intervention::kThrottleRateLimited), limited);
}

TEST_F(GateTest, StalePlanLeadsToAControlledStopWithSteeringHeld) {
  engage(0.2, 0.3);
  GatedCommand out = drive(3, 0.2, 0.3, 0.0);
  EXPECT_NEAR(out.steer, 0.2, 1e-12);
  EXPECT_GT(out.throttle, 0.0);
  // The heartbeat goes on, but the plan stamp stops moving: the planner is stuck.
  const TimePoint frozen = at(now_ - 30);
  int frames_until_stop = 0;
  for (int i = 0; i < 20 && gate_.state() == GateState::kEngaged; ++i) {
    ActuationCommand c = command(now_, 0.2, 0.3, 0.0);
    c.plan_stamp = frozen;
    gate_.on_command(c, at(now_));
    for (int f = 0; f < 5 && gate_.state() == GateState::kEngaged; ++f) {
      out = frames(1);
      ++frames_until_stop;
    }
  }
  ASSERT_EQ(gate_.state(), GateState::kControlledStop);
  EXPECT_EQ(gate_.count(Intervention::kPlanStale), 1U);
  // Stopped at the first frame where the plan was older than 200 ms: 30 ms old at start.
  EXPECT_EQ(frames_until_stop, 10);  // 9 frames engaged (170 ms..), the 10th stops
  EXPECT_EQ(out.mode, CommandMode::kControlledStop);
  EXPECT_DOUBLE_EQ(out.throttle, 0.0);
  EXPECT_NEAR(out.steer, 0.2, 1e-12);
  EXPECT_EQ(gate_.take_status_flags() & status_flag::kPlanStale, status_flag::kPlanStale);

  // The braking profile: up by stop_brake_rate / rate per frame to the plateau, then held.
  const double step = kLimits.stop_brake_rate_per_s / kRate;
  double previous = out.brake;
  EXPECT_NEAR(previous, step, 1e-12);
  for (int i = 0; i < 40; ++i) {
    out = frames(1);
    EXPECT_GE(out.brake, previous);
    EXPECT_LE(out.brake - previous, step + 1e-12);
    EXPECT_NEAR(out.steer, 0.2, 1e-12);  // held, not centred
    EXPECT_DOUBLE_EQ(out.throttle, 0.0);
    previous = out.brake;
  }
  EXPECT_DOUBLE_EQ(out.brake, kLimits.stop_brake);
}

TEST_F(GateTest, MissingHeartbeatLeadsToAControlledStopNotAFrozenCommand) {
  engage(0.0, 0.2);
  drive(2, -0.1, 0.2, 0.0);
  // The decision cycle dies: no more commands. The last one said throttle 0.2.
  GatedCommand out;
  int frames_until_stop = 0;
  while (gate_.state() == GateState::kEngaged && frames_until_stop < 50) {
    out = frames(1);
    ++frames_until_stop;
  }
  EXPECT_EQ(gate_.state(), GateState::kControlledStop);
  EXPECT_EQ(gate_.count(Intervention::kHeartbeatLost), 1U);
  EXPECT_EQ(gate_.count(Intervention::kPlanStale), 0U);  // the heartbeat fired first
  // Last command at t; drive() ran the frames up to t + 80; t + 100, 120, 140 are still
  // within 150 ms, t + 160 is not.
  EXPECT_EQ(frames_until_stop, 4);
  EXPECT_EQ(out.mode, CommandMode::kControlledStop);
  EXPECT_DOUBLE_EQ(out.throttle, 0.0);
  EXPECT_NEAR(out.steer, -0.1, 1e-12);
  EXPECT_EQ(gate_.take_status_flags() & status_flag::kHeartbeatLost, status_flag::kHeartbeatLost);
}

TEST_F(GateTest, NoPlanWhileEngagedStops) {
  engage();
  ActuationCommand none = command(now_, 0.0, 0.0, 0.0);
  none.plan_valid = false;
  gate_.on_command(none, at(now_));
  EXPECT_EQ(gate_.state(), GateState::kControlledStop);
  EXPECT_EQ(gate_.count(Intervention::kNoPlan), 1U);
}

TEST_F(GateTest, NonFiniteAndOutOfRangeValuesAreRefusedAndDropControls) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Bad {
    double steer, throttle, brake;
    Intervention reason;
  };
  const Bad cases[] = {
      {nan, 0.0, 0.0, Intervention::kNotFinite},   {0.0, inf, 0.0, Intervention::kNotFinite},
      {0.0, 0.0, -inf, Intervention::kNotFinite},  {1.01, 0.0, 0.0, Intervention::kOutOfRange},
      {-1.01, 0.0, 0.0, Intervention::kOutOfRange}, {0.0, -0.01, 0.0, Intervention::kOutOfRange},
      {0.0, 0.76, 0.0, Intervention::kOutOfRange}, {0.0, 0.0, -0.01, Intervention::kOutOfRange},
      {0.0, 0.0, 1.01, Intervention::kOutOfRange},
  };
  std::uint64_t expected_not_finite = 0;
  std::uint64_t expected_range = 0;
  for (const Bad& b : cases) {
    engage();
    gate_.on_command(command(now_, b.steer, b.throttle, b.brake), at(now_));
    EXPECT_EQ(gate_.state(), GateState::kControlledStop);
    (b.reason == Intervention::kNotFinite ? expected_not_finite : expected_range) += 1;
    EXPECT_EQ(gate_.count(Intervention::kNotFinite), expected_not_finite);
    EXPECT_EQ(gate_.count(Intervention::kOutOfRange), expected_range);
    const GatedCommand out = frames(1);
    EXPECT_TRUE(std::isfinite(out.steer));
    EXPECT_DOUBLE_EQ(out.throttle, 0.0);
    EXPECT_EQ(gate_.take_status_flags() & status_flag::kCommandRejected, status_flag::kCommandRejected);
    EXPECT_EQ(gate_.take_status_flags() & status_flag::kCommandRejected, 0);  // cleared when taken
  }
}

TEST_F(GateTest, ASequenceThatDoesNotIncreaseIsNotAHeartbeat) {
  engage();
  ActuationCommand c = command(now_, 0.0, 0.1, 0.0);
  gate_.on_command(c, at(now_));
  gate_.on_command(c, at(now_ + 20));  // the same command again: a stuck writer
  EXPECT_EQ(gate_.state(), GateState::kControlledStop);
  EXPECT_EQ(gate_.count(Intervention::kSequenceNotIncreasing), 1U);
  c.sequence -= 1;
  gate_.on_command(c, at(now_ + 40));
  EXPECT_EQ(gate_.count(Intervention::kSequenceNotIncreasing), 2U);
}

TEST_F(GateTest, APlanFromTheFutureIsAFault) {
  engage();
  gate_.on_command(command(now_, 0.0, 0.1, 0.0, /*age_ms=*/-50), at(now_));
  EXPECT_EQ(gate_.state(), GateState::kControlledStop);
  EXPECT_EQ(gate_.count(Intervention::kPlanFromFuture), 1U);
  // Within the tolerance it is accepted.
  gate_.on_command(command(now_, 0.0, 0.1, 0.0, /*age_ms=*/-5), at(now_));
  gate_.on_command(command(now_, 0.0, 0.1, 0.0, /*age_ms=*/-5), at(now_));
  EXPECT_EQ(gate_.state(), GateState::kEngaged);
}

TEST_F(GateTest, TimeGoingBackwardsIsAFault) {
  engage();
  frames(2);
  (void)gate_.next(at(now_ - 100));
  EXPECT_EQ(gate_.state(), GateState::kControlledStop);
  EXPECT_EQ(gate_.count(Intervention::kClockWentBack), 1U);
}

TEST_F(GateTest, ReengagesAfterAStopOnlyWithFreshValidCommandsAndRampsFromTheHeldValues) {
  engage(0.0, 0.0);
  drive(5, 0.3, 0.0, 0.0);
  frames(10);  // heartbeat lost: stop with steer held at 0.3
  ASSERT_EQ(gate_.state(), GateState::kControlledStop);
  gate_.on_command(command(now_, -0.3, 0.5, 0.0), at(now_));
  EXPECT_EQ(gate_.state(), GateState::kControlledStop);  // one is not enough
  GatedCommand out = frames(1);
  EXPECT_EQ(out.mode, CommandMode::kControlledStop);
  gate_.on_command(command(now_, -0.3, 0.5, 0.0), at(now_));
  EXPECT_EQ(gate_.state(), GateState::kEngaged);
  EXPECT_EQ(gate_.engagements(), 2U);
  out = frames(1);
  EXPECT_NEAR(out.steer, 0.3 - kLimits.steer_rate_per_s / kRate, 1e-12);  // from the held value
  EXPECT_NEAR(out.throttle, kLimits.throttle_rise_per_s / kRate, 1e-12);  // from zero
}

TEST_F(GateTest, AStrongerBrakeIsKeptDuringTheStop) {
  engage();
  drive(2, 0.0, 0.0, 1.0);
  frames(10);
  ASSERT_EQ(gate_.state(), GateState::kControlledStop);
  EXPECT_DOUBLE_EQ(frames(1).brake, 1.0);
}

TEST_F(GateTest, FrameRateBoundsAreApplied) {
  SafetyGate slow(0.0);  // brought up to 1 Hz: per-frame steps equal the per-second limits
  SafetyGate nan_rate(std::numeric_limits<double>::quiet_NaN());
  for (SafetyGate* g : {&slow, &nan_rate}) {
    ActuationCommand c;
    c.plan_valid = true;
    c.steer = 1.0;
    c.plan_stamp = at(0);
    c.sequence = 1;
    g->on_command(c, at(0));
    c.sequence = 2;
    g->on_command(c, at(0));
    ASSERT_TRUE(g->controls_allowed());
    EXPECT_DOUBLE_EQ(g->next(at(0)).steer, 1.0);  // 2.0 per frame at 1 Hz: not binding
  }
}

// --- check_tx: the last line before the bus -------------------------------------------

TEST_F(GateTest, TxWhitelistBlocksForeignIdsAndWrongLengths) {
  CanFrame foreign;
  foreign.id = 0x200;
  foreign.len = 8;
  EXPECT_EQ(gate_.check_tx(foreign).code(), platform::Errc::kPermissionDenied);
  EXPECT_EQ(gate_.count(Intervention::kTxNotWhitelisted), 1U);

  CanFrame status = *encode(RuntimeStatusMsg{});
  EXPECT_TRUE(gate_.check_tx(status).is_ok());
  CanFrame short_status = status;
  short_status.len = 4;
  EXPECT_FALSE(gate_.check_tx(short_status).is_ok());
  CanFrame extended = status;
  extended.extended = true;
  EXPECT_FALSE(gate_.check_tx(extended).is_ok());
  EXPECT_EQ(gate_.count(Intervention::kTxBadLength), 2U);

  CanFrame corrupt = status;
  corrupt.data[0] ^= 0xFF;
  EXPECT_FALSE(gate_.check_tx(corrupt).is_ok());
  EXPECT_EQ(gate_.count(Intervention::kTxUndecodable), 1U);
}

TEST_F(GateTest, TxBlocksThrottleBeyondTheAbsoluteLimit) {
  engage();
  EXPECT_FALSE(gate_.check_tx(*encode(LongitudinalCommandMsg{0, CommandMode::kEngaged, 0.8, 0.0})).is_ok());
  EXPECT_EQ(gate_.count(Intervention::kTxLimitExceeded), 1U);
}

TEST_F(GateTest, TxBlocksRatesBeyondTheLimitsAgainstTheLastFramePassed) {
  engage();
  const double steer_step = kLimits.steer_rate_per_s / kRate;
  const double throttle_step = kLimits.throttle_rise_per_s / kRate;
  EXPECT_TRUE(gate_.check_tx(*encode(SteeringCommandMsg{0, CommandMode::kEngaged, 0.0})).is_ok());
  EXPECT_TRUE(gate_.check_tx(*encode(SteeringCommandMsg{1, CommandMode::kEngaged, steer_step})).is_ok());
  EXPECT_FALSE(gate_.check_tx(*encode(SteeringCommandMsg{2, CommandMode::kEngaged, 3 * steer_step})).is_ok());
  EXPECT_FALSE(gate_.check_tx(*encode(SteeringCommandMsg{2, CommandMode::kEngaged, -steer_step})).is_ok());
  EXPECT_EQ(gate_.count(Intervention::kTxLimitExceeded), 2U);

  EXPECT_TRUE(gate_.check_tx(*encode(LongitudinalCommandMsg{0, CommandMode::kEngaged, 0.0, 0.0})).is_ok());
  EXPECT_TRUE(gate_.check_tx(*encode(LongitudinalCommandMsg{1, CommandMode::kEngaged, throttle_step, 0.0})).is_ok());
  EXPECT_FALSE(gate_.check_tx(*encode(LongitudinalCommandMsg{2, CommandMode::kEngaged, 0.5, 0.0})).is_ok());
  EXPECT_EQ(gate_.count(Intervention::kTxLimitExceeded), 3U);
  // Falling throttle is always allowed.
  EXPECT_TRUE(gate_.check_tx(*encode(LongitudinalCommandMsg{2, CommandMode::kEngaged, 0.0, 1.0})).is_ok());
}

TEST_F(GateTest, TxBlocksEngagedFramesAndThrottleWhileControlsAreNotAllowed) {
  EXPECT_FALSE(gate_.check_tx(*encode(LongitudinalCommandMsg{0, CommandMode::kEngaged, 0.0, 0.4})).is_ok());
  EXPECT_FALSE(gate_.check_tx(*encode(LongitudinalCommandMsg{0, CommandMode::kStandby, 0.02, 0.0})).is_ok());
  EXPECT_FALSE(gate_.check_tx(*encode(SteeringCommandMsg{0, CommandMode::kEngaged, 0.0})).is_ok());
  EXPECT_EQ(gate_.count(Intervention::kTxNotAllowed), 3U);
  EXPECT_TRUE(gate_.check_tx(*encode(LongitudinalCommandMsg{0, CommandMode::kStandby, 0.0, 0.4})).is_ok());
  EXPECT_TRUE(gate_.check_tx(*encode(SteeringCommandMsg{0, CommandMode::kControlledStop, 0.0})).is_ok());
}

TEST(GateNames, EveryReasonAndStateHasAName) {
  for (std::size_t i = 0; i < static_cast<std::size_t>(Intervention::kCount); ++i) {
    EXPECT_STRNE(intervention_name(static_cast<Intervention>(i)), "invalid") << i;
  }
  EXPECT_STREQ(intervention_name(Intervention::kCount), "invalid");
  EXPECT_STREQ(intervention_name(Intervention::kPlanStale), "plan_stale");
  EXPECT_STREQ(gate_state_name(GateState::kStandby), "standby");
  EXPECT_STREQ(gate_state_name(GateState::kEngaged), "engaged");
  EXPECT_STREQ(gate_state_name(GateState::kControlledStop), "controlled-stop");
  EXPECT_STREQ(gate_state_name(static_cast<GateState>(7)), "invalid");
}

}  // namespace
}  // namespace s2d::drivers::can
