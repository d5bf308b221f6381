// The waypoint controller: the PID arithmetic by hand, the sign convention, input checks,
// and closed-loop step and ramp responses driving sim_harness's vehicle model (kinematic
// bicycle with actuator lags, defaults of vehicle_dynamics.hpp). The controller runs at the
// 10 Hz of the decision cycle and its command is held while the vehicle model steps at
// 100 Hz (what the 50 Hz sender does between decisions, without the gate's rate limits).

#include "s2d/runtime/control/waypoint_controller.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <vector>

#include "s2d/platform/alloc_counter.hpp"
#include "s2d/sim_harness/vehicle_dynamics.hpp"

namespace s2d::runtime {
namespace {

TEST(WindowPid, MatchesTheReferenceArithmetic) {
  // V2Xverse's PIDController: window of n zeros, I = mean(window), D = e - previous.
  WindowPid pid(PidGains{1.0, 0.2, 0.1, 5});
  EXPECT_DOUBLE_EQ(pid.step(1.0), 1.0 + 0.2 * (1.0 / 5) + 0.1 * 1.0);
  EXPECT_DOUBLE_EQ(pid.step(1.0), 1.0 + 0.2 * (2.0 / 5) + 0.0);
  EXPECT_DOUBLE_EQ(pid.step(0.5), 0.5 + 0.2 * (2.5 / 5) + 0.1 * -0.5);
  for (int i = 0; i < 5; ++i) (void)pid.step(2.0);  // the window forgets the old errors
  EXPECT_DOUBLE_EQ(pid.step(2.0), 2.0 + 0.2 * 2.0);
  pid.reset();
  EXPECT_DOUBLE_EQ(pid.step(1.0), 1.0 + 0.2 * 0.2 + 0.1);
}

TEST(WindowPid, WindowIsBroughtIntoItsBounds) {
  EXPECT_EQ(WindowPid(PidGains{1, 0, 0, 0}).gains().window, kMinPidWindow);
  EXPECT_EQ(WindowPid(PidGains{1, 0, 0, 100000}).gains().window, kMaxPidWindow);
}

Plan straight_plan(double speed_m_s, double y_m = 0.0) {
  Plan p;
  for (std::size_t k = 0; k < kPlanWaypoints; ++k) p.waypoints[k] = {speed_m_s * 0.5 * static_cast<double>(k + 1), y_m};
  return p;
}

TEST(WaypointController, TargetOnTheLeftSteersLeft) {
  // The sign flip of the V2Xverse port: y is left here, and positive steer turns left.
  WaypointController left(ControlConfig{});
  auto out = left.step(straight_plan(8.0, 1.0), 8.0);
  ASSERT_TRUE(out);
  EXPECT_GT(out->heading_error, 0.0);
  EXPECT_GT(out->steer, 0.0);
  WaypointController right(ControlConfig{});
  EXPECT_LT(right.step(straight_plan(8.0, -1.0), 8.0)->steer, 0.0);
  // Aim the farther of 2 s at the speed (16 m at 8 m/s) and 12 m along the path (0,0) ->
  // (4,1) -> (8,1) -> (12,1) -> (16,1): sqrt(17) + 8 m to (12, 1), then 4 - sqrt(17) m more.
  EXPECT_NEAR(out->heading_error, std::atan2(1.0, 20.0 - std::sqrt(17.0)) / (M_PI / 2), 1e-12);
  // Slow, the 12 m floor: sqrt(17) + 4 m to (8, 1), then 8 - sqrt(17) m more.
  WaypointController slow(ControlConfig{});
  EXPECT_NEAR(slow.step(straight_plan(8.0, 1.0), 2.0)->heading_error, std::atan2(1.0, 16.0 - std::sqrt(17.0)) / (M_PI / 2),
              1e-12);
  // A plan shorter than the aim distance: its last waypoint.
  ControlConfig far_distance;
  far_distance.aim_distance_m = 45.0;
  WaypointController far_path(far_distance);
  EXPECT_NEAR(far_path.step(straight_plan(8.0, 1.0), 8.0)->heading_error, std::atan2(1.0, 40.0) / (M_PI / 2), 1e-12);
  // In time (aim_distance_m = 0): 2 s = waypoint 3 = (16, 1); the reference's aim (0.75 s =
  // mean of waypoints 0 and 1 = (6, 1)), and the interpolation from the vehicle (0.25 s =
  // half-way to waypoint 0 = (2, 0.5)).
  ControlConfig reference;
  reference.aim_distance_m = 0.0;
  WaypointController two_seconds(reference);
  EXPECT_NEAR(two_seconds.step(straight_plan(8.0, 1.0), 8.0)->heading_error, std::atan2(1.0, 16.0) / (M_PI / 2), 1e-12);
  reference.aim_time_s = 0.75;
  WaypointController ref(reference);
  EXPECT_NEAR(ref.step(straight_plan(8.0, 1.0), 8.0)->heading_error, std::atan2(1.0, 6.0) / (M_PI / 2), 1e-12);
  reference.aim_time_s = 0.25;
  WaypointController near_aim(reference);
  EXPECT_NEAR(near_aim.step(straight_plan(8.0, 1.0), 8.0)->heading_error, std::atan2(0.5, 2.0) / (M_PI / 2), 1e-12);
  reference.aim_time_s = 9.0;  // beyond the plan: its last waypoint (40, 1)
  WaypointController far_aim(reference);
  EXPECT_NEAR(far_aim.step(straight_plan(8.0, 1.0), 8.0)->heading_error, std::atan2(1.0, 40.0) / (M_PI / 2), 1e-12);
}

TEST(WaypointController, DesiredSpeedAndBrakeRule) {
  WaypointController c(ControlConfig{});
  auto out = c.step(straight_plan(8.0), 0.0);
  ASSERT_TRUE(out);
  EXPECT_DOUBLE_EQ(out->desired_speed_m_s, 8.0);  // 4 m between waypoints 0.5 s apart, x 2
  EXPECT_EQ(out->brake, 0.0);
  EXPECT_DOUBLE_EQ(out->throttle, 0.75);  // saturated at max_throttle
  EXPECT_EQ(out->heading_error, 0.0);     // standing: no steering error accumulates
  // Faster than 1.1 x desired: brake, no throttle.
  out = c.step(straight_plan(8.0), 8.9);
  EXPECT_EQ(out->brake, 1.0);
  EXPECT_EQ(out->throttle, 0.0);
  // Within 1.1 x desired: no brake.
  EXPECT_EQ(c.step(straight_plan(8.0), 8.7)->brake, 0.0);
  // A stop plan (all waypoints on the vehicle): desired 0 < 0.1, brake, steering straight.
  out = c.step(Plan{}, 5.0);
  EXPECT_EQ(out->brake, 1.0);
  EXPECT_EQ(out->heading_error, 0.0);
}

TEST(WaypointController, RefusesBadInputWithoutTouchingItsState) {
  WaypointController c(ControlConfig{});
  Plan bad = straight_plan(8.0);
  bad.waypoints[3].y_m = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(c.step(bad, 1.0).error().code(), platform::Errc::kInvalidArgument);
  bad = straight_plan(8.0);
  bad.waypoints[9].x_m = 1e6;
  EXPECT_FALSE(c.step(bad, 1.0));
  EXPECT_FALSE(c.step(straight_plan(8.0), -0.1));
  EXPECT_FALSE(c.step(straight_plan(8.0), std::numeric_limits<double>::infinity()));
  // State untouched: the first good step equals a fresh controller's.
  WaypointController fresh(ControlConfig{});
  EXPECT_DOUBLE_EQ(c.step(straight_plan(8.0, 0.5), 3.0)->steer, fresh.step(straight_plan(8.0, 0.5), 3.0)->steer);
}

TEST(WaypointController, StepMakesNoHeapAllocation) {
  ASSERT_TRUE(platform::counting_active());
  WaypointController c(ControlConfig{});
  const Plan plan = straight_plan(8.0, 0.3);
  double sink = 0.0;
  const platform::AllocationScope scope;
  for (int i = 0; i < 1000; ++i) sink += c.step(plan, 0.008 * i)->steer;
  EXPECT_EQ(scope.count(), 0U);
  EXPECT_TRUE(std::isfinite(sink));
}

// --- closed loop -----------------------------------------------------------------------

struct Sample {
  double t, speed, y, steer, throttle, brake, desired;
};

// A planner that follows the line y = lateral(t) in the world at speed profile v_ref(t):
// waypoint k is where a point moving from the vehicle's own abscissa at v_ref would be at
// t + 0.5 (k + 1), on the line; given in the ego frame.
class ClosedLoop {
 public:
  explicit ClosedLoop(ControlConfig config = {}) : controller_(config) {}

  std::function<double(double)> v_ref = [](double) { return 8.0; };
  std::function<double(double)> lateral = [](double) { return 0.0; };
  bool stop_plan_from = false;
  double stop_time = 1e9;

  std::vector<Sample> run(double seconds, sim::VehicleState start = {}) {
    std::vector<Sample> out;
    state_ = start;
    sim::VehicleControl control;
    const int substeps = 10;  // 100 Hz dynamics under a 10 Hz controller
    ControlOutput last{};
    for (int cycle = 0; cycle < static_cast<int>(seconds * 10.0 + 0.5); ++cycle) {
      const double t = 0.1 * cycle;
      auto result = controller_.step(plan(t), state_.speed_m_s);
      EXPECT_TRUE(result);
      last = *result;
      control = {last.steer, last.throttle, last.brake};
      for (int s = 0; s < substeps; ++s) state_ = sim::step(params_, state_, control, 0.1 / substeps);
      out.push_back({t + 0.1, state_.speed_m_s, state_.pose.y, last.steer, last.throttle, last.brake, last.desired_speed_m_s});
    }
    EXPECT_EQ(state_.counters.clamped_controls, 0U);
    EXPECT_EQ(state_.counters.non_finite_controls, 0U);
    return out;
  }

 private:
  Plan plan(double t) const {
    Plan p;
    if (t >= stop_time) {
      for (auto& w : p.waypoints) w = {0.0, 0.0};  // stay here
      return p;
    }
    double s = state_.pose.x;
    double tau = t;
    const double dt = 0.01;
    for (std::size_t k = 0; k < kPlanWaypoints; ++k) {
      const double until = t + 0.5 * static_cast<double>(k + 1);
      while (tau < until - 1e-9) {
        s += v_ref(tau + dt / 2) * dt;  // midpoint rule: exact for ramps
        tau += dt;
      }
      const sim::Vec2 local = state_.pose.to_local({s, lateral(until)});
      p.waypoints[k] = {local.x, local.y};
    }
    return p;
  }

  sim::VehicleParams params_;
  sim::VehicleState state_;
  WaypointController controller_;
};

void print_every(const std::vector<Sample>& s, int stride) {
  if (std::getenv("S2D_CONTROL_TRACE") == nullptr) return;
  for (std::size_t i = 0; i < s.size(); i += static_cast<std::size_t>(stride)) {
    std::printf("t %5.1f v %6.3f y %6.3f steer %6.3f thr %5.3f brk %3.1f des %5.2f\n", s[i].t, s[i].speed, s[i].y,
                s[i].steer, s[i].throttle, s[i].brake, s[i].desired);
  }
}

TEST(ClosedLoop, StraightPlanAtEightFromRestReachesAndHoldsTheSpeed) {
  ClosedLoop loop;
  const auto s = loop.run(40.0);
  print_every(s, 5);
  // Rise: 95 % of 8 m/s within 5 s (full throttle 0.75 gives about 2.6 m/s^2).
  const auto reached = std::find_if(s.begin(), s.end(), [](const Sample& x) { return x.speed >= 0.95 * 8.0; });
  ASSERT_NE(reached, s.end());
  EXPECT_LE(reached->t, 5.0);
  // Overshoot: the speed PID's window fills with the clipped error (0.35) while the throttle
  // is saturated, so its integral (1.0 x mean) still pushes when the speed arrives; with the
  // 0.2 s actuator lag the peak is 8.85 m/s and the brake rule (> 1.1 x 8 = 8.8 m/s) fires
  // once. Bound: peak below 8.9 m/s (11 %), braking in at most 2 consecutive cycles, once.
  double peak = 0.0;
  int brake_cycles = 0, brake_pulses = 0;
  bool braking = false;
  for (const Sample& x : s) {
    peak = std::max(peak, x.speed);
    if (x.brake > 0.0) {
      ++brake_cycles;
      if (!braking) ++brake_pulses;
    }
    braking = x.brake > 0.0;
  }
  EXPECT_LE(peak, 8.9);
  EXPECT_LE(brake_cycles, 2);
  EXPECT_LE(brake_pulses, 1);
  // Hold, 10 s .. 40 s: within +-0.05 m/s of 8 (the steady state sits 8 mm/s low: the
  // proportional part carries the 0.05 throttle against drag and rolling resistance), and
  // no sustained oscillation: peak to peak over the last 10 s at most 0.01 m/s.
  double lo = 1e9, hi = -1e9, late_lo = 1e9, late_hi = -1e9;
  for (const Sample& x : s) {
    if (x.t >= 10.0) {
      lo = std::min(lo, x.speed);
      hi = std::max(hi, x.speed);
    }
    if (x.t >= 30.0) {
      late_lo = std::min(late_lo, x.speed);
      late_hi = std::max(late_hi, x.speed);
    }
  }
  EXPECT_GE(lo, 8.0 - 0.05);
  EXPECT_LE(hi, 8.0 + 0.05);
  EXPECT_LE(late_hi - late_lo, 0.01);
  std::printf("straight 8 m/s: 95%% at %.1f s, peak %.3f m/s, %d brake cycle(s), hold band [%.3f, %.3f], "
              "last 10 s p-p %.4f m/s\n", reached->t, peak, brake_cycles, lo, hi, late_hi - late_lo);
}

struct LateralResult {
  double settle = 0.0;      // last time after the step with |y - 1| > 0.1, from the step
  double overshoot = 0.0;   // max(y - 1)
  double late_worst = 0.0;  // max |y - 1| from 13 s after the step
};

LateralResult lateral_step(double speed, ControlConfig config = {}) {
  ClosedLoop loop(config);
  loop.v_ref = [speed](double) { return speed; };
  loop.lateral = [](double t) { return t >= 2.0 ? 1.0 : 0.0; };
  sim::VehicleState start;
  start.speed_m_s = speed;
  const auto s = loop.run(20.0, start);
  print_every(s, 2);
  LateralResult r;
  for (const Sample& x : s) {
    if (x.t < 2.0) continue;
    r.overshoot = std::max(r.overshoot, x.y - 1.0);
    if (std::abs(x.y - 1.0) > 0.1) r.settle = x.t - 2.0;
    if (x.t >= 15.0) r.late_worst = std::max(r.late_worst, std::abs(x.y - 1.0));
  }
  return r;
}

TEST(ClosedLoop, LateralOffsetStepConverges) {
  // A 1 m step of the planned line, at 8 m/s: within 10 cm 2 s after the step, at most 15 cm
  // past it, and on it (1 cm) from 13 s after.
  const LateralResult fast = lateral_step(8.0);
  EXPECT_LE(fast.settle, 2.0);
  EXPECT_LE(fast.overshoot, 0.15);
  EXPECT_LE(fast.late_worst, 0.01);
  // At 4 m/s the look-ahead is half as far: slower and less damped, still converging.
  const LateralResult slow = lateral_step(4.0);
  EXPECT_LE(slow.settle, 8.0);
  EXPECT_LE(slow.overshoot, 0.3);
  EXPECT_LE(slow.late_worst, 0.05);
  std::printf("1 m lateral step at 8 m/s: within 0.1 m after %.1f s, overshoot %.3f m, |error| after 13 s <= %.4f m\n",
              fast.settle, fast.overshoot, fast.late_worst);
  std::printf("1 m lateral step at 4 m/s: within 0.1 m after %.1f s, overshoot %.3f m, |error| after 13 s <= %.4f m\n",
              slow.settle, slow.overshoot, slow.late_worst);
}

TEST(ClosedLoop, ReferenceAimIsUnderdampedOnThisVehicle) {
  // Why aim_time_s departs from V2Xverse's 0.75 s: measured here, so the claim stays true.
  ControlConfig reference;
  reference.aim_distance_m = 0.0;
  reference.aim_time_s = 0.75;
  const LateralResult r = lateral_step(8.0, reference);
  EXPECT_GT(r.overshoot, 0.5);
  EXPECT_GT(r.late_worst, 0.1);
  std::printf("reference aim 0.75 s: overshoot %.3f m, |error| after 13 s %.3f m\n", r.overshoot, r.late_worst);
}

TEST(ClosedLoop, RampInDesiredSpeedIsFollowed) {
  ClosedLoop loop;
  loop.v_ref = [](double t) { return std::min(1.0 * t, 8.0); };  // 1 m/s^2 from rest to 8
  const auto s = loop.run(20.0);
  print_every(s, 5);
  double worst = 0.0;
  for (const Sample& x : s) {
    if (x.t < 1.0) continue;  // the first second starts from rest
    worst = std::max(worst, std::abs(x.speed - std::min(x.t, 8.0)));
  }
  // The rule's desired speed is the plan's speed 0.75 s ahead (between waypoints 0 and 1),
  // so on a 1 m/s^2 ramp the vehicle runs up to ~0.75 m/s ahead of v_ref(t), less its lag.
  EXPECT_LE(worst, 1.0);
  EXPECT_NEAR(s.back().speed, 8.0, 0.15);
  std::printf("ramp 1 m/s^2 to 8 m/s: worst |v - v_ref(t)| after 1 s = %.3f m/s\n", worst);
}

TEST(ClosedLoop, StopPlanBrakesToRest) {
  ClosedLoop loop;
  loop.stop_time = 15.0;
  const auto s = loop.run(25.0);
  print_every(s, 5);
  double stopped_at = -1.0;
  for (const Sample& x : s) {
    if (x.t <= 15.0) continue;
    EXPECT_EQ(x.throttle, 0.0) << x.t;
    EXPECT_EQ(x.brake, 1.0) << x.t;
    if (stopped_at < 0 && x.speed == 0.0) stopped_at = x.t;
  }
  ASSERT_GT(stopped_at, 0.0);
  EXPECT_LE(stopped_at - 15.0, 2.0);  // from 8 m/s at 8 m/s^2 (+ 0.2 s lag): about 1.3 s
  EXPECT_EQ(s.back().speed, 0.0);
  std::printf("stop plan from 8 m/s: at rest %.1f s after the plan changed\n", stopped_at - 15.0);
}

}  // namespace
}  // namespace s2d::runtime
