#include "s2d/sim_harness/traffic_models.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace s2d::sim {

double idm_acceleration(const IdmParams& p, double speed, double gap, double leader_speed) noexcept {
  const double v = std::max(0.0, speed);
  const double free_road = 1.0 - std::pow(v / std::max(p.desired_speed, 0.1), p.exponent);
  double interaction = 0.0;
  if (std::isfinite(gap)) {
    const double dv = v - leader_speed;
    const double desired_gap =
        p.min_gap + std::max(0.0, v * p.time_headway + v * dv / (2.0 * std::sqrt(p.max_accel * p.comfort_decel)));
    // A gap at or below zero is a collision about to happen: brake as hard as possible.
    if (gap <= 1e-3) return -p.max_decel;
    interaction = (desired_gap / gap) * (desired_gap / gap);
  }
  return std::clamp(p.max_accel * (free_road - interaction), -p.max_decel, p.max_accel);
}

double stopping_decel(double speed, double distance) noexcept {
  if (speed <= 0.0) return 0.0;
  if (distance <= 0.0) return std::numeric_limits<double>::infinity();
  return speed * speed / (2.0 * distance);
}

bool accepts_gap(const GapAcceptance& g, double our_time_to_clear, double their_time_to_arrive) noexcept {
  return their_time_to_arrive > our_time_to_clear + g.critical_gap;
}

}  // namespace s2d::sim
