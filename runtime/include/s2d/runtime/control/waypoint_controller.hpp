#pragma once
// Lateral and longitudinal control: a 10-waypoint plan -> steer, throttle, brake.
//
// The rules are those of the CARLA agents behind Select2Drive's planner (V2Xverse, which
// takes them from TransFuser / TCP `control_pid`):
//   aim point      = mean of waypoints 0 and 1 (0.75 s ahead; here aim_distance_m along
//                    the plan, default 12 m, or aim_time_s: see ControlConfig for why)
//   heading error  = angle of the aim point / 90 degrees; 0 when not moving (speed < 0.01
//                    m/s), so the integral does not accumulate while standing
//   steer          = clip(turn PID(heading error), -1, 1)
//   desired speed  = |waypoint 1 - waypoint 0| / waypoint spacing (x 2 for 0.5 s)
//   brake          = desired < brake_speed or speed > brake_ratio * desired (binary)
//   throttle       = clip(speed PID(clip(desired - speed, 0, clip_delta)), 0, max_throttle),
//                    0 while braking
// Gains: V2Xverse simulation/leaderboard/team_code/v2x_config.py (GlobalConfig): turn
// (1.0, 0.2, 0.1) over 5 steps, speed (5.0, 1.0, 0.1) over 20, max_throttle 0.75,
// brake_speed 0.1, brake_ratio 1.1, clip_delta 0.35.
//
// SIGN: the plan is in the ego frame with x forward and y LEFT, and positive steer turns
// LEFT (ISO 8855, as sim_harness's vehicle model and the CAN frame). CARLA's positive steer
// turns RIGHT: the V2Xverse / TransFuser code computes its angle as
// pi/2 - atan2(forward, right) = atan2(right, forward), positive for a target on the right.
// Here the angle is atan2(left, forward), the negative of CARLA's: that is the sign flip of
// the port, and a test checks that a target on the left steers left.

#include <array>
#include <cstddef>

#include "s2d/platform/status.hpp"
#include "s2d/runtime/control/window_pid.hpp"

namespace s2d::runtime {

inline constexpr std::size_t kPlanWaypoints = 10;

struct Waypoint {
  double x_m = 0.0;  // forward
  double y_m = 0.0;  // left
};

// Waypoint k is where the planner wants the vehicle (k + 1) * waypoint_period after the
// plan's time, in the ego frame at that time.
struct Plan {
  std::array<Waypoint, kPlanWaypoints> waypoints{};
};

struct ControlConfig {
  PidGains turn{1.0, 0.2, 0.1, 5};
  PidGains speed{5.0, 1.0, 0.1, 20};
  double max_throttle = 0.75;
  double brake_speed_m_s = 0.1;     // desired speed below which the plan means "stop"
  double brake_ratio = 1.1;         // brake when speed > ratio * desired
  double clip_delta_m_s = 0.35;     // the speed error the speed PID sees is clipped to [0, this]
  double waypoint_period_s = 0.5;   // spacing of the planner's waypoints in time
  // Where on the plan the steering aims, as time ahead along the waypoints (linear between
  // them, the vehicle at time 0). DEPARTURE from the reference: TransFuser / V2Xverse aim at
  // the mean of waypoints 0 and 1, i.e. 0.75 s. On the SIL vehicle (0.51 s steering lag,
  // 30 deg lock) that is underdamped: a 1 m lateral step at 8 m/s overshoots by 0.65 m and
  // is not within 0.1 m after 18 s (measured, control_tests). The steer law is
  // proportional to the aim ANGLE, so the look-ahead at which it steers a circle of radius
  // R exactly is pi L / (kp lock) = 17 m for L = 2.85 m, kp = 1, lock = 0.52 rad, whatever R:
  // 2 s at 8 m/s. With 2 s the same step settles within 0.1 m in under 1 s with 9 cm
  // overshoot. CARLA's vehicles turn their wheels much farther per unit of steer, which is
  // why the short aim works there.
  double aim_time_s = 2.0;
  // When > 0, the steering aims along the plan's path (the vehicle, then the waypoints; the
  // last waypoint when the plan is shorter) at the farther of aim_time_s x speed and this
  // distance. Measured in the SIL closed loop (expert waypoints -> PID -> CAN -> vehicle, 31
  // routes, `s2d sil suite --no-lidar --driver expert-can`): the time alone aims too close
  // when slow and cuts into the oncoming lane after turns. With a distance alone, suite seed
  // 1 scored 74.3 / 87.4 / 94.6 / 95.7 / 88.6 / 89.0 / 68.7 at 8 / 10 / 12 / 13 / 15 / 17 /
  // 20 m (time alone, best at 3 s: 86.9; at 2 s: 78.5), and the response is not smooth (single
  // collisions flip routes). 12 m with the 2 s time kept 97 / 99.5 / 97 % of the expert's own
  // score on seeds 1 / 2 / 3 and the 8 m/s lateral step response of aim_time_s alone.
  double aim_distance_m = 12.0;
  double command_rate_hz = 50.0;    // CAN command frames per second (the sender's rate)
};

struct ControlOutput {
  double steer = 0.0;     // [-1, 1], positive = left
  double throttle = 0.0;  // [0, max_throttle]
  double brake = 0.0;     // 0 or 1
  double desired_speed_m_s = 0.0;
  double heading_error = 0.0;  // aim angle / 90 deg, positive = left
};

class WaypointController {
 public:
  // Waypoints farther than this from the vehicle are not a plan but a fault.
  static constexpr double kMaxWaypointRangeM = 200.0;

  explicit WaypointController(const ControlConfig& config) noexcept;

  // One decision cycle. A plan with a non-finite or absurd waypoint, or a speed that is
  // negative or not finite, is refused with kInvalidArgument and the controller's state is
  // left as it was (the caller publishes "no plan" and the safety gate stops the vehicle).
  [[nodiscard]] platform::Expected<ControlOutput> step(const Plan& plan, double speed_m_s) noexcept;

  // Forgets the PID windows (after a controlled stop, before engaging again).
  void reset() noexcept;

  [[nodiscard]] const ControlConfig& config() const noexcept { return config_; }

 private:
  ControlConfig config_;
  WindowPid turn_;
  WindowPid speed_;
};

}  // namespace s2d::runtime
