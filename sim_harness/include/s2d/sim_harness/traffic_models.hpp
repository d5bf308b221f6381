#pragma once
// The longitudinal models of background traffic, as pure functions of the situation so they
// can be tested by hand and reused by every actor kind.

#include <cstdint>
#include <span>

namespace s2d::sim {

// Intelligent Driver Model (Treiber, Hennecke, Helbing, Phys. Rev. E 62, 2000):
//   a = a_max [1 - (v / v0)^delta - (s* / s)^2],  s* = s0 + v T + v dv / (2 sqrt(a_max b))
// with dv = v - v_leader (approach rate) and s the bumper-to-bumper gap.
struct IdmParams {
  double desired_speed = 10.0;  // v0, m/s (set from the lane's speed limit and the driver)
  double time_headway = 1.5;    // T, s
  double min_gap = 2.0;         // s0, m
  double max_accel = 1.5;       // a_max, m/s^2
  double comfort_decel = 2.0;   // b, m/s^2
  double exponent = 4.0;        // delta
  double max_decel = 8.0;       // physical limit the result is clamped to, m/s^2
};

// No leader: pass gap = +infinity (then only the free-road term acts).
[[nodiscard]] double idm_acceleration(const IdmParams& p, double speed, double gap, double leader_speed) noexcept;

// The deceleration needed to stop within `distance` from `speed` (v^2 / 2d), for deciding
// whether a vehicle can still yield at a conflict point or is committed.
[[nodiscard]] double stopping_decel(double speed, double distance) noexcept;

// Seconds to drive `distance` from `speed`, speeding up at `accel` to `top_speed` (or
// holding `speed` where it is already faster) and cruising there; 0 for distance <= 0.
// The clearing and arrival times of the right-of-way rule and the expert's zebra rule.
[[nodiscard]] double time_to_cover(double distance, double speed, double accel, double top_speed) noexcept;

// Gap acceptance at an unsignalised conflict: an approaching road user goes when the other
// road user's time to reach the conflict point exceeds our own clearing time plus a
// critical gap; otherwise it yields (treats the conflict point as a standing leader).
struct GapAcceptance {
  double critical_gap = 2.5;  // s
};
[[nodiscard]] bool accepts_gap(const GapAcceptance& g, double our_time_to_clear, double their_time_to_arrive) noexcept;

// Gridlock: road users that each stand held by the next one's body in their way, round a
// ring, wait for ever: no rule of the road undoes it.
struct HeldLink {
  std::uint32_t id = 0;       // the road user's track id
  std::uint32_t held_by = 0;  // the track id of the body holding it up (0: not held)
  double held_s = 0.0;        // how long it has been held by that body without a break
  bool may_leave = true;      // false: never removed (a scenario's event road user)
};
// The index in `links` of the road user to take out to undo a gridlock: the newest (highest
// id) that may leave, of the first ring (by index) whose members have all been held for at
// least `patience_s`; -1 when there is none. Road users queued behind a ring are not in it.
[[nodiscard]] int gridlock_to_clear(std::span<const HeldLink> links, double patience_s) noexcept;

}  // namespace s2d::sim
