#include "s2d/sim_harness/vehicle_dynamics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "s2d/sim_harness/random.hpp"

namespace s2d::sim {
namespace {

constexpr double kG = 9.80665;

// A vehicle without resistance or lag, so the hand formulas hold exactly.
VehicleParams ideal() {
  VehicleParams p;
  p.rolling_resistance = 0.0;
  p.drag_area_m2 = 0.0;
  p.longitudinal_time_constant_s = 0.0;
  p.max_speed_m_s = 100.0;
  return p;
}

VehicleState run(const VehicleParams& p, VehicleState s, VehicleControl c, double dt, int steps) {
  for (int i = 0; i < steps; ++i) s = step(p, s, c, dt);
  return s;
}

TEST(VehicleDynamics, StraightLineAccelerationMatchesTheAnalyticCurveWithDrag) {
  // dv/dt = A - k v^2 from rest: v = sqrt(A/k) tanh(sqrt(A k) t), x = ln(cosh(sqrt(A k) t)) / k.
  VehicleParams p = ideal();
  p.rolling_resistance = 0.015;
  p.drag_area_m2 = 2.0 * 0.01 * p.mass_kg / p.air_density_kg_m3;  // k = 0.01 / m: visible curvature
  ASSERT_NEAR(p.drag_per_metre(), 0.01, 1e-15);
  const double a = p.max_accel_m_s2 - p.rolling_resistance * kG;
  const double k = p.drag_per_metre();
  const double v_inf = std::sqrt(a / k), rate = std::sqrt(a * k);

  VehicleState s;
  const double dt = 0.01;
  for (int second = 1; second <= 20; ++second) {
    s = run(p, s, {0.0, 1.0, 0.0}, dt, 100);
    const double t = second;
    EXPECT_NEAR(s.speed_m_s, v_inf * std::tanh(rate * t), 1e-4) << "t = " << t;
    EXPECT_NEAR(s.pose.x, std::log(std::cosh(rate * t)) / k, 1e-3) << "t = " << t;
  }
  EXPECT_NEAR(s.pose.y, 0.0, 1e-12);
  EXPECT_LT(s.speed_m_s, v_inf);
}

TEST(VehicleDynamics, LongitudinalLagReachesSixtyThreePercentAtTau) {
  VehicleParams p = ideal();
  p.longitudinal_time_constant_s = 0.2;
  const double tau = p.longitudinal_time_constant_s, a = p.max_accel_m_s2;
  for (double dt : {0.01, 0.05, 0.1}) {
    const int steps = static_cast<int>(std::lround(tau / dt));
    const VehicleState s = run(p, {}, {0.0, 1.0, 0.0}, dt, steps);
    // Exact discretisation: independent of the step.
    EXPECT_NEAR(s.actuator_accel_m_s2 / a, 1.0 - std::exp(-1.0), 1e-12) << "dt = " << dt;
  }
  // Speed under the lagged acceleration: v = a (t - tau (1 - exp(-t / tau))), exact too.
  const VehicleState s = run(p, {}, {0.0, 1.0, 0.0}, 0.01, 100);
  EXPECT_NEAR(s.speed_m_s, a * (1.0 - tau * (1.0 - std::exp(-1.0 / tau))), 1e-9);
}

TEST(VehicleDynamics, BrakingDistanceIsVSquaredOverTwoB) {
  const VehicleParams p = ideal();
  VehicleState s;
  s.speed_m_s = 20.0;
  const double dt = 0.01;
  int steps = 0;
  while (s.speed_m_s > 0.0 && steps < 10000) {
    s = step(p, s, {0.0, 0.0, 1.0}, dt);
    ++steps;
  }
  EXPECT_NEAR(s.pose.x, 20.0 * 20.0 / (2.0 * p.max_brake_decel_m_s2), 1e-9);  // 25 m
  EXPECT_NEAR(steps, 250, 1);                                                   // 2.5 s
  // Held on the brake it stays at rest: no reverse, no creep.
  const VehicleState held = run(p, s, {0.0, 0.0, 1.0}, dt, 100);
  EXPECT_EQ(held.speed_m_s, 0.0);
  EXPECT_EQ(held.pose.x, s.pose.x);
}

TEST(VehicleDynamics, ActuatorLagLengthensTheBrakingDistanceByAboutVTau) {
  const VehicleParams p;  // defaults: lag, drag, rolling resistance
  VehicleState s;
  s.speed_m_s = 20.0;
  s = run(p, s, {0.0, 0.0, 1.0}, 0.01, 1000);
  const double ideal_distance = 20.0 * 20.0 / (2.0 * p.max_brake_decel_m_s2);
  EXPECT_EQ(s.speed_m_s, 0.0);
  EXPECT_GT(s.pose.x, ideal_distance);
  EXPECT_LT(s.pose.x, ideal_distance + 20.0 * p.longitudinal_time_constant_s);
}

TEST(VehicleDynamics, ConstantSteerDrivesTheBicycleTurningRadius) {
  VehicleParams p = ideal();
  for (double delta : {0.3, -0.15}) {
    const double radius = turning_radius(p, delta);
    ASSERT_NEAR(radius, p.wheelbase_m / std::tan(delta), 1e-15);
    VehicleState s;
    s.speed_m_s = 5.0;
    s.steer_rad = delta;  // settled
    const VehicleControl c{delta / p.max_steer_rad, 0.0, 0.0};
    const Vec2 centre{0.0, radius};  // to the left of the start for a left turn
    for (int i = 0; i < 2000; ++i) {
      s = step(p, s, c, 0.01);
      ASSERT_NEAR(norm(s.pose.position() - centre), std::abs(radius), 1e-9 * std::abs(radius)) << i;
    }
    EXPECT_NEAR(s.speed_m_s, 5.0, 1e-12);
    // Yaw after 100 m of arc: s / R.
    EXPECT_NEAR(s.pose.yaw, wrap_angle(100.0 / radius), 1e-9);
  }
}

TEST(VehicleDynamics, SteeringStepShowsTheLagTimeConstant) {
  const VehicleParams p;
  const double tau = p.steer_time_constant_s;
  const double target = 0.1 * p.max_steer_rad;
  ASSERT_LT(target / tau, p.max_steer_rate_rad_s) << "the step must stay below the rate limit";
  for (double dt : {0.01, 0.051}) {
    const int steps = static_cast<int>(std::lround(tau / dt));
    const VehicleState s = run(p, {}, {0.1, 0.0, 0.0}, dt, steps);
    EXPECT_NEAR(s.steer_rad / target, 1.0 - std::exp(-1.0), 1e-12) << "dt = " << dt;
  }
  const VehicleState s3 = run(p, {}, {0.1, 0.0, 0.0}, 0.01, static_cast<int>(std::lround(3.0 * tau / 0.01)));
  EXPECT_NEAR(s3.steer_rad / target, 1.0 - std::exp(-3.0), 1e-12);  // 95 %
}

TEST(VehicleDynamics, SteeringRateLimitBindsOnALargeStep) {
  const VehicleParams p;
  ASSERT_GT(p.max_steer_rad / p.steer_time_constant_s, p.max_steer_rate_rad_s);
  const double dt = 0.01;
  VehicleState s;
  s = run(p, s, {1.0, 0.0, 0.0}, dt, 10);
  EXPECT_NEAR(s.steer_rad, 0.1 * p.max_steer_rate_rad_s, 1e-12);  // a ramp at the limit
  double previous = s.steer_rad;
  for (int i = 0; i < 1000; ++i) {
    s = step(p, s, {1.0, 0.0, 0.0}, dt);
    ASSERT_LE(s.steer_rad - previous, p.max_steer_rate_rad_s * dt + 1e-15);
    ASSERT_LE(s.steer_rad, p.max_steer_rad);
    previous = s.steer_rad;
  }
  EXPECT_NEAR(s.steer_rad, p.max_steer_rad, 1e-6);
}

TEST(VehicleDynamics, SpeedNeverNegativeNorAboveTheGovernor) {
  VehicleParams p;
  p.max_speed_m_s = 12.0;
  Rng rng(11);
  VehicleState s;
  for (int i = 0; i < 20000; ++i) {
    const VehicleControl c{rng.uniform(-1.2, 1.2), rng.uniform(0.0, 1.0), rng.bernoulli(0.3) ? 1.0 : 0.0};
    s = step(p, s, c, 0.05);
    ASSERT_GE(s.speed_m_s, 0.0);
    ASSERT_LE(s.speed_m_s, p.max_speed_m_s);
    ASSERT_LE(std::abs(s.steer_rad), p.max_steer_rad);
  }
}

TEST(VehicleDynamics, BrakeOverridesThrottle) {
  const VehicleParams p = ideal();
  VehicleState s;
  s.speed_m_s = 10.0;
  const VehicleState both = step(p, s, {0.0, 1.0, 1.0}, 0.1);
  const VehicleState brake = step(p, s, {0.0, 0.0, 1.0}, 0.1);
  EXPECT_EQ(both, brake);
  EXPECT_NEAR(brake.speed_m_s, 10.0 - 0.1 * p.max_brake_decel_m_s2, 1e-12);
}

TEST(VehicleDynamics, NonFiniteControlMeansFullBrakeSteeringHeldAndIsCounted) {
  const VehicleParams p;
  VehicleState s;
  s.speed_m_s = 10.0;
  s.steer_rad = 0.1;
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  int n = 0;
  for (const VehicleControl c : {VehicleControl{nan, 0.0, 0.0}, VehicleControl{0.0, inf, 0.0},
                                 VehicleControl{-1.0, 1.0, -inf}}) {
    const VehicleState next = step(p, s, c, 0.1);
    ++n;
    EXPECT_EQ(next.counters.non_finite_controls, s.counters.non_finite_controls + 1);
    EXPECT_EQ(next.steer_rad, 0.1);             // held
    EXPECT_LT(next.actuator_accel_m_s2, 0.0);   // braking demand building up
    EXPECT_LT(next.speed_m_s, s.speed_m_s);
    s = next;
  }
  EXPECT_EQ(s.counters.non_finite_controls, static_cast<std::uint32_t>(n));
  s = run(p, s, {nan, nan, nan}, 0.1, 50);
  EXPECT_EQ(s.speed_m_s, 0.0);
  EXPECT_EQ(s.steer_rad, 0.1);
  EXPECT_EQ(s.counters.non_finite_controls, static_cast<std::uint32_t>(n + 50));
  EXPECT_EQ(s.counters.clamped_controls, 0U);
}

TEST(VehicleDynamics, OutOfRangeControlsSaturateAndAreCounted) {
  const VehicleParams p;
  const VehicleState s;
  const VehicleState over = step(p, s, {2.5, 1.5, 0.0}, 0.1);
  const VehicleState full = step(p, s, {1.0, 1.0, 0.0}, 0.1);
  EXPECT_EQ(over.pose, full.pose);
  EXPECT_EQ(over.steer_rad, full.steer_rad);
  EXPECT_EQ(over.counters.clamped_controls, 1U);
  EXPECT_EQ(full.counters.clamped_controls, 0U);
}

TEST(VehicleDynamics, BadTimeStepsLeaveTheStateAndAreCounted) {
  const VehicleParams p;
  VehicleState s;
  s.speed_m_s = 3.0;
  for (double dt : {0.0, -0.1, 2.0, std::numeric_limits<double>::quiet_NaN()}) {
    VehicleState next = step(p, s, {0.5, 1.0, 0.0}, dt);
    EXPECT_EQ(next.counters.rejected_steps, 1U);
    next.counters = s.counters;
    EXPECT_EQ(next, s);
  }
}

TEST(VehicleDynamics, FootprintIsCentredAheadOfTheRearAxle) {
  const VehicleParams p;
  VehicleState s;
  s.pose = {10.0, 5.0, std::numbers::pi / 2.0};
  const Box3 box = footprint(p, s);
  EXPECT_NEAR(box.pose.x, 10.0, 1e-12);
  EXPECT_NEAR(box.pose.y, 5.0 + p.rear_axle_to_centre_m, 1e-12);
  EXPECT_EQ(box.pose.yaw, s.pose.yaw);
  EXPECT_EQ(box.length, p.length_m);
  EXPECT_EQ(box.width, p.width_m);
}

TEST(VehicleDynamics, DeterministicAndPure) {
  const VehicleParams p;
  const auto drive = [&] {
    Rng rng(99);
    VehicleState s;
    for (int i = 0; i < 5000; ++i) {
      s = step(p, s, {rng.uniform(-1.0, 1.0), rng.uniform(), rng.bernoulli(0.1) ? 1.0 : 0.0}, 0.05);
    }
    return s;
  };
  const VehicleState a = drive(), b = drive();
  EXPECT_EQ(a, b);  // bit for bit
  EXPECT_GT(norm(a.pose.position()), 1.0);  // it did drive somewhere
}

}  // namespace
}  // namespace s2d::sim
