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

double time_to_cover(double distance, double speed, double accel, double top_speed) noexcept {
  if (distance <= 0.0) return 0.0;
  const double v = std::max(speed, 0.0);
  const double top = std::max(top_speed, v);
  const double ramp_s = (top - v) / accel;
  const double ramp_m = v * ramp_s + 0.5 * accel * ramp_s * ramp_s;
  if (distance <= ramp_m) return (-v + std::sqrt(v * v + 2.0 * accel * distance)) / accel;
  return ramp_s + (distance - ramp_m) / std::max(top, 1e-3);
}

bool accepts_gap(const GapAcceptance& g, double our_time_to_clear, double their_time_to_arrive) noexcept {
  return their_time_to_arrive > our_time_to_clear + g.critical_gap;
}

namespace {

int link_of(std::span<const HeldLink> links, std::uint32_t id) noexcept {
  if (id == 0) return -1;
  for (std::size_t i = 0; i < links.size(); ++i)
    if (links[i].id == id) return static_cast<int>(i);
  return -1;
}

// The ring through `start` when every link on it has been held for `patience_s`: the index of
// its newest member that may leave (-1 if none may), or -2 when there is no such ring.
int ring_through(std::span<const HeldLink> links, std::size_t start, double patience_s) noexcept {
  int newest = -1;
  std::size_t at = start;
  for (std::size_t hops = 0; hops < links.size(); ++hops) {
    const HeldLink& l = links[at];
    if (l.held_s < patience_s) return -2;
    if (l.may_leave && (newest < 0 || l.id > links[static_cast<std::size_t>(newest)].id)) newest = static_cast<int>(at);
    const int next = link_of(links, l.held_by);
    if (next < 0) return -2;
    at = static_cast<std::size_t>(next);
    if (at == start) return newest;
  }
  return -2;  // a chain into a ring that `start` is not on
}

}  // namespace

int gridlock_to_clear(std::span<const HeldLink> links, double patience_s) noexcept {
  for (std::size_t start = 0; start < links.size(); ++start) {
    const int pick = ring_through(links, start, patience_s);
    if (pick >= 0) return pick;
  }
  return -1;
}

}  // namespace s2d::sim
