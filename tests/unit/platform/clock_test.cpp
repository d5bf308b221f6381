#include "s2d/platform/clock.hpp"

#include <gtest/gtest.h>

namespace s2d::platform {
namespace {

using std::chrono::milliseconds;

TEST(SteadyClock, IsMonotonic) {
  SteadyClock clock;
  TimePoint last = clock.now();
  for (int i = 0; i < 10000; ++i) {
    const TimePoint t = clock.now();
    ASSERT_GE(t, last);
    last = t;
  }
}

TEST(SteadyClock, SleepsUntilAnAbsoluteDeadline) {
  SteadyClock clock;
  const TimePoint deadline = clock.now() + milliseconds(3);
  clock.sleep_until(deadline);
  EXPECT_GE(clock.now(), deadline);
}

TEST(SimClock, MovesOnlyWhenDriven) {
  SimClock clock(TimePoint{milliseconds(5)});
  EXPECT_EQ(clock.now(), TimePoint{milliseconds(5)});
  EXPECT_EQ(clock.now(), TimePoint{milliseconds(5)});
  clock.advance(milliseconds(10));
  EXPECT_EQ(clock.now(), TimePoint{milliseconds(15)});
}

TEST(SimClock, SleepJumpsForwardNeverBack) {
  SimClock clock;
  clock.sleep_until(TimePoint{milliseconds(100)});
  EXPECT_EQ(clock.now(), TimePoint{milliseconds(100)});
  clock.sleep_until(TimePoint{milliseconds(40)});
  EXPECT_EQ(clock.now(), TimePoint{milliseconds(100)});
  clock.advance(milliseconds(-5));
  EXPECT_EQ(clock.now(), TimePoint{milliseconds(100)});
}

TEST(Clock, StampDifferencesSaturateAtTheEndsOfTheRange) {
  static_assert(saturating_sub_ns(5, 7) == -2);
  static_assert(saturating_sub_ns(INT64_MAX, -1) == INT64_MAX);
  static_assert(saturating_sub_ns(INT64_MIN, 1) == INT64_MIN);
  static_assert(saturating_sub_ns(0, INT64_MIN) == INT64_MAX);
  static_assert(saturating_sub_ns(-1, INT64_MIN) == INT64_MAX);
  EXPECT_EQ(saturating_sub_ns(INT64_MAX, INT64_MAX), 0);
  EXPECT_EQ(saturating_sub_ns(INT64_MIN, INT64_MAX), INT64_MIN);
}

TEST(Clock, MillisecondConversion) {
  EXPECT_DOUBLE_EQ(to_ms(Duration{1'500'000}), 1.5);
  EXPECT_DOUBLE_EQ(to_ms(TimePoint{milliseconds(250)}), 250.0);
}

}  // namespace
}  // namespace s2d::platform
