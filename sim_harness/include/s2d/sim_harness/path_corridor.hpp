#pragma once
// What is in the way: the queries that background traffic and the expert share, so both
// keep their distance by the same rule. A road user's path ahead is a list of samples of
// the line its footprint centre will follow; its corridor is that line widened by half its
// own width plus a margin. Any body whose footprint reaches into the corridor ahead is a
// leader (IDM follows it); pedestrians and bicycles are also predicted a few seconds ahead
// at constant velocity, and a body that will be in the corridor by the time we get there is
// treated as standing where it will enter.

#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "s2d/sim_harness/actors.hpp"
#include "s2d/sim_harness/geometry.hpp"
#include "s2d/sim_harness/road_network.hpp"
#include "s2d/sim_harness/traffic_models.hpp"

namespace s2d::sim {

struct PathSample {
  Vec2 p;
  Vec2 tangent{1.0, 0.0};  // unit, the direction of travel
  double s = 0.0;          // along the path from the road user's footprint centre

  [[nodiscard]] double heading() const noexcept { return std::atan2(tangent.y, tangent.x); }
};

// A body as a corridor query sees it.
struct CorridorBody {
  std::uint32_t id = 0;
  ActorClass cls = ActorClass::kVehicle;
  Box3 box;
  Vec2 velocity;
  bool predict = false;  // extrapolate at constant velocity (pedestrians, bicycles)
};

struct CorridorQuery {
  std::uint32_t self_id = 0;       // skipped
  double half_width = 1.3;         // of the corridor: own half width + a lateral margin
  double front_offset = 2.4;       // path s = 0 to the own front bumper
  double speed = 0.0;              // own speed now, for the timing of predicted conflicts
  double own_length = 4.8;
  double horizon_s = 4.0;          // how far ahead predicted bodies are followed
  double step_s = 0.25;
  double pass_margin_s = 1.0;      // passing a predicted crossing point this much earlier is safe
};

struct Obstruction {
  bool found = false;
  double gap = std::numeric_limits<double>::infinity();  // own front bumper to its near face, along the path
  double speed_along = 0.0;  // its speed along the path (0 for a predicted entry point)
  std::uint32_t id = 0;
  ActorClass cls = ActorClass::kVehicle;
  bool predicted = false;    // it is not in the corridor yet, but will be
  double lateral = 0.0;      // of its centre from the path (at its current position)
  double half_across = 0.0;  // its half extent across the path
};

// Where a body is relative to a path: the nearest sample's frame.
struct PathPosition {
  double s = 0.0;        // along the path, of the body's centre
  double lateral = 0.0;  // + left
  double half_along = 0.0;
  double half_across = 0.0;
  bool on_path = false;  // projects inside the sampled stretch (not beyond its ends)
};

[[nodiscard]] PathPosition locate_on_path(std::span<const PathSample> path, const Box3& box) noexcept;

// The nearest body that is, or by prediction will be, in the corridor ahead.
[[nodiscard]] Obstruction find_obstruction(std::span<const PathSample> path, std::span<const CorridorBody> bodies,
                                           const CorridorQuery& query) noexcept;

// True when no body other than `ignore` (and `self`) reaches into the band
// [lateral_lo, lateral_hi] x [s_from, s_to] of the path: room to pass.
[[nodiscard]] bool band_clear(std::span<const PathSample> path, std::span<const CorridorBody> bodies, double lateral_lo,
                              double lateral_hi, double s_from, double s_to, std::uint32_t self_id,
                              std::uint32_t ignore_id) noexcept;

// True when a road user `to_home` metres right (-) or left (+) of `path`, `half_width` wide
// and `length` long (its centre at s = 0), can move back there: nobody but the bicycle it
// passes (`passed_id`: ahead of it when a pass is given up, which it falls in behind) in that
// band, from 3 m behind its rear to 3 m ahead of its front. A pass that ends or gives up
// swings back only then; until then it stays where it is.
[[nodiscard]] bool home_lane_free(std::span<const PathSample> path, std::span<const CorridorBody> bodies,
                                  double to_home, double half_width, double length, std::uint32_t self_id,
                                  std::uint32_t passed_id) noexcept;

// True when `ahead`, the road user a vehicle at `speed` would follow once back in its home lane
// (found on that lane's path), leaves it room to move back: its IDM (`idm`) would brake no
// harder for it than in comfort. The road user it passes (`passed_id`) and predicted entries
// do not count. The band beside it alone let a car that had passed a bicycle swing back at
// 12 m/s 20 m behind the ego standing at a zebra in that lane, too late to stop (route_19 of
// the seed-6 suite).
[[nodiscard]] bool room_to_follow(const Obstruction& ahead, IdmParams idm, double speed, std::uint32_t passed_id) noexcept;

// A road user at `speed` held up by `ahead`: at most creeping (kHeldSpeed) with a body, not a
// predicted crossing, within kHeldGap in its way. The gridlock test follows these holds, and
// one held short of its intersection does not hold others to its turn there (right_of_way.hpp).
inline constexpr double kHeldSpeed = 1.0;  // m/s
inline constexpr double kHeldGap = 4.0;    // m
[[nodiscard]] bool held_up(const Obstruction& ahead, double speed) noexcept;

// Seconds until a vehicle at `speed` has its front `distance` further on: time_to_cover at
// its IDM's a_max and desired speed, and no sooner than `ahead`, the road user it follows
// going on at its speed, leaves it there at the IDM's gap at that speed (s0 + v T). Infinite
// when that one stands within reach. Pedestrians and predicted entries ahead are left to
// the corridor's own rules. Speeding up alone, the ego following a van slowly into a turn
// beyond a zebra counted itself clear of it 1 s before a walker got there, was not, and stood
// on it when the walker came into its way (high_speed_road 71, with two cars ahead of the van).
[[nodiscard]] double time_to_clear(const Obstruction& ahead, const IdmParams& idm, double speed, double distance) noexcept;

// Passing a bicycle: where to ride and which stretch must be free. On a road with a
// same-direction lane to the left the pass is a move into that lane (watching traffic that
// comes up behind in it); on a single lane it is a shift left that keeps `clearance` to the
// bicycle, over the centre line if need be (the centre of the vehicle stays in its own lane),
// with the oncoming lane free for as long as the pass takes at `oncoming_speed`.
struct OvertakeRequest {
  double own_half_width = 0.93;
  double own_length = 4.93;
  double free_speed = 8.3;       // what the vehicle would drive without the bicycle
  double lane_width = 3.5;
  bool has_left_neighbour = false;
  double lane_remaining = 0.0;   // front bumper to the end of the current road lane
  double clearance = 1.0;
  double oncoming_speed = 10.0;
};

struct OvertakePlan {
  bool feasible = false;
  double offset = 0.0;           // lateral position to pass at, + left of the lane centre
  double band_lo = 0.0, band_hi = 0.0;  // the lateral band that must be free
  double s_from = 0.0, s_to = 0.0;      // along the path
};

// The geometry of a pass of `bicycle` (an obstruction found on a path at lateral 0): not
// feasible when the bicycle is not slower by 1.5 m/s or the pass cannot end before the lane
// does. The caller then checks band_clear() over [s_from, s_to] on a path that long.
[[nodiscard]] OvertakePlan plan_overtake(const Obstruction& bicycle, const OvertakeRequest& request) noexcept;

// Samples of a lane path: from `station` on lanes[0] forward for `length` metres, every
// `spacing` metres, shifted `lateral` metres left of the centre lines. Stops early where the
// lane path ends. `out` is cleared first (its capacity is reused).
void sample_lane_path(const RoadNetwork& net, std::span<const int> lanes, double station, double lateral, double length,
                      double spacing, std::vector<PathSample>& out);

}  // namespace s2d::sim
