#pragma once
// The privileged expert: drives an agent vehicle along its route from ground truth, and
// produces what imitation learning needs every 0.1 s (the runtime's cycle):
//  - 10 future waypoints, the positions of its own plan at 0.5 s intervals over the next 5 s
//    (along its planned path at its planned speed profile), in the ego frame;
//  - the navigation target: the next point of the route's sparse plan ahead.
//
// Ego frame: origin at the footprint centre (where the roof LiDAR sits), x forward, y left,
// z up: the frame of the LiDAR points (lidar.hpp) and ISO 8855. TCP and Transfuser keep their
// waypoints in a frame with forward along -y ("flip y is (forward is negative in our
// waypoints)" in their control_pid) and derive the desired speed as
// |wp[0] - wp[1]| * 2 (0.5 s apart); that convention holds here too, the distance being
// frame-independent: ExpertOutput::desired_speed_from_waypoints() computes it.
//
// Driving: path tracking from the rear axle along the route (shifted left while overtaking)
// with curvature feedforward and lateral / heading feedback; speed from the lanes' limits and the curvature ahead (lateral acceleration at most
// `max_lateral_accel`), IDM distance keeping to the nearest body that is or will be in its
// path corridor (pedestrians and bicycles predicted `horizon_s` ahead at constant velocity),
// the world's right-of-way decision at intersections (the same rule as all traffic), the
// "don't block the box" rule, stopping for pedestrians on its path and overtaking bicycles
// when the way is free (the same geometry and free-band test as background traffic);
// otherwise it follows them. Optional control noise (as the paper does to widen the state
// distribution for imitation learning, after Codevilla et al.'s noise injection): an
// Ornstein-Uhlenbeck perturbation of steer and throttle/brake, off by default.

#include <array>
#include <cstdint>
#include <string_view>
#include <vector>

#include "s2d/sim_harness/path_corridor.hpp"
#include "s2d/sim_harness/random.hpp"
#include "s2d/sim_harness/traffic_models.hpp"
#include "s2d/sim_harness/vehicle_dynamics.hpp"
#include "s2d/sim_harness/world.hpp"

namespace s2d::sim {

inline constexpr std::size_t kWaypointCount = 10;
inline constexpr double kWaypointInterval = 0.5;  // seconds

struct ControlNoise {
  bool enabled = false;
  double steer_sigma = 0.06;     // stationary standard deviation, share of full lock
  double accel_sigma = 0.15;     // of throttle / brake
  double correlation_s = 0.8;    // time constant of the perturbation
};

struct ExpertConfig {
  double max_lateral_accel = 2.0;  // m/s^2 in curves
  double advisory_decel = 2.0;     // m/s^2: slowing for a lower limit or a curve ahead
  IdmParams idm{8.3, 1.2, 3.0, 2.0, 2.5, 4.0, 8.0};
  double corridor_margin = 0.5;    // beyond half its width: a wider berth than traffic keeps
  double horizon_s = 4.0;
  bool overtake_bicycles = true;
  double overtake_clearance = 1.0;
  double oncoming_speed = 10.0;
  double lateral_speed = 0.7;      // m/s for shifting to an overtaking offset and back
  // Steering: the path's curvature `preview_s` ahead of the rear axle as feedforward (the
  // steering actuator lags by about half a second), plus feedback on the rear axle's lateral
  // and heading error tuned as a second-order system of natural frequency `steer_omega` and
  // damping `steer_damping` (kinematic bicycle linearised at the rear axle).
  double preview_s = 0.6;
  double steer_omega = 1.6;    // rad/s
  double steer_damping = 1.0;
  // Navigation target: the sparse plan's next point more than this ahead along the route.
  double target_min_distance_m = 4.0;
  double target_spacing_m = 50.0;
  ControlNoise noise;
};

enum class ExpertReason : std::uint8_t {
  kCruise,
  kFollow,
  kYield,
  kPedestrian,
  kOvertake,
  kBlockedBox,
  kZebraClear,  // waits short of a zebra that someone crosses and the queue ahead leaves no room beyond
  kRouteEnd,
};
inline constexpr std::size_t kExpertReasonCount = static_cast<std::size_t>(ExpertReason::kRouteEnd) + 1;
[[nodiscard]] std::string_view to_string(ExpertReason reason) noexcept;

struct ExpertOutput {
  VehicleControl control;
  std::array<Vec2, kWaypointCount> waypoints{};        // ego frame
  std::array<Vec2, kWaypointCount> waypoints_world{};
  Vec2 target_point;                                    // ego frame
  Vec2 target_point_world;
  double acceleration = 0.0;     // the plan's demand now, m/s^2
  double planned_speed = 0.0;    // the plan's speed 0.5 s ahead
  ExpertReason reason = ExpertReason::kCruise;
  std::uint32_t obstruction = 0; // track id of what it keeps its distance to / yields to, 0: none
  bool held_short = false;       // stands short of the next intersection for what is ahead in its way
  std::vector<Vec2> planned_path;  // world frame, for pictures

  // TCP / Transfuser's convention: |wp[0] - wp[1]| * 2 for waypoints 0.5 s apart.
  [[nodiscard]] double desired_speed_from_waypoints() const noexcept { return 2.0 * norm(waypoints[1] - waypoints[0]); }
};

class Expert {
 public:
  // Drives world.agent(agent), which must be a vehicle agent with a route.
  Expert(const World& world, int agent, ExpertConfig config, const Rng& noise);

  // One 0.1 s decision from the world's state now; the caller sets output.control.
  [[nodiscard]] ExpertOutput drive(const World& world);

  [[nodiscard]] int agent() const noexcept { return agent_; }
  [[nodiscard]] const ExpertConfig& config() const noexcept { return config_; }
  [[nodiscard]] std::span<const double> target_stations() const noexcept { return targets_; }
  // Where its route crosses a zebra, which it keeps clear of while someone crosses (zebra_stop).
  struct ZebraSpan {
    double from = 0.0, to = 0.0;  // route arc lengths where the route enters and leaves it
    int crossing = -1;
    double along = 0.0;           // where on the zebra the route crosses it (ZebraAxis::along)
  };
  [[nodiscard]] std::span<const ZebraSpan> zebra_spans() const noexcept { return zebras_; }

 private:
  void build_path(const World& world, const Agent& me);
  [[nodiscard]] double speed_limit_at(const World& world, const Agent& me, double route_s) const;
  void build_speed_profile(const World& world, const Agent& me);
  [[nodiscard]] double allowed_speed(double front) const noexcept;
  [[nodiscard]] double plan_accel(double speed, double front, double leader_s, double leader_speed, bool pedestrian,
                                  double stop_s) const noexcept;
  void update_overtaking(const World& world, const Agent& me, const Obstruction& leader, const CorridorQuery& query);
  void sample_route_ahead(const RouteTrack& t, double length, double spacing);
  [[nodiscard]] bool room_to_follow_on_route(const World& world, const Agent& me, const CorridorQuery& query);
  [[nodiscard]] double box_stop(const World& world, const Agent& me, const Obstruction& leader) const;
  [[nodiscard]] double zebra_stop(const World& world, const Agent& me, const Obstruction& leader) const;
  [[nodiscard]] double rest_of_slow_leader(double front, const Obstruction& leader) const;
  [[nodiscard]] Vec2 path_point(double s) const noexcept;
  [[nodiscard]] double path_curvature(double s) const noexcept;
  [[nodiscard]] double steer_for(const Agent& me) const noexcept;
  [[nodiscard]] VehicleControl pursue(const Agent& me, double accel) const;
  void add_noise(VehicleControl& control, double dt);

  int agent_;
  ExpertConfig config_;
  Rng noise_;
  std::vector<double> targets_;  // route arc lengths of the sparse plan
  std::vector<ZebraSpan> zebras_;  // every zebra the route crosses, in route order
  double lateral_ = 0.0;         // the current planned shift left of the route
  double lateral_target_ = 0.0;
  std::int32_t overtaking_ = -1;
  double noise_steer_ = 0.0, noise_accel_ = 0.0;
  std::vector<PathSample> path_;       // planned path from the footprint centre
  std::vector<double> speed_cap_;      // per path sample
  std::vector<PathSample> long_path_;  // for overtaking checks
};

}  // namespace s2d::sim
