#include "s2d/platform/periodic_timer.hpp"

#include <gtest/gtest.h>

namespace s2d::platform {
namespace {

using std::chrono::milliseconds;

TEST(PeriodicTimer, ReleasesOnTheFixedGrid) {
  SimClock clock;
  PeriodicTimer timer(clock, milliseconds(100), TimePoint{});
  for (std::uint64_t k = 0; k < 20; ++k) {
    const Release r = timer.wait_next();
    EXPECT_EQ(r.index, k);
    EXPECT_EQ(r.due, TimePoint{milliseconds(100 * static_cast<int>(k))});
    EXPECT_EQ(clock.now(), r.due);
    EXPECT_EQ(r.lateness, Duration{0});
    clock.advance(milliseconds(37));  // work shorter than the period
  }
  EXPECT_EQ(timer.stats().releases, 20u);
  EXPECT_EQ(timer.stats().late_releases, 0u);
}

TEST(PeriodicTimer, LatenessDoesNotShiftLaterDeadlines) {
  SimClock clock;
  PeriodicTimer timer(clock, milliseconds(100), TimePoint{});
  (void)timer.wait_next();
  clock.advance(milliseconds(130));  // overran into the next period by 30 ms
  const Release late = timer.wait_next();
  EXPECT_EQ(late.index, 1u);
  EXPECT_EQ(late.due, TimePoint{milliseconds(100)});
  EXPECT_EQ(late.lateness, milliseconds(30));
  EXPECT_EQ(late.skipped, 0u);
  const Release next = timer.wait_next();
  EXPECT_EQ(next.due, TimePoint{milliseconds(200)});  // not 230: no drift
  EXPECT_EQ(next.lateness, Duration{0});
  EXPECT_EQ(timer.stats().late_releases, 1u);
  EXPECT_EQ(timer.stats().max_lateness, milliseconds(30));
}

TEST(PeriodicTimer, SkipsReleasesThatHavePassedAndKeepsThePhase) {
  SimClock clock;
  PeriodicTimer timer(clock, milliseconds(100), TimePoint{});
  (void)timer.wait_next();            // due 0
  clock.advance(milliseconds(380));   // releases 1 (100), 2 (200) passed; 3 (300) passed too
  const Release r = timer.wait_next();
  EXPECT_EQ(r.skipped, 2u);
  EXPECT_EQ(r.index, 3u);
  EXPECT_EQ(r.due, TimePoint{milliseconds(300)});
  EXPECT_EQ(r.lateness, milliseconds(80));
  EXPECT_EQ(timer.wait_next().due, TimePoint{milliseconds(400)});
  EXPECT_EQ(timer.stats().skipped_releases, 2u);
}

TEST(PeriodicTimer, WaitsForAFutureFirstRelease) {
  SimClock clock;
  PeriodicTimer timer(clock, milliseconds(50), TimePoint{milliseconds(1000)});
  const Release r = timer.wait_next();
  EXPECT_EQ(r.index, 0u);
  EXPECT_EQ(clock.now(), TimePoint{milliseconds(1000)});
}

TEST(PeriodicTimer, SubRatesFollowTheReleaseIndex) {
  int due_5hz = 0;
  int due_phase1 = 0;
  for (std::uint64_t k = 0; k < 100; ++k) {
    due_5hz += PeriodicTimer::is_due(k, 2) ? 1 : 0;
    due_phase1 += PeriodicTimer::is_due(k, 10, 1) ? 1 : 0;
  }
  EXPECT_EQ(due_5hz, 50);
  EXPECT_EQ(due_phase1, 10);
  EXPECT_TRUE(PeriodicTimer::is_due(11, 10, 1));
  EXPECT_FALSE(PeriodicTimer::is_due(10, 10, 1));
  EXPECT_FALSE(PeriodicTimer::is_due(10, 0));
}

TEST(PeriodicTimer, SteadyClockReleasesAreOnTheGrid) {
  SteadyClock clock;
  const TimePoint start = clock.now() + milliseconds(2);
  PeriodicTimer timer(clock, milliseconds(2), start);
  for (int k = 0; k < 10; ++k) {
    const Release r = timer.wait_next();
    // Wall-clock lateness is not asserted (shared machine); the grid and the order are.
    EXPECT_EQ(r.due, start + milliseconds(2) * (static_cast<std::int64_t>(r.index)));
    EXPECT_GE(clock.now(), r.due);
  }
}

}  // namespace
}  // namespace s2d::platform
