#include "s2d/platform/periodic_timer.hpp"

#include <algorithm>

namespace s2d::platform {

PeriodicTimer::PeriodicTimer(Clock& clock, Duration period, TimePoint first_release,
                             Duration late_threshold) noexcept
    : clock_(clock),
      period_(period.count() > 0 ? period : Duration{1}),
      first_release_(first_release),
      late_threshold_(late_threshold) {}

Release PeriodicTimer::wait_next() noexcept {
  Release release;
  const TimePoint now = clock_.now();
  TimePoint due = first_release_ + period_ * static_cast<std::int64_t>(next_index_);
  // A release counts as missed once the one after it is already due.
  if (now >= due + period_) {
    const auto behind = static_cast<std::uint64_t>((now - due) / period_);
    release.skipped = behind;
    next_index_ += behind;
    due += period_ * static_cast<std::int64_t>(behind);
  }
  clock_.sleep_until(due);
  const TimePoint woke = clock_.now();

  release.index = next_index_++;
  release.due = due;
  release.lateness = std::max(Duration{0}, woke - due);

  stats_.releases += 1;
  stats_.skipped_releases += release.skipped;
  stats_.total_lateness += release.lateness;
  stats_.max_lateness = std::max(stats_.max_lateness, release.lateness);
  if (release.lateness > late_threshold_) stats_.late_releases += 1;
  return release;
}

}  // namespace s2d::platform
