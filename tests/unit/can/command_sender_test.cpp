// The command sender over the emulated bus, on a simulated clock: the frame rate, the
// counters, the checksums (every frame is decoded), the status frame, and the controlled
// stop when the decision cycle's plan goes stale or its heartbeat stops.

#include "s2d/drivers/can/command_sender.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "s2d/drivers/can/emulated_bus.hpp"
#include "s2d/platform/alloc_counter.hpp"

namespace s2d::drivers::can {
namespace {

using platform::SimClock;
using platform::TimePoint;
using runtime::ActuationCommand;
using runtime::TimedCanFrame;
using std::chrono::milliseconds;

struct Received {
  TimePoint stamp;
  DecodedMessage message;
};

class SenderTest : public ::testing::Test {
 protected:
  // Runs the world for `ms` milliseconds in 1 ms steps: the decision cycle publishes every
  // 100 ms while `cycle_alive`, the sender is polled every millisecond, and the vehicle side
  // drains and decodes everything.
  void run(int ms) {
    for (int i = 0; i < ms; ++i) {
      const TimePoint now = clock_.now();
      if (cycle_alive && (now - TimePoint{}) % milliseconds(100) == milliseconds(0)) publish(now);
      (void)sender_.poll(now);
      TimedCanFrame rx;
      while (bus_.vehicle_side().receive(rx).is_ok()) {
        auto decoded = decode(rx.frame);
        ASSERT_TRUE(decoded) << "frame at " << platform::to_ms(rx.stamp) << " ms: " << decoded.error().what();
        received_.push_back({rx.stamp, *decoded});
      }
      clock_.advance(milliseconds(1));
    }
  }
  void publish(TimePoint now) {
    ActuationCommand c;
    c.sequence = ++sequence_;
    c.plan_stamp = plan_frozen ? frozen_stamp_ : now - milliseconds(40);
    c.plan_valid = true;
    c.steer = 0.1;
    c.throttle = 0.3;
    c.cycle = 1000 + sequence_;
    c.deadline_misses = 70000;
    c.health_flags = runtime::health::kV2xDegraded;
    if (!plan_frozen) frozen_stamp_ = c.plan_stamp;
    mailbox_.write(c);
  }
  template <class T>
  std::vector<std::pair<TimePoint, T>> of_type() const {
    std::vector<std::pair<TimePoint, T>> out;
    for (const Received& r : received_) {
      if (const T* m = std::get_if<T>(&r.message)) out.emplace_back(r.stamp, *m);
    }
    return out;
  }

  SimClock clock_{TimePoint{milliseconds(0)}};
  EmulatedBus bus_{clock_};
  platform::Mailbox<ActuationCommand> mailbox_;
  CommandSender sender_{mailbox_, bus_.runtime_side(), SenderConfig{}};
  std::vector<Received> received_;
  std::uint64_t sequence_ = 0;
  bool cycle_alive = true;
  bool plan_frozen = false;
  TimePoint frozen_stamp_{};
};

TEST_F(SenderTest, FiftyHertzWithCountersAndValidChecksums) {
  run(2000);  // 2 s
  const auto lon = of_type<LongitudinalCommandMsg>();
  const auto steer = of_type<SteeringCommandMsg>();
  ASSERT_EQ(lon.size(), 100U);
  ASSERT_EQ(steer.size(), 100U);
  for (std::size_t k = 0; k < lon.size(); ++k) {
    EXPECT_EQ(lon[k].first, TimePoint{milliseconds(20 * static_cast<std::int64_t>(k))});  // exact grid
    EXPECT_EQ(lon[k].second.counter, k % 15);
    EXPECT_EQ(steer[k].second.counter, k % 15);  // the pair of a tick shares its counter
  }
  CounterMonitor monitor;
  for (const auto& [t, m] : lon) {
    const CounterCheck c = monitor.check(m.counter);
    EXPECT_TRUE(c == CounterCheck::kInitial || c == CounterCheck::kOk);
  }
  // Engaged on the second decision cycle (100 ms), then the command within the limits.
  EXPECT_EQ(lon.front().second.mode, CommandMode::kStandby);
  EXPECT_EQ(lon.back().second.mode, CommandMode::kEngaged);
  EXPECT_NEAR(lon.back().second.throttle, 0.3, 1e-4);
  EXPECT_NEAR(steer.back().second.steer, 0.1, 1e-4);
  EXPECT_EQ(sender_.stats().ticks, 100U);
  EXPECT_EQ(sender_.stats().frames_sent, 220U);  // + 20 status frames
  EXPECT_EQ(sender_.stats().missed_ticks, 0U);
  EXPECT_EQ(sender_.stats().blocked_frames, 0U);
  EXPECT_EQ(bus_.runtime_side().overflows(), 0U);
}

TEST_F(SenderTest, StatusFrameAtTenHertzCarriesModeFlagsAndCounters) {
  run(1000);
  const auto status = of_type<RuntimeStatusMsg>();
  ASSERT_EQ(status.size(), 10U);
  for (std::size_t k = 0; k < status.size(); ++k) {
    EXPECT_EQ(status[k].first, TimePoint{milliseconds(100 * static_cast<std::int64_t>(k))});
    EXPECT_EQ(status[k].second.counter, k);
  }
  const RuntimeStatusMsg& last = status.back().second;
  EXPECT_EQ(last.mode, RuntimeMode::kEngagedDegraded);  // engaged, V2X degraded
  EXPECT_EQ(last.flags, status_flag::kV2xDegraded);
  EXPECT_EQ(last.cycle_counter, 1000 + 10);
  EXPECT_EQ(last.deadline_misses, 65535);  // saturated
  const RuntimeStatusMsg& first = status.front().second;
  EXPECT_EQ(first.mode, RuntimeMode::kStandby);
}

TEST_F(SenderTest, StalePlanBringsAControlledStopWithBrakeRampAndSteeringHeld) {
  run(1000);
  plan_frozen = true;  // heartbeat continues, the plan stamp stops: a stalled planner
  run(1500);
  const auto lon = of_type<LongitudinalCommandMsg>();
  const auto steer = of_type<SteeringCommandMsg>();
  std::size_t first_stop = 0;
  for (std::size_t k = 0; k < lon.size(); ++k) {
    if (lon[k].second.mode == CommandMode::kControlledStop) {
      first_stop = k;
      break;
    }
  }
  ASSERT_GT(first_stop, 0U);
  // The last fresh plan was stamped at 900 - 40 = 860 ms; stale beyond 1060 ms: the first
  // tick after that is 1080 ms.
  EXPECT_EQ(lon[first_stop].first, TimePoint{milliseconds(1080)});
  double previous = 0.0;
  for (std::size_t k = first_stop; k < lon.size(); ++k) {
    EXPECT_EQ(lon[k].second.mode, CommandMode::kControlledStop);
    EXPECT_EQ(lon[k].second.throttle, 0.0);
    EXPECT_GE(lon[k].second.brake, previous);
    previous = lon[k].second.brake;
    EXPECT_NEAR(steer[k].second.steer, 0.1, 1e-4);
  }
  EXPECT_NEAR(previous, kLimits.stop_brake, 1e-4);
  EXPECT_EQ(sender_.gate().count(Intervention::kPlanStale), 1U);
  const auto status = of_type<RuntimeStatusMsg>();
  EXPECT_EQ(status.back().second.mode, RuntimeMode::kControlledStop);
  EXPECT_NE(status.back().second.flags & status_flag::kPlanStale, 0);
}

TEST_F(SenderTest, MissingHeartbeatBringsAControlledStop) {
  run(1000);
  cycle_alive = false;
  run(500);
  const auto lon = of_type<LongitudinalCommandMsg>();
  EXPECT_EQ(lon.back().second.mode, CommandMode::kControlledStop);
  EXPECT_EQ(lon.back().second.throttle, 0.0);
  EXPECT_EQ(sender_.gate().count(Intervention::kHeartbeatLost), 1U);
  // The last command came at 900 ms; lost after 1050 ms; first tick after: 1060 ms.
  for (const auto& [t, m] : lon) {
    if (t < TimePoint{milliseconds(1060)}) {
      EXPECT_NE(m.mode, CommandMode::kControlledStop);
    } else {
      EXPECT_EQ(m.mode, CommandMode::kControlledStop);
    }
  }
}

TEST_F(SenderTest, LatePollsSkipSlotsInsteadOfBursting) {
  (void)sender_.poll(TimePoint{milliseconds(0)});
  EXPECT_FALSE(sender_.poll(TimePoint{milliseconds(10)}));
  EXPECT_TRUE(sender_.poll(TimePoint{milliseconds(75)}));  // slots 20 and 40 missed, 60 late
  EXPECT_EQ(sender_.stats().missed_ticks, 2U);
  EXPECT_FALSE(sender_.poll(TimePoint{milliseconds(79)}));
  EXPECT_TRUE(sender_.poll(TimePoint{milliseconds(80)}));  // the grid is kept
  EXPECT_EQ(sender_.stats().ticks, 3U);
}

TEST_F(SenderTest, NextDueIsTheGridASleepingThreadMustWakeOn) {
  (void)sender_.poll(TimePoint{std::chrono::microseconds(70)});  // a first wake-up 70 us late
  EXPECT_EQ(sender_.next_due(), TimePoint{std::chrono::microseconds(20070)});
  // Waking on a grid of its own (20 ms, 40 ms, ...) would be 70 us early each time: no tick.
  EXPECT_FALSE(sender_.poll(TimePoint{milliseconds(20)}));
  EXPECT_TRUE(sender_.poll(sender_.next_due()));
  EXPECT_TRUE(sender_.poll(sender_.next_due() + std::chrono::microseconds(30)));
  EXPECT_EQ(sender_.next_due(), TimePoint{std::chrono::microseconds(60070)});
  EXPECT_EQ(sender_.stats().missed_ticks, 0U);
}

TEST_F(SenderTest, AFullBusIsCountedAndReportedInTheStatusFrame) {
  // Nobody drains the vehicle side: the 64-frame queue fills after 29 ticks.
  for (int ms = 0; ms <= 1000; ms += 20) (void)sender_.poll(TimePoint{milliseconds(ms)});
  EXPECT_GT(sender_.stats().send_failures, 0U);
  EXPECT_EQ(bus_.runtime_side().overflows(), sender_.stats().send_failures);
  TimedCanFrame rx;
  while (bus_.vehicle_side().receive(rx).is_ok()) {
  }
  for (int ms = 1020; ms <= 1100; ms += 20) (void)sender_.poll(TimePoint{milliseconds(ms)});
  bool saw_flag = false;
  while (bus_.vehicle_side().receive(rx).is_ok()) {
    auto d = decode(rx.frame);
    ASSERT_TRUE(d);
    if (const auto* s = std::get_if<RuntimeStatusMsg>(&*d)) saw_flag |= (s->flags & status_flag::kBusTxError) != 0;
  }
  EXPECT_TRUE(saw_flag);
}

TEST_F(SenderTest, RateIsConfigurable) {
  platform::Mailbox<ActuationCommand> mailbox;
  EmulatedBus bus(clock_);
  CommandSender fast(mailbox, bus.runtime_side(), SenderConfig{100.0, 10});
  EXPECT_EQ(fast.period(), milliseconds(10));
  CommandSender clamped(mailbox, bus.runtime_side(), SenderConfig{1000.0, 0});
  EXPECT_EQ(clamped.period(), milliseconds(10));
  CommandSender slow(mailbox, bus.runtime_side(), SenderConfig{1.0, 1});
  EXPECT_EQ(slow.period(), milliseconds(100));
}

TEST_F(SenderTest, TicksMakeNoHeapAllocation) {
  ASSERT_TRUE(platform::counting_active());
  run(300);  // warm-up (the test's own record of frames allocates; the loop below does not)
  std::uint64_t decoded_frames = 0;
  const platform::AllocationScope scope;
  for (int i = 0; i < 2000; ++i) {
    const TimePoint now = clock_.now();
    if ((now - TimePoint{}) % milliseconds(100) == milliseconds(0)) publish(now);
    (void)sender_.poll(now);
    TimedCanFrame rx;
    while (bus_.vehicle_side().receive(rx).is_ok()) decoded_frames += decode(rx.frame) ? 1U : 0U;
    clock_.advance(milliseconds(1));
  }
  EXPECT_EQ(scope.count(), 0U);
  EXPECT_EQ(decoded_frames, 220U);
}

TEST(EmulatedBus, CarriesFramesBothWaysWithStampsAndCountsOverflow) {
  SimClock clock{TimePoint{milliseconds(5)}};
  EmulatedBus bus(clock);
  runtime::CanFrame f;
  f.id = 0x320;
  f.len = 1;
  ASSERT_TRUE(bus.vehicle_side().send(f).is_ok());
  TimedCanFrame rx;
  ASSERT_TRUE(bus.runtime_side().receive(rx).is_ok());
  EXPECT_EQ(rx.frame, f);
  EXPECT_EQ(rx.stamp, TimePoint{milliseconds(5)});
  EXPECT_EQ(bus.runtime_side().receive(rx).code(), platform::Errc::kUnavailable);
  for (std::size_t i = 0; i < EmulatedBus::kQueueCapacity; ++i) ASSERT_TRUE(bus.runtime_side().send(f).is_ok());
  EXPECT_EQ(bus.runtime_side().send(f).code(), platform::Errc::kCapacityExceeded);
  EXPECT_EQ(bus.runtime_side().overflows(), 1U);
  EXPECT_EQ(bus.runtime_side().sent(), EmulatedBus::kQueueCapacity);
  runtime::CanFrame bad;
  bad.len = 9;
  EXPECT_EQ(bus.runtime_side().send(bad).code(), platform::Errc::kInvalidArgument);
  EXPECT_EQ(bus.runtime_side().malformed(), 1U);
  EXPECT_EQ(bus.vehicle_side().received(), 0U);
  EXPECT_EQ(bus.runtime_side().received(), 1U);
}

}  // namespace
}  // namespace s2d::drivers::can
