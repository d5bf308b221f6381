#include "s2d/runtime/control/waypoint_controller.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace s2d::runtime {

namespace {

using platform::Errc;
using platform::Status;

// Below this the vehicle is standing: V2Xverse / TransFuser zero the heading error so the
// turn PID's window does not fill with an error the vehicle cannot act on.
constexpr double kStandingSpeedMS = 0.01;
// An aim point this close to the vehicle has no meaningful direction (a stop plan whose
// waypoints sit on the vehicle): steering toward it would swing the wheel on noise.
constexpr double kMinAimDistanceM = 0.5;

bool plan_ok(const Plan& plan) noexcept {
  for (const Waypoint& w : plan.waypoints) {
    if (!std::isfinite(w.x_m) || !std::isfinite(w.y_m)) return false;
    if (std::abs(w.x_m) > WaypointController::kMaxWaypointRangeM ||
        std::abs(w.y_m) > WaypointController::kMaxWaypointRangeM) {
      return false;
    }
  }
  return true;
}

// The plan as a polyline in time: the vehicle at 0, waypoint k at k + 1 (in waypoint
// periods), linear between; beyond the last waypoint, the last waypoint.
Waypoint point_at(const Plan& plan, double periods) noexcept {
  if (periods <= 0.0) return Waypoint{};
  const double last = static_cast<double>(kPlanWaypoints);
  if (periods >= last) return plan.waypoints[kPlanWaypoints - 1];
  const double whole = std::floor(periods);
  const double frac = periods - whole;
  const auto i = static_cast<std::size_t>(whole);  // segment from point i to point i + 1
  const Waypoint a = i == 0 ? Waypoint{} : plan.waypoints[i - 1];
  const Waypoint& b = plan.waypoints[i];
  return {a.x_m + frac * (b.x_m - a.x_m), a.y_m + frac * (b.y_m - a.y_m)};
}

// The point `distance` metres along the plan's path (the vehicle, then the waypoints);
// the last waypoint when the path is shorter.
Waypoint point_along(const Plan& plan, double distance) noexcept {
  Waypoint a{};
  double walked = 0.0;
  for (const Waypoint& b : plan.waypoints) {
    const double len = std::hypot(b.x_m - a.x_m, b.y_m - a.y_m);
    if (len > 0.0 && walked + len >= distance) {
      const double f = (distance - walked) / len;
      return {a.x_m + f * (b.x_m - a.x_m), a.y_m + f * (b.y_m - a.y_m)};
    }
    walked += len;
    a = b;
  }
  return plan.waypoints[kPlanWaypoints - 1];
}

}  // namespace

WaypointController::WaypointController(const ControlConfig& config) noexcept
    : config_(config), turn_(config.turn), speed_(config.speed) {}

platform::Expected<ControlOutput> WaypointController::step(const Plan& plan, double speed_m_s) noexcept {
  if (!plan_ok(plan)) return platform::unexpected(Status(Errc::kInvalidArgument, "plan has a non-finite or out-of-range waypoint"));
  if (!std::isfinite(speed_m_s) || speed_m_s < 0.0) {
    return platform::unexpected(Status(Errc::kInvalidArgument, "speed is negative or not finite"));
  }
  const Waypoint& w0 = plan.waypoints[0];
  const Waypoint& w1 = plan.waypoints[1];

  ControlOutput out;
  // Lateral. atan2(left, forward): positive for an aim point on the left, the opposite of
  // CARLA's steer sign (see the header).
  const Waypoint aim = config_.aim_distance_m > 0.0
                           ? point_along(plan, std::max(config_.aim_distance_m, config_.aim_time_s * speed_m_s))
                           : point_at(plan, config_.aim_time_s / config_.waypoint_period_s);
  const double aim_x = aim.x_m;
  const double aim_y = aim.y_m;
  double heading_error = std::atan2(aim_y, aim_x) / (0.5 * std::numbers::pi);
  if (speed_m_s < kStandingSpeedMS || std::hypot(aim_x, aim_y) < kMinAimDistanceM) heading_error = 0.0;
  out.heading_error = heading_error;
  out.steer = std::clamp(turn_.step(heading_error), -1.0, 1.0);

  // Longitudinal.
  const double desired = std::hypot(w1.x_m - w0.x_m, w1.y_m - w0.y_m) / config_.waypoint_period_s;
  out.desired_speed_m_s = desired;
  const bool brake = desired < config_.brake_speed_m_s || speed_m_s > config_.brake_ratio * desired;
  const double delta = std::clamp(desired - speed_m_s, 0.0, config_.clip_delta_m_s);
  // Stepped every cycle, braking or not, as the reference does: the window keeps its time base.
  const double throttle = std::clamp(speed_.step(delta), 0.0, config_.max_throttle);
  out.throttle = brake ? 0.0 : throttle;
  out.brake = brake ? 1.0 : 0.0;
  return out;
}

void WaypointController::reset() noexcept {
  turn_.reset();
  speed_.reset();
}

}  // namespace s2d::runtime
