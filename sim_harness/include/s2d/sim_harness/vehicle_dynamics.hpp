#pragma once
// Vehicle dynamics of the ego and supporter vehicles: a kinematic bicycle referenced at the
// centre of the rear axle, with first-order actuator lag, a steering-rate limit and
// acceleration limits. It is driven by the signals that will later arrive over CAN (issue 5):
// steer in [-1, 1], throttle in [0, 1], brake in [0, 1] (binary in the paper).
//
// Why kinematic: at town speeds (< 15 m/s) and the lateral accelerations a careful driver
// uses (< 4 m/s^2) tyre slip is small, and the kinematic model is the standard planning /
// control abstraction (Rajamani, "Vehicle Dynamics and Control", 2nd ed., sec. 2.2; Polack et
// al., "The kinematic bicycle model: a consistent model for planning feasible trajectories
// for autonomous vehicles?", IEEE IV 2017: consistent while the lateral acceleration stays
// below about 0.5 mu g). Why the rear axle: there the velocity is along the body axis (no
// side slip angle), so the yaw rate is exactly v tan(delta) / L and the turning radius of
// that point exactly L / tan(delta).
//
// Sign convention (ISO 8855, right-handed world of geometry.hpp): positive steer turns LEFT
// (counter-clockwise, positive yaw rate). CARLA's steer is the opposite (positive turns
// right, its frame is left-handed); a controller ported from V2Xverse must flip the sign.

#include <cstdint>

#include "s2d/sim_harness/geometry.hpp"

namespace s2d::sim {

struct VehicleParams {
  // Geometry. Defaults: the Lincoln MKZ 2017, the ego of V2Xverse (`vehicle.lincoln.mkz2017`
  // in V2Xverse simulation/leaderboard/leaderboard/scenarios/route_scenario.py); wheelbase,
  // length, width and height are the manufacturer's figures (2.85 m = 112.2 in, 4.93 m,
  // 1.86 m without mirrors, 1.48 m).
  double wheelbase_m = 2.85;
  double length_m = 4.93;
  double width_m = 1.86;
  double height_m = 1.48;
  // Rear axle to the centre of the footprint. Assumption: a sedan's overhangs are nearly
  // equal, so the body centre sits close to mid-wheelbase.
  double rear_axle_to_centre_m = 1.40;

  // Steering (road-wheel angle). Assumption: 30 deg lock, typical of passenger cars; with
  // this wheelbase and a 1.6 m track the outer front wheel turns on a circle of about 12.8 m,
  // in the range quoted for mid-size sedans.
  double max_steer_rad = 0.5236;
  // Assumption: 0.6 rad/s (34 deg/s) at the road wheels, about 550 deg/s at the hand wheel
  // with a 16:1 ratio, within what electric power steering delivers. Autoware's
  // simple_planning_simulator defaults to 5 rad/s, a clamp that never binds.
  double max_steer_rate_rad_s = 0.6;
  // First-order lag of the steering actuator. Autoware's simple_planning_simulator
  // (DELAY_STEER_ACC, README defaults) uses a 0.27 s time constant and a 0.24 s dead time.
  // The dead time is folded into the lag, exp(-theta s) ~ 1 / (1 + theta s), the first-order
  // approximation of model-reduction rules (Skogestad, J. Process Control 13, 2003), so
  // 0.27 + 0.24 = 0.51 s.
  double steer_time_constant_s = 0.51;

  // Longitudinal. Assumptions: full throttle gives 3.5 m/s^2 (0-100 km/h in about 8 s, a
  // typical mid-size sedan); full brake 8 m/s^2 (dry asphalt, mu ~ 0.8-0.9, ABS).
  double max_accel_m_s2 = 3.5;
  double max_brake_decel_m_s2 = 8.0;
  // Actuator lag (traction and brake force): Autoware's 0.1 s time constant plus 0.1 s dead
  // time, combined as above.
  double longitudinal_time_constant_s = 0.2;
  // Resistance: a = -c_rr g - (rho Cd A / 2m) v^2. Rolling resistance 0.015 (car tyres on
  // asphalt, 0.010-0.015); Cd A = 0.30 * 2.3 m^2; mass 1,700 kg (MKZ kerb weight class).
  double rolling_resistance = 0.015;
  double drag_area_m2 = 0.69;
  double air_density_kg_m3 = 1.225;  // ISA sea level
  double mass_kg = 1700.0;
  // A governor, not a drivetrain model: route speeds stay far below it.
  double max_speed_m_s = 40.0;

  [[nodiscard]] double drag_per_metre() const noexcept {  // k in a_drag = k v^2, 1/m
    return 0.5 * air_density_kg_m3 * drag_area_m2 / mass_kg;
  }
};

struct VehicleControl {
  double steer = 0.0;     // [-1, 1], fraction of max_steer_rad, positive = left
  double throttle = 0.0;  // [0, 1]
  double brake = 0.0;     // [0, 1]; the paper's planner sends 0 or 1
};

// Why counted inside the state: a vehicle's whole record is one value that the world
// copies, compares and writes to datasets; the world sums these for its report.
struct DynamicsCounters {
  std::uint32_t non_finite_controls = 0;  // replaced by the safe default
  std::uint32_t clamped_controls = 0;     // finite but outside its range, saturated
  std::uint32_t rejected_steps = 0;       // dt not finite or not in (0, 1] s: state kept
  friend constexpr bool operator==(const DynamicsCounters&, const DynamicsCounters&) noexcept = default;
};

struct VehicleState {
  Pose2 pose;                  // centre of the rear axle, heading of the body
  double speed_m_s = 0.0;      // along the heading, never negative
  double steer_rad = 0.0;      // actual road-wheel angle (after lag and rate limit)
  double accel_m_s2 = 0.0;     // net longitudinal acceleration over the last step
  double actuator_accel_m_s2 = 0.0;  // lagged traction (+) / brake (-) acceleration
  DynamicsCounters counters;
  friend constexpr bool operator==(const VehicleState&, const VehicleState&) noexcept = default;
};

// Advances the vehicle by dt seconds under a control held constant over the step.
[[nodiscard]] VehicleState step(const VehicleParams& params, const VehicleState& state,
                                const VehicleControl& control, double dt) noexcept;

// The body frame's pose at the footprint centre, and the footprint as a box.
[[nodiscard]] Pose2 centre_pose(const VehicleParams& params, const VehicleState& state) noexcept;
[[nodiscard]] Box3 footprint(const VehicleParams& params, const VehicleState& state) noexcept;

// Rear-axle turning radius of a steady turn at road-wheel angle delta: L / tan(delta).
[[nodiscard]] double turning_radius(const VehicleParams& params, double steer_rad) noexcept;

}  // namespace s2d::sim
