#pragma once
// Closed-loop driving metrics: CARLA Leaderboard 1.0, as V2Xverse runs it (the paper's
// driving table comes from V2Xverse's evaluator). Sources, cited as [LB] and [SR]:
//   [LB] carla-simulator/leaderboard 1.0: leaderboard/utils/statistics_manager.py
//        (penalties, scores, global record) and leaderboard/scenarios/route_scenario.py
//        (criteria set-up, route timeout);
//   [SR] carla-simulator/scenario_runner 0.9.10 (used by leaderboard 1.0):
//        srunner/scenariomanager/scenarioatomics/atomic_criteria.py (CollisionTest,
//        RouteCompletionTest, InRouteTest, OutsideRouteLanesTest, ActorSpeedAboveThresholdTest);
//   [V2X] CollaborativePerception/V2Xverse: simulation/leaderboard/leaderboard/scenarios/
//        route_scenario.py, which changes only the blocked test and the timeout delay.
//
// Traffic lights and stop signs: the rules penalise running them (0.70 and 0.80), but this
// world has none yet, so those infractions cannot happen and are reported as not modelled
// (see kTrafficControlNote), never as zero.
//
// Use: one RouteMonitor per route. Each simulation step the world calls tick() with the
// ego's true state, then report_collision() for every contact it detected in that step.

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "s2d/sim_harness/geometry.hpp"

namespace s2d::sim {

inline constexpr std::string_view kTrafficControlNote =
    "red_light and stop_sign infractions are not modelled: this world has no traffic lights or stop "
    "signs yet (their leaderboard penalties 0.70 and 0.80 can never apply)";

// What the ego hit. Bicycles are vehicles here, as in CARLA, where a bicycle is a
// `vehicle.*` blueprint and CollisionTest classifies it by that type id [SR].
enum class CollisionKind : std::uint8_t { kPedestrian, kVehicle, kStatic };

enum class RouteEnd : std::uint8_t {
  kRunning,         // no ending condition yet
  kCompleted,       // > 99 % and within 10 m of the end point [SR RouteCompletionTest]
  kRouteDeviation,  // [SR InRouteTest]
  kAgentBlocked,    // [SR ActorSpeedAboveThresholdTest]
  kTimeout,         // [LB route_scenario _estimate_route_timeout]
  kStopped,         // the harness ended the run (finish()) before any rule did
};

[[nodiscard]] std::string_view to_string(RouteEnd end) noexcept;
[[nodiscard]] std::string_view to_string(CollisionKind kind) noexcept;

struct RouteRules {
  // Penalty factors per event [LB PENALTY_*].
  double penalty_pedestrian = 0.50;
  double penalty_vehicle = 0.60;
  double penalty_static = 0.65;

  // Completion: the route is completed above this share when the ego is within
  // arrival_distance_m of its end point [SR RouteCompletionTest: 99 %, DISTANCE_THRESHOLD 10 m].
  double completion_share = 0.99;
  double arrival_distance_m = 10.0;
  // How far ahead of its current progress the ego is searched on the route each tick: this
  // many metres, or twice the distance the ego moved since the previous tick if that is more
  // (so a slow tick rate cannot leave the ego behind). The leaderboard looks 2 waypoints
  // (1 m apart) ahead per 20 Hz tick; a distance keeps the rule independent of how densely a
  // route is sampled, and stops progress jumping to a later, nearby part of a route that
  // passes close to itself.
  double progress_window_m = 10.0;

  // Route deviation [SR InRouteTest, set up with offroad_max = 30 in LB]: farther than
  // deviation_max_m from the route ends it; so does travelling more than deviation_max_share
  // of the route's length while farther than deviation_safe_m (offroad_min, by default
  // offroad_max / 2) from it.
  double deviation_max_m = 30.0;
  double deviation_safe_m = 15.0;
  double deviation_max_share = 0.30;

  // Agent blocked: speed below blocked_speed_m_s for longer than blocked_time_s
  // [LB: ActorSpeedAboveThresholdTest(speed_threshold=0.1, below_threshold_max_time=180)].
  double blocked_speed_m_s = 0.1;
  double blocked_time_s = 180.0;

  // Route timeout: floor(timeout_s_per_m * length + timeout_delay_s) seconds of simulation
  // time [LB: SECONDS_GIVEN_PER_METERS = 0.8, INITIAL_SECONDS_DELAY = 5.0; int() truncates].
  double timeout_s_per_m = 0.8;
  double timeout_delay_s = 5.0;

  // Repeated contact counts once [SR CollisionTest]: a contact with the object of the last
  // counted collision is ignored for collision_same_object_s after it (MAX_ID_TIME = 5 s); a
  // contact within collision_min_area_m of where a counted collision happened is ignored
  // (MIN_AREA_OF_COLLISION = 3 m), until the ego has moved more than collision_forget_area_m
  // away from it (MAX_AREA_OF_COLLISION = 5 m).
  double collision_same_object_s = 5.0;
  double collision_min_area_m = 3.0;
  double collision_forget_area_m = 5.0;

  // Leaderboard 1.0 as published (the defaults above).
  [[nodiscard]] static RouteRules leaderboard() noexcept { return {}; }
  // V2Xverse's evaluator, behind the paper's driving table [V2X]: blocked below 0.5 m/s for
  // 30 s, timeout delay 8 s; everything else as the leaderboard.
  [[nodiscard]] static RouteRules v2xverse() noexcept;
};

// The ego's true state at one tick: time and the footprint of its body. The footprint's
// centre is the location every rule measures, as the leaderboard measures the actor's
// location (its bounding-box centre) [SR].
struct EgoSample {
  double time_s = 0.0;
  Box3 footprint;
  double speed_m_s = 0.0;
  // The world's verdict for this tick under the leaderboard's OutsideRouteLanesTest [SR]:
  // true when the ego's centre is farther than half a lane width + 1.3 m from the nearest
  // driving (or parking) lane centre, or is in a lane of the opposite direction.
  bool outside_route_lanes = false;
};

struct InfractionCounts {
  std::uint32_t collisions_pedestrian = 0;
  std::uint32_t collisions_vehicle = 0;
  std::uint32_t collisions_layout = 0;  // static objects: buildings, walls, parked cars, poles
  std::uint32_t off_road = 0;           // 0 or 1 per route, as [SR OutsideRouteLanesTest]
  std::uint32_t route_deviation = 0;
  std::uint32_t route_timeout = 0;
  std::uint32_t agent_blocked = 0;

  [[nodiscard]] std::uint32_t collisions() const noexcept {
    return collisions_pedestrian + collisions_vehicle + collisions_layout;
  }
  InfractionCounts& operator+=(const InfractionCounts& o) noexcept;
  friend constexpr bool operator==(const InfractionCounts&, const InfractionCounts&) noexcept = default;
};

struct RouteResult {
  // The leaderboard's three scores [LB]: route_completion is score_route (0..100, the share
  // of the route's length travelled), infraction_penalty is score_penalty (0..1, product of
  // the event factors and the off-road factor), driving_score is score_composed (0..100).
  double route_completion = 0.0;
  double infraction_penalty = 1.0;
  double driving_score = 0.0;
  // The off-road rule as the leaderboard's web page words it ("that percentage of the route
  // will not be considered towards the computation of the route completion score"):
  // completion with the off-route distance taken out. The code [LB] instead keeps
  // route_completion and multiplies the penalty by (1 - off / completed); both give the same
  // driving score. Reported for readers of either.
  double route_completion_in_lanes = 0.0;

  RouteEnd end = RouteEnd::kRunning;
  InfractionCounts infractions;

  double route_length_m = 0.0;
  double completed_m = 0.0;        // along the route (progress)
  double off_route_lanes_m = 0.0;  // of completed_m, travelled outside the route's lanes
  double odometer_m = 0.0;         // path length of the footprint centre
  double duration_s = 0.0;         // from the first tick to the last
  double timeout_s = 0.0;          // this route's time limit
  // Collisions (all three kinds) per kilometre of route completed, with the leaderboard's
  // floor of 0.001 km on the distance [LB compute_global_statistics].
  double collisions_per_km = 0.0;
  double mean_speed_m_s = 0.0;     // odometer / duration
  std::uint32_t rejected_samples = 0;  // ticks with non-finite values or time going back
};

class RouteMonitor {
 public:
  // The route as a polyline in the world frame. Throws std::invalid_argument for fewer than
  // two points, non-finite points, a zero-length route, or rules that make no sense
  // (set-up, not the cycle path: DESIGN section 4 allows exceptions there).
  explicit RouteMonitor(std::vector<Vec2> route, RouteRules rules = RouteRules::leaderboard());

  void tick(const EgoSample& ego) noexcept;
  // A contact detected in the step of the latest tick: uses that tick's time and location.
  // Ignored before the first tick and after the route has ended.
  void report_collision(CollisionKind kind, std::uint64_t other_id);  // may allocate a spot
  // The harness stops the run (scenario over, error): ends a running route as kStopped.
  void finish() noexcept;

  [[nodiscard]] bool ended() const noexcept { return end_ != RouteEnd::kRunning; }
  [[nodiscard]] RouteEnd end_reason() const noexcept { return end_; }
  [[nodiscard]] double progress_m() const noexcept { return progress_m_; }
  [[nodiscard]] double route_length_m() const noexcept { return cumulative_.back(); }
  [[nodiscard]] double timeout_s() const noexcept { return timeout_s_; }
  // The scores as they stand (final once ended()).
  [[nodiscard]] RouteResult result() const noexcept;

 private:
  struct Projection {
    std::size_t segment;
    double s;         // arc length of the closest point
    double distance;  // from the ego to it
  };

  [[nodiscard]] Projection project(Vec2 p, double window_m) const noexcept;
  [[nodiscard]] bool valid(const EgoSample& ego) const noexcept;
  void advance(const EgoSample& ego, const Projection& proj) noexcept;
  void check_deviation(double distance) noexcept;
  void check_completion(Vec2 location) noexcept;
  void check_blocked(const EgoSample& ego) noexcept;
  void check_timeout(double time_s) noexcept;
  void forget_far_collisions(Vec2 location) noexcept;
  void end(RouteEnd reason) noexcept;

  std::vector<Vec2> route_;
  std::vector<double> cumulative_;  // arc length at each route point
  RouteRules rules_;
  double timeout_s_ = 0.0;

  bool started_ = false;
  double start_time_s_ = 0.0;
  double time_s_ = 0.0;
  Vec2 location_;
  std::size_t segment_ = 0;
  double progress_m_ = 0.0;
  bool completed_ = false;
  double off_lanes_m_ = 0.0;
  double far_from_route_m_ = 0.0;  // progress made while beyond deviation_safe_m
  double odometer_m_ = 0.0;
  double last_fast_time_s_ = 0.0;  // last tick at or above the blocked speed

  bool has_last_collision_ = false;
  std::uint64_t last_collision_id_ = 0;
  double last_collision_time_s_ = 0.0;
  std::vector<Vec2> collision_spots_;

  RouteEnd end_ = RouteEnd::kRunning;
  InfractionCounts counts_;
  std::uint32_t rejected_ = 0;
};

// The suite: the leaderboard's averages over routes [LB compute_global_statistics]. The
// driving score is the mean of the per-route products, not the product of the means.
struct SuiteResult {
  std::size_t routes = 0;
  double driving_score = 0.0;       // 0..100
  double route_completion = 0.0;    // 0..100
  double infraction_penalty = 0.0;  // 0..1
  InfractionCounts infractions;     // totals
  double route_length_m = 0.0;
  double completed_m = 0.0;
  double odometer_m = 0.0;
  double duration_s = 0.0;
  // Pooled rates: total events over total kilometres of route completed (0.001 km floor).
  double collisions_per_km = 0.0;
  double collisions_pedestrian_per_km = 0.0;
  double collisions_vehicle_per_km = 0.0;
  double collisions_layout_per_km = 0.0;
  double off_road_per_km = 0.0;
  double mean_speed_m_s = 0.0;  // total odometer over total duration
  // What the leaderboard 1.0 code prints as its "infractions" for the suite, kept to compare
  // with published tables (the paper's driving table included): sum over routes of
  // count / max(score_route * route_length / 1000, 0.001), score_route in PERCENT [LB]. With
  // score_route in percent this is not a per-km rate (it is 100 times smaller); do not read
  // it as one.
  struct LeaderboardPrinted {
    double collisions_pedestrian = 0.0;
    double collisions_vehicle = 0.0;
    double collisions_layout = 0.0;
    double off_road = 0.0;
  } leaderboard_printed;
};

[[nodiscard]] SuiteResult aggregate(std::span<const RouteResult> routes) noexcept;

// JSON documents with the keys the CLI promises (issue 3): driving_score, route_completion
// (0..100), infraction_penalty (0..1), infraction counts by kind (red_light and stop_sign as
// null with the note above), and for the suite the per-route list under "routes".
[[nodiscard]] std::string route_json(const RouteResult& result);
[[nodiscard]] std::string suite_json(const SuiteResult& suite, std::span<const RouteResult> routes);

}  // namespace s2d::sim
