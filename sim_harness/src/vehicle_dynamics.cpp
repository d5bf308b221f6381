#include "s2d/sim_harness/vehicle_dynamics.hpp"

#include <algorithm>
#include <cmath>

namespace s2d::sim {

namespace {

constexpr double kGravity = 9.80665;  // standard gravity, m/s^2
// Longer steps would make the held-control assumption meaningless; the world steps at
// 10-100 Hz.
constexpr double kMaxStep = 1.0;

struct Command {
  double steer_rad;
  double accel;  // traction (+) or brake (-) demand, m/s^2
};

bool finite(const VehicleControl& c) noexcept {
  return std::isfinite(c.steer) && std::isfinite(c.throttle) && std::isfinite(c.brake);
}

// Turns the control into actuator demands. A non-finite control is a broken upstream:
// the safe default is to stop without steering into anything (hold the wheel angle).
Command command(const VehicleParams& p, const VehicleState& s, const VehicleControl& c,
                DynamicsCounters& counters) noexcept {
  if (!finite(c)) {
    ++counters.non_finite_controls;
    return {s.steer_rad, -p.max_brake_decel_m_s2};
  }
  const double steer = std::clamp(c.steer, -1.0, 1.0);
  const double throttle = std::clamp(c.throttle, 0.0, 1.0);
  const double brake = std::clamp(c.brake, 0.0, 1.0);
  if (steer != c.steer || throttle != c.throttle || brake != c.brake) ++counters.clamped_controls;
  // Brake overrides throttle, as the brake-throttle override of production cars does: the
  // conservative reading of a contradictory command.
  const double accel = brake > 0.0 ? -brake * p.max_brake_decel_m_s2 : throttle * p.max_accel_m_s2;
  return {steer * p.max_steer_rad, accel};
}

// Share of the way a first-order lag moves towards its target in dt: exact for an input
// held over the step, so the step response is independent of dt (63.2 % at t = tau).
double lag_gain(double dt, double tau) noexcept { return tau > 0.0 ? -std::expm1(-dt / tau) : 1.0; }

// Mean of the lagged value over the step, for integrating the speed without dt-dependent
// bias: target + (start - target) * tau / dt * (1 - exp(-dt / tau)).
double lag_mean(double start, double target, double dt, double tau) noexcept {
  return tau > 0.0 ? target + (start - target) * (tau / dt) * lag_gain(dt, tau) : target;
}

double next_steer(const VehicleParams& p, double steer, double target, double dt) noexcept {
  const double lagged = steer + (target - steer) * lag_gain(dt, p.steer_time_constant_s);
  const double max_change = p.max_steer_rate_rad_s * dt;
  const double next = steer + std::clamp(lagged - steer, -max_change, max_change);
  return std::clamp(next, -p.max_steer_rad, p.max_steer_rad);
}

struct Longitudinal {
  double speed;     // at the end of the step
  double distance;  // travelled during the step
};

// dv/dt = a_drive - c_rr g - k v^2 for v > 0, by the midpoint rule (second order). Rolling
// resistance and drag only oppose motion: a vehicle at rest stays at rest unless the drive
// beats rolling resistance, and braking stops it at zero (no reverse).
Longitudinal integrate_speed(const VehicleParams& p, double v0, double a_drive, double dt) noexcept {
  const double rolling = p.rolling_resistance * kGravity;
  const double k = p.drag_per_metre();
  if (v0 <= 0.0 && a_drive <= rolling) return {0.0, 0.0};
  const auto f = [&](double v) { return a_drive - rolling - k * v * v; };
  const double v_mid = std::max(0.0, v0 + 0.5 * dt * f(v0));
  const double v1 = v0 + dt * f(v_mid);
  if (v1 <= 0.0) {
    // Stopped inside the step: the time to stop by linear interpolation, which is exact for
    // a constant deceleration (the braking-distance case).
    const double t_stop = dt * v0 / (v0 - v1);
    return {0.0, 0.5 * v0 * t_stop};
  }
  const double v_end = std::min(v1, p.max_speed_m_s);
  return {v_end, 0.5 * (v0 + v_end) * dt};
}

// Moves a pose along an arc of the given length and curvature, exactly: the chord has
// length s * sin(h) / h, h = half the heading change, and points along the mean heading.
Pose2 along_arc(const Pose2& pose, double length, double curvature) noexcept {
  const double turn = length * curvature;
  const double half = 0.5 * turn;
  const double chord = std::abs(half) < 1e-6 ? length * (1.0 - half * half / 6.0) : length * std::sin(half) / half;
  const double heading = pose.yaw + half;
  return {pose.x + chord * std::cos(heading), pose.y + chord * std::sin(heading), wrap_angle(pose.yaw + turn)};
}

}  // namespace

VehicleState step(const VehicleParams& params, const VehicleState& state, const VehicleControl& control,
                  double dt) noexcept {
  VehicleState next = state;
  if (!std::isfinite(dt) || dt <= 0.0 || dt > kMaxStep) {
    ++next.counters.rejected_steps;
    return next;
  }
  const Command cmd = command(params, state, control, next.counters);

  next.steer_rad = next_steer(params, state.steer_rad, cmd.steer_rad, dt);
  const double tau = params.longitudinal_time_constant_s;
  next.actuator_accel_m_s2 = state.actuator_accel_m_s2 + (cmd.accel - state.actuator_accel_m_s2) * lag_gain(dt, tau);
  const double a_drive = lag_mean(state.actuator_accel_m_s2, cmd.accel, dt, tau);

  const double v0 = std::clamp(state.speed_m_s, 0.0, params.max_speed_m_s);
  const Longitudinal lon = integrate_speed(params, v0, a_drive, dt);
  next.speed_m_s = lon.speed;
  next.accel_m_s2 = (lon.speed - v0) / dt;

  // The steering angle moves during the step; its mean sets the curvature of the arc.
  const double curvature = std::tan(0.5 * (state.steer_rad + next.steer_rad)) / params.wheelbase_m;
  next.pose = along_arc(state.pose, lon.distance, curvature);
  return next;
}

Pose2 centre_pose(const VehicleParams& params, const VehicleState& state) noexcept {
  const Vec2 c = state.pose.to_parent({params.rear_axle_to_centre_m, 0.0});
  return {c.x, c.y, state.pose.yaw};
}

Box3 footprint(const VehicleParams& params, const VehicleState& state) noexcept {
  Box3 box;
  box.pose = centre_pose(params, state);
  box.length = params.length_m;
  box.width = params.width_m;
  box.height = params.height_m;
  return box;
}

double turning_radius(const VehicleParams& params, double steer_rad) noexcept {
  return params.wheelbase_m / std::tan(steer_rad);
}

}  // namespace s2d::sim
