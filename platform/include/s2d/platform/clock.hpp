#pragma once
// The Clock port. Everything that reads time or waits for it takes a Clock&, so the same
// code runs on the steady clock (a process on a PC or an ECU) and on a simulated lockstep
// clock (SIL, tests) where time only moves when the simulation moves it.

#include <atomic>
#include <chrono>
#include <cstdint>

namespace s2d::platform {

using Duration = std::chrono::nanoseconds;

// A monotonic timeline shared by every clock of the project: nanoseconds since an
// arbitrary origin (boot for the steady clock, zero for the simulated one).
struct Timeline {
  using rep = std::int64_t;
  using period = std::nano;
  using duration = Duration;
  using time_point = std::chrono::time_point<Timeline, Duration>;
  static constexpr bool is_steady = true;
};
using TimePoint = Timeline::time_point;

// a - b of two nanosecond stamps, clamped to the int64 range: stamps from outside (the
// wire) can sit anywhere in it, and their plain difference would overflow.
[[nodiscard]] constexpr std::int64_t saturating_sub_ns(std::int64_t a, std::int64_t b) noexcept {
  std::int64_t d = 0;
  if (!__builtin_sub_overflow(a, b, &d)) return d;
  return b < 0 ? INT64_MAX : INT64_MIN;
}

[[nodiscard]] constexpr double to_ms(Duration d) noexcept { return static_cast<double>(d.count()) * 1e-6; }
[[nodiscard]] constexpr double to_ms(TimePoint t) noexcept { return to_ms(t.time_since_epoch()); }

class Clock {
 public:
  Clock() = default;
  Clock(const Clock&) = delete;
  Clock& operator=(const Clock&) = delete;
  virtual ~Clock() = default;

  [[nodiscard]] virtual TimePoint now() const noexcept = 0;
  // Returns once now() >= deadline. The steady clock sleeps to the absolute deadline; the
  // simulated clock jumps there.
  virtual void sleep_until(TimePoint deadline) noexcept = 0;
};

// CLOCK_MONOTONIC with absolute-deadline sleeping (clock_nanosleep TIMER_ABSTIME), so a
// periodic loop does not accumulate the drift that relative sleeps would.
class SteadyClock final : public Clock {
 public:
  [[nodiscard]] TimePoint now() const noexcept override;
  void sleep_until(TimePoint deadline) noexcept override;
};

// Lockstep time for simulation and tests: starts at `start`, moves only by advance() or
// sleep_until(). Safe to read from any thread; one thread is expected to drive it.
class SimClock final : public Clock {
 public:
  explicit SimClock(TimePoint start = TimePoint{}) noexcept : now_ns_(start.time_since_epoch().count()) {}

  [[nodiscard]] TimePoint now() const noexcept override {
    // acquire: whatever the driving thread did before moving time is visible to a reader
    // that observes the new time.
    return TimePoint{Duration{now_ns_.load(std::memory_order_acquire)}};
  }
  void sleep_until(TimePoint deadline) noexcept override;
  void advance(Duration d) noexcept;

 private:
  std::atomic<std::int64_t> now_ns_;
};

}  // namespace s2d::platform
