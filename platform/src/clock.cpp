#include "s2d/platform/clock.hpp"

#include <cerrno>
#include <ctime>

namespace s2d::platform {

namespace {
constexpr std::int64_t kNanosPerSecond = 1'000'000'000;
}

TimePoint SteadyClock::now() const noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return TimePoint{Duration{static_cast<std::int64_t>(ts.tv_sec) * kNanosPerSecond + ts.tv_nsec}};
}

void SteadyClock::sleep_until(TimePoint deadline) noexcept {
  const std::int64_t ns = deadline.time_since_epoch().count();
  if (ns <= 0) return;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / kNanosPerSecond);
  ts.tv_nsec = static_cast<long>(ns % kNanosPerSecond);
  // A signal interrupts the sleep; the deadline is absolute, so sleeping again is exact.
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

void SimClock::sleep_until(TimePoint deadline) noexcept {
  const std::int64_t target = deadline.time_since_epoch().count();
  std::int64_t current = now_ns_.load(std::memory_order_relaxed);
  // release: pairs with the acquire in now(). The loop only moves time forward.
  while (current < target &&
         !now_ns_.compare_exchange_weak(current, target, std::memory_order_release, std::memory_order_relaxed)) {
  }
}

void SimClock::advance(Duration d) noexcept {
  if (d.count() > 0) now_ns_.fetch_add(d.count(), std::memory_order_release);
}

}  // namespace s2d::platform
