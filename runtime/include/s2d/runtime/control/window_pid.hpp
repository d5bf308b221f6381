#pragma once
// The PID of the CARLA driving agents that Select2Drive inherits through V2Xverse
// (simulation/leaderboard/team_code/v2x_controller.py, PIDController; the same class is in
// TransFuser and TCP): it keeps the last n errors in a window that starts filled with
// zeros, the integral term is the MEAN of the window and the derivative term is the
// difference of the last two errors, both per controller step (no dt). The gains are
// therefore tied to the step rate; here the controller steps once per 100 ms decision
// cycle. Because the window forgets, the integral cannot wind up beyond the largest error
// of the last n steps.
//
// Fixed capacity, no allocation: the window lives in the object.

#include <array>
#include <cstddef>

namespace s2d::runtime {

struct PidGains {
  double kp = 0.0;
  double ki = 0.0;
  double kd = 0.0;
  std::size_t window = 2;  // kMinPidWindow..kMaxPidWindow steps
};

// V2Xverse's class returns P alone while its window holds fewer than two errors; a window
// of one would therefore never have I or D terms there. Requiring two keeps the meaning.
inline constexpr std::size_t kMinPidWindow = 2;
inline constexpr std::size_t kMaxPidWindow = 128;

class WindowPid {
 public:
  // `gains.window` must be in [kMinPidWindow, kMaxPidWindow] (the configuration checks
  // it); a value outside is brought to the nearer bound.
  explicit WindowPid(const PidGains& gains) noexcept;

  // Pushes `error` and returns kp * error + ki * mean(window) + kd * (error - previous).
  [[nodiscard]] double step(double error) noexcept;
  void reset() noexcept;

  [[nodiscard]] const PidGains& gains() const noexcept { return gains_; }

 private:
  PidGains gains_;
  std::array<double, kMaxPidWindow> window_{};
  std::size_t next_ = 0;  // slot the next error goes into
};

}  // namespace s2d::runtime
