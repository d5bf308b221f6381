#pragma once
// Fixed-rate release of the cycle. Release k is due at first_release + k * period: deadlines
// are absolute, so lateness in one cycle never shifts the next (no drift). When a cycle runs
// so long that whole releases have passed, those releases are skipped and counted rather
// than run back to back: a burst of stale cycles would only make the vehicle later.

#include <cstdint>

#include "s2d/platform/clock.hpp"

namespace s2d::platform {

struct Release {
  std::uint64_t index = 0;  // k: which slot of the fixed time grid this release is
  TimePoint due{};          // first_release + k * period
  Duration lateness{};      // now() at wake-up minus due (>= 0)
  std::uint64_t skipped = 0;  // releases passed over just before this one
};

struct TimerStats {
  std::uint64_t releases = 0;
  std::uint64_t skipped_releases = 0;
  std::uint64_t late_releases = 0;  // woke more than late_threshold after due
  Duration max_lateness{};
  Duration total_lateness{};
};

class PeriodicTimer {
 public:
  PeriodicTimer(Clock& clock, Duration period, TimePoint first_release,
                Duration late_threshold = std::chrono::milliseconds(1)) noexcept;

  // Sleeps until the next release that is still in the future (or due now) and returns it.
  [[nodiscard]] Release wait_next() noexcept;

  // Sub-rates from the release index: true on every `divisor`-th release, offset by `phase`.
  // Indices follow the time grid, so a skipped release does not shift a sub-rate's phase.
  [[nodiscard]] static constexpr bool is_due(std::uint64_t release_index, std::uint64_t divisor,
                                             std::uint64_t phase = 0) noexcept {
    return divisor != 0 && release_index % divisor == phase % divisor;
  }

  [[nodiscard]] Duration period() const noexcept { return period_; }
  [[nodiscard]] const TimerStats& stats() const noexcept { return stats_; }
  void reset_stats() noexcept { stats_ = TimerStats{}; }

 private:
  Clock& clock_;
  Duration period_;
  TimePoint first_release_;
  Duration late_threshold_;
  std::uint64_t next_index_ = 0;
  TimerStats stats_;
};

}  // namespace s2d::platform
