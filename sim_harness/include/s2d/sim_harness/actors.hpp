#pragma once
// The road users of the simulated world: vehicles, bicycles and pedestrians as oriented
// boxes of class-typical size, each with a track id and a velocity, and the state of what
// moves it (a lane follower, a sidewalk walker, or a scripted walker that a scenario starts
// by a trigger). The ego and supporter vehicles are not actors: they are agents of the
// world, driven through vehicle_dynamics (world.hpp); both appear in ObjectState lists.

#include <cstdint>
#include <string_view>
#include <vector>

#include "s2d/sim_harness/geometry.hpp"
#include "s2d/sim_harness/lidar.hpp"
#include "s2d/sim_harness/metrics.hpp"
#include "s2d/sim_harness/random.hpp"
#include "s2d/sim_harness/traffic_models.hpp"

namespace s2d::sim {

// The detection classes of the runtime (C = 3: vehicle, bicycle, pedestrian).
enum class ActorClass : std::uint8_t { kVehicle, kBicycle, kPedestrian };
inline constexpr std::size_t kActorClassCount = 3;

[[nodiscard]] std::string_view to_string(ActorClass c) noexcept;
[[nodiscard]] Material material_of(ActorClass c) noexcept;
// What the route monitor calls a contact with it (bicycles are vehicles, as in CARLA).
[[nodiscard]] CollisionKind collision_kind_of(ActorClass c) noexcept;

struct BodySize {
  double length = 4.5;
  double width = 1.8;
  double height = 1.5;
  friend constexpr bool operator==(const BodySize&, const BodySize&) noexcept = default;
};

// What kind of vehicle body to draw; vans and small trucks are the moving occluders.
enum class VehicleBody : std::uint8_t { kAny, kCar, kVan };

// Class-typical sizes with the spread of real fleets and people (sources in actors.cpp).
[[nodiscard]] BodySize sample_size(ActorClass c, Rng& rng, VehicleBody body = VehicleBody::kAny) noexcept;

enum class Behaviour : std::uint8_t {
  kLaneFollower,    // vehicles and bicycles: lanes, IDM, yielding, overtaking
  kWalker,          // pedestrians on sidewalks, crossing at zebras
  kScriptedWalker,  // a scenario's pedestrian: waits for its trigger, then walks a fixed line
};

// A lane follower: the lanes ahead (the current one first), where on the current lane its
// footprint centre is, and how far it is shifted left of the centre line.
struct LaneFollowerState {
  std::vector<int> path;        // lane ids; path[0] is the current lane, extended as it drives
  double station = 0.0;         // of the footprint centre on path[0]
  double lateral = 0.0;         // + left of the lane centre line (bicycles ride right: < 0)
  double lateral_target = 0.0;  // where `lateral` moves to (overtaking or riding position)
  double lateral_rate = 0.0;    // of the last step, m/s (the body turns with it)
  double home_lateral = 0.0;    // the riding position when not overtaking
  double desired_speed = 8.0;   // the driver's free speed on a lane whose limit is limit_reference
  double speed_factor = 1.0;    // of the lane speed limits
  IdmParams idm;
  std::int32_t overtaking = -1; // track id of the body being passed, or -1
  bool route_locked = false;    // path given by a scenario: not extended at random while it lasts
};

// A pedestrian on the footway network: the sidewalk piece it is on, where and which way.
struct WalkerState {
  enum class Mode : std::uint8_t { kSidewalk, kWaitingToCross, kCrossing, kStanding };
  Mode mode = Mode::kSidewalk;
  int sidewalk = -1;
  double station = 0.0;
  int direction = 1;          // +1 along the piece's points, -1 against
  double offset = 0.0;        // across the footway, + left of the piece's direction
  double speed = 1.4;         // walking speed when moving
  int crossing = -1;          // the zebra it waits at or walks over
  Vec2 cross_from, cross_to;  // the line it walks while crossing
  double cross_progress = 0.0;
  double cross_probability = 0.3;  // of taking a zebra it passes
  double waited_s = 0.0;
  double last_crossing_station = -1e9;  // so it does not re-take the zebra it just left
};

// What sets a scripted pedestrian off: an agent (the ego) coming within `distance` +
// `lead_s` x its current speed of `point` (so, with lead_s > 0, about lead_s seconds before
// it gets there at the pace it goes), or the clock reaching `at_time_s` (when >= 0),
// whichever comes first.
struct Trigger {
  int agent = 0;
  Vec2 point;
  double distance = 25.0;
  double delay_s = 0.0;     // after the condition holds
  double at_time_s = -1.0;
  double lead_s = 0.0;
};

// A scenario's pedestrian: stands at path.front() until triggered, walks the polyline at
// `speed` (ignoring traffic: this is the event), then joins the footway as a walker.
struct ScriptedWalkState {
  std::vector<Vec2> path;
  double speed = 1.5;
  Trigger trigger;
  bool triggered = false;
  double triggered_at_s = -1.0;
  double progress = 0.0;
  bool done = false;
};

struct Actor {
  std::uint32_t track_id = 0;
  ActorClass cls = ActorClass::kVehicle;
  Behaviour behaviour = Behaviour::kLaneFollower;
  BodySize size;
  Box3 box;          // footprint centre (z_base 0), heading, size
  Vec2 velocity;     // world frame
  double speed = 0.0;
  bool active = true;  // false once despawned (kept so indices and ids stay stable)
  bool event = false;  // placed by a scenario as the event (for reports and renders)
  std::uint64_t spawn_index = 0;
  LaneFollowerState lane;
  WalkerState walk;
  ScriptedWalkState script;
};

// One object of the ground truth: every actor and every agent vehicle, the record a dataset
// stores for a frame.
struct ObjectState {
  std::uint32_t track_id = 0;
  ActorClass cls = ActorClass::kVehicle;
  Box3 box;
  Vec2 velocity;
  bool agent = false;   // the ego or a supporter vehicle
  bool event = false;   // a scenario's event actor
  int actor = -1;       // index into World::actors(), or -1 for an agent
  int agent_index = -1; // index into World::agents(), or -1 for an actor
  // A parked car or truck: a static obstacle to the world, but a vehicle to perception,
  // which cannot tell it from one waiting at a kerb (datasets label parked cars, as KITTI and
  // OPV2V do). track_id is kStaticIdBase + its obstacle index, velocity zero.
  bool parked = false;
};

}  // namespace s2d::sim
