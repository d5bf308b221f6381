#include "s2d/runtime/control/window_pid.hpp"

#include <algorithm>

namespace s2d::runtime {

WindowPid::WindowPid(const PidGains& gains) noexcept : gains_(gains) {
  gains_.window = std::clamp<std::size_t>(gains_.window, kMinPidWindow, kMaxPidWindow);
}

double WindowPid::step(double error) noexcept {
  const std::size_t n = gains_.window;
  const std::size_t previous_slot = (next_ + n - 1) % n;
  const double previous = window_[previous_slot];
  window_[next_] = error;
  next_ = (next_ + 1) % n;
  // Summed afresh every step (n <= 128 at 10 Hz): a running sum would drift by rounding
  // over a long drive, and the mean is the whole of the integral term.
  double sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) sum += window_[i];
  const double mean = sum / static_cast<double>(n);
  const double derivative = error - previous;
  return gains_.kp * error + gains_.ki * mean + gains_.kd * derivative;
}

void WindowPid::reset() noexcept {
  window_.fill(0.0);
  next_ = 0;
}

}  // namespace s2d::runtime
