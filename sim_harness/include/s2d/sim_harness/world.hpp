#pragma once
// The software-in-loop world: a town, its road users, and the agents that sense it.
//
//  - Actors (actors.hpp) are background traffic and a scenario's event road users:
//    vehicles and bicycles that follow lanes (IDM car following behind the nearest body in
//    their path corridor, yielding at intersections by RightOfWayArbiter, passing bicycles
//    with lateral clearance or in the next lane), and pedestrians who walk the footways, cross
//    at zebras when approaching traffic can still stop, or, scripted, step out when a trigger
//    fires.
//  - Agents are the ego, supporter vehicles (both driven through vehicle_dynamics by a
//    VehicleControl the caller sets, e.g. from the Expert) and RSUs (static pole-mounted
//    LiDARs at the town's RSU sites). Every agent has a Localiser; true poses stay available.
//  - The world steps at a fixed dt (0.05 s); every `steps_per_frame`-th step (0.1 s, the
//    runtime's cycle) ends a frame, and a frame is sensed (one LiDAR sweep per selected agent,
//    its own body excluded, its own noise stream per frame) as SensingConfig says.
//  - After every step: contacts of agent vehicles with objects and static obstacles (footprint
//    overlap, with the CollisionKind the route monitor needs), and whether each is outside the
//    drivable lanes (EgoSample::outside_route_lanes).
//
// Determinism: all randomness comes from Rng(seed) through named streams ("traffic/...",
// "walker/...", "lidar/<agent>/<frame>", "localisation/<agent>"); actors are updated from the
// state at the start of a step (so the order of updates does not matter) and in index order.

#include <cstdint>
#include <memory>
#include <span>
#include <string_view>
#include <vector>

#include "s2d/platform/status.hpp"
#include "s2d/runtime/point_cloud.hpp"
#include "s2d/sim_harness/actors.hpp"
#include "s2d/sim_harness/lidar.hpp"
#include "s2d/sim_harness/localisation.hpp"
#include "s2d/sim_harness/metrics.hpp"
#include "s2d/sim_harness/path_corridor.hpp"
#include "s2d/sim_harness/right_of_way.hpp"
#include "s2d/sim_harness/town.hpp"
#include "s2d/sim_harness/vehicle_dynamics.hpp"

namespace s2d::sim {

// LiDAR labels and hit ids of static obstacles: kStaticIdBase + index into World::obstacles().
inline constexpr std::int32_t kStaticIdBase = 1'000'000;

enum class AgentRole : std::uint8_t { kEgo, kSupporterVehicle, kRsu };
[[nodiscard]] std::string_view to_string(AgentRole role) noexcept;

// An agent's route and where it is along it (the footprint centre's projection, searched
// forward from the last progress as the route monitor does).
struct RouteTrack {
  Route route;
  std::vector<double> lane_start;  // route arc length where each of route.lanes starts
  std::vector<double> cumulative;  // route arc length at each polyline point
  double progress = 0.0;
  std::size_t segment = 0;
  double lateral = 0.0;            // + left of the route
  std::size_t lane_index = 0;      // into route.lanes

  [[nodiscard]] double lane_station() const noexcept { return progress - lane_start[lane_index]; }
  [[nodiscard]] double remaining() const noexcept { return route.length - progress; }
  [[nodiscard]] Vec2 point_at(double s) const noexcept;
  [[nodiscard]] double heading_at(double s) const noexcept;
};

[[nodiscard]] RouteTrack make_route_track(const RoadNetwork& net, Route route);
// Moves the progress forward to the projection of p, searching `window` metres ahead.
void advance_route_track(RouteTrack& track, Vec2 p, double window) noexcept;

struct Agent {
  int index = -1;
  AgentRole role = AgentRole::kEgo;
  std::uint32_t track_id = 0;  // the body's id (vehicles) or the sensor's (RSUs)
  bool active = true;
  // Vehicles
  VehicleParams params;
  VehicleState state;
  VehicleControl control;
  bool has_route = false;
  RouteTrack track;
  bool outside_lanes = false;  // after the last step
  // RSUs
  int rsu_site = -1;
  Pose2 rsu_pose;
  // Sensing
  double sensor_height = 1.8;
  Pose2 reported_pose;  // the localiser's report at the last frame

  [[nodiscard]] bool is_vehicle() const noexcept { return role != AgentRole::kRsu; }
  [[nodiscard]] Box3 body() const noexcept { return footprint(params, state); }
  [[nodiscard]] Pose2 sensor_pose() const noexcept { return is_vehicle() ? centre_pose(params, state) : rsu_pose; }
};

// A contact of an agent vehicle in the last step.
struct Contact {
  int agent = -1;
  CollisionKind kind = CollisionKind::kStatic;
  std::uint64_t other_id = 0;  // track id, or kStaticIdBase + obstacle index
};

// One agent's sweep of a frame.
struct AgentSweep {
  int agent = -1;
  Pose2 true_pose;      // of the sensor (x forward), true
  Pose2 reported_pose;  // as the agent's localiser reports it
  double sensor_height = 1.8;
  std::vector<runtime::PointXYZI> points;  // sensor frame, points.size() = stats.points
  std::vector<std::int32_t> labels;        // per point: track id, kStaticIdBase + obstacle, or kGroundId
  std::vector<std::uint32_t> object_hits;  // per object of SensedFrame::objects: its points here
  SweepStats stats;
};

// What a sensed frame holds: the time, the ground truth, and the sweeps of the agents that
// were swept. Everything a dataset needs per frame and agent (poses, boxes, points, counts).
struct SensedFrame {
  std::uint64_t frame = 0;  // 0.1 s frames since the start
  double time_s = 0.0;
  std::vector<ObjectState> objects;  // World::objects(), then the parked vehicles (ObjectState::parked)
  std::vector<AgentSweep> sweeps;    // only the agents swept this frame

  [[nodiscard]] const AgentSweep* sweep_of(int agent) const noexcept;
  // The most points that any swept agent but `agent` has on objects[object]: how well the
  // best placed of the others sees it.
  [[nodiscard]] std::uint32_t most_hits_but(int agent, std::size_t object) const noexcept;
};

struct SensingConfig {
  bool enabled = true;
  int every_n_frames = 1;             // 1: every 0.1 s frame
  double max_agent_distance_m = 100.0;  // agents farther from the ego are not swept (0: all)
  bool keep_labels = true;
};

struct TrafficParams {
  IdmParams car_idm{8.3, 1.4, 2.0, 1.5, 2.0, 4.0, 8.0};
  IdmParams bicycle_idm{5.0, 1.2, 1.5, 1.0, 1.5, 4.0, 6.0};
  double corridor_margin = 0.35;       // lateral margin of a corridor beyond half the body width
  double lateral_speed = 0.8;          // m/s, for drifting to an overtaking offset and back
  double bicycle_kerb_clearance = 0.3; // from the lane's right edge to the bicycle's side
  double overtake_clearance = 1.0;     // lateral gap kept to a bicycle being passed
  double oncoming_speed_assumed = 10.0;  // m/s, for the free stretch an overtake needs
  double advisory_decel = 1.5;         // m/s^2: slowing for a lower limit ahead
  double walker_comfort_decel = 2.5;   // m/s^2: a pedestrian steps onto a zebra only if traffic can stop with this
  double walker_give_up_s = 20.0;
  RightOfWayParams right_of_way;
  double despawn_distance_m = 0.0;     // background vehicles farther from the ego leave (0: never)
  // Road users that hold each other up in a ring (each at most creeping with the next one's
  // body close in its path, the last with the first's) for this long are a gridlock that no
  // rule of the road undoes: the newest background road user of the ring leaves the world
  // (0: never). Agents are links of a ring (report_obstruction) but never leave, so a ring
  // of agents alone stays. CARLA's traffic manager removes vehicles stuck for 90 s
  // (VehicleRemoval::BLOCKED_TIME_THRESHOLD); a ring is a sure gridlock, so it need not wait
  // as long, and must not: the ego queued behind one is "blocked" after 30 s.
  double gridlock_clear_s = 5.0;
};

struct WorldConfig {
  double dt = 0.05;
  int steps_per_frame = 2;
  LidarSpec lidar;
  double vehicle_sensor_height_m = 1.8;  // roof mount: 1.48 m body + mount
  LocalisationNoise localisation;
  SensingConfig sensing;
  TrafficParams traffic;
};

struct VehicleSpawn {
  LanePoint at;               // the footprint centre
  double speed = 0.0;
  std::vector<int> path;      // lanes to follow first, starting with at.lane; empty: chosen at random
  VehicleBody body = VehicleBody::kAny;
  double speed_factor = -1.0; // of the lane limits; < 0: drawn (0.85..1.05)
  bool event = false;
};

struct BicycleSpawn {
  LanePoint at;
  double speed = 4.5;
  std::vector<int> path;
  double desired_speed = -1.0;  // < 0: drawn (4..6 m/s)
  bool event = false;
};

struct WalkerSpawn {
  int sidewalk = -1;
  double station = 0.0;
  int direction = 1;
  double cross_probability = 0.3;
  bool event = false;
};

struct ScriptedWalkerSpawn {
  std::vector<Vec2> path;  // from where it waits, across, to where it ends
  double speed = 1.5;
  Trigger trigger;
  bool child = false;
  bool event = true;
};

// Emits vehicles at a lane point while there is room, for sustained dense traffic.
struct TrafficSource {
  LanePoint at;
  double interval_s = 3.0;
  double start_s = 0.0;
  double end_s = 1e9;
  double speed = 6.0;
};

class World {
 public:
  [[nodiscard]] static platform::Expected<World, InitError> create(std::shared_ptr<const Town> town,
                                                                   const WorldConfig& config, std::uint64_t seed);

  // ---- population --------------------------------------------------------------------------
  // Agents: the ego first (there is at most one). A vehicle agent starts with its footprint
  // centre at the route's start, aligned with the lane, at `speed`.
  int add_ego(Route route, double speed = 0.0, const VehicleParams& params = {});
  int add_supporter(Route route, double speed = 0.0, const VehicleParams& params = {});
  // A vehicle agent placed by pose (rear axle) without a route (tests, manual driving).
  int add_vehicle_agent(AgentRole role, const Pose2& rear_axle, double speed, const VehicleParams& params = {});
  int add_rsu(const RsuSite& site);

  std::uint32_t add_vehicle(const VehicleSpawn& spawn);
  std::uint32_t add_bicycle(const BicycleSpawn& spawn);
  std::uint32_t add_walker(const WalkerSpawn& spawn);
  std::uint32_t add_scripted_walker(const ScriptedWalkerSpawn& spawn);
  void add_obstacle(ObstacleKind kind, const Box3& box);  // a scenario's own occluder
  // Parks a scenario's vehicle: removes the static obstacles whose footprints overlap `clear`
  // (the town's parked cars there) and adds the box. Obstacle ids are renumbered.
  void park(ObstacleKind kind, const Box3& box, const Box3& clear);
  void add_traffic_source(const TrafficSource& source);

  void set_control(int agent, const VehicleControl& control) noexcept;
  // What the agent's driver keeps its distance to or yields to (track id, 0: nothing), so that
  // the gridlock test sees rings through agents too; agents themselves never leave.
  void report_obstruction(int agent, std::uint32_t track_id) noexcept;
  // Whether the agent's driver stands short of its next intersection for what is ahead in its
  // own way (held_up, or no room beyond the box): then it does not hold others to its turn
  // there (RightOfWayArbiter, rule 2).
  void report_held_short(int agent, bool held) noexcept;
  // Whether someone crossing on zebra `crossing` is in, or still walking towards, the part of
  // it `along` metres from its end a, `half_width` either side (a lane, a vehicle's body): a
  // vehicle standing there would stand in their way (right_of_way.hpp rule 4).
  [[nodiscard]] bool walker_yet_to_pass(int crossing, double along, double half_width) const noexcept;
  // Seconds until the first of them gets to that part at their pace: 0 for one already in it
  // (or standing still on the zebra), infinity when nobody is yet to pass.
  [[nodiscard]] double walker_arrival_s(int crossing, double along, double half_width) const noexcept;
  void set_sensing(const SensingConfig& sensing) noexcept { config_.sensing = sensing; }

  // ---- time ----------------------------------------------------------------------------------
  void step();
  // Sweeps the selected agents now, whatever the frame count (a frame's sweep on demand).
  void sense_now();
  [[nodiscard]] bool sensed_last_step() const noexcept { return sensed_last_step_; }

  // ---- state ---------------------------------------------------------------------------------
  [[nodiscard]] double time_s() const noexcept { return time_s_; }
  [[nodiscard]] std::uint64_t steps() const noexcept { return steps_; }
  [[nodiscard]] std::uint64_t frame() const noexcept { return steps_ / static_cast<std::uint64_t>(config_.steps_per_frame); }
  [[nodiscard]] const WorldConfig& config() const noexcept { return config_; }
  [[nodiscard]] const Town& town() const noexcept { return *town_; }
  [[nodiscard]] const RoadNetwork& network() const noexcept { return town_->network; }
  [[nodiscard]] std::span<const Actor> actors() const noexcept { return actors_; }
  [[nodiscard]] const Actor* find_actor(std::uint32_t track_id) const noexcept;
  [[nodiscard]] std::span<const Agent> agents() const noexcept { return agents_; }
  [[nodiscard]] const Agent& agent(int index) const noexcept { return agents_[static_cast<std::size_t>(index)]; }
  [[nodiscard]] int ego() const noexcept { return ego_; }
  [[nodiscard]] std::span<const StaticObstacle> obstacles() const noexcept { return obstacles_; }
  // Ground truth now: agent vehicles first (in agent order), then active actors (in index order).
  [[nodiscard]] const std::vector<ObjectState>& objects() const noexcept { return objects_; }
  // The same objects as corridor queries see them (pedestrians and bicycles predicted).
  [[nodiscard]] std::span<const CorridorBody> bodies() const noexcept { return bodies_; }
  [[nodiscard]] const RightOfWay& right_of_way(int agent) const noexcept;
  [[nodiscard]] const RightOfWayArbiter& arbiter() const noexcept { return arbiter_; }
  [[nodiscard]] EgoSample ego_sample(int agent) const noexcept;
  [[nodiscard]] std::span<const Contact> contacts() const noexcept { return contacts_; }
  [[nodiscard]] const SensedFrame& last_frame() const noexcept { return frame_; }
  // Whether an agent vehicle's centre is outside the drivable lanes (not on the raster, or only
  // on lanes of the opposite direction).
  [[nodiscard]] bool outside_lanes(const Box3& footprint) const noexcept;

  struct Counters {
    std::uint64_t vehicles_spawned = 0;
    std::uint64_t vehicles_despawned = 0;
    std::uint64_t sweeps = 0;
    std::uint64_t overtakes_started = 0;
    std::uint64_t zebra_crossings = 0;
    std::uint64_t gridlocks_cleared = 0;  // rings of background road users broken (gridlock_clear_s)
  };
  [[nodiscard]] const Counters& counters() const noexcept { return counters_; }

  World(World&&) noexcept;
  World& operator=(World&&) noexcept;
  ~World();

 private:
  struct Mover;      // per lane follower or routed agent: intersection bookkeeping
  struct Footways;   // the sidewalk graph

  World(std::shared_ptr<const Town> town, const WorldConfig& config, std::uint64_t seed);

  int add_agent(AgentRole role, const Pose2& rear_axle, double speed, const VehicleParams& params);
  std::uint32_t next_track_id() noexcept { return next_track_id_++; }
  Actor& new_actor(ActorClass cls, Behaviour behaviour, const BodySize& size, bool event);

  void rebuild_objects();
  void decide_right_of_way();
  void update_lane_follower(std::size_t index, double dt);
  void update_walker(std::size_t index, double dt);
  void update_scripted(std::size_t index, double dt);
  void update_agents(double dt);
  void run_sources();
  void despawn_far();
  void clear_gridlocks();
  void detect_contacts();
  void sense();

  // lane followers
  void extend_path(Actor& a, double min_length);
  void place_on_lane(Actor& a) const;
  [[nodiscard]] double advisory_speed(const Actor& a) const;
  [[nodiscard]] double box_blocked_stop(const Actor& a, const Obstruction& leader) const;
  void consider_overtaking(Actor& a, const Obstruction& leader, const CorridorQuery& q);
  [[nodiscard]] bool room_to_follow_at_home(const Actor& a, const CorridorQuery& q);
  // walkers
  [[nodiscard]] bool zebra_clear(int crossing) const;
  // The zebra before a connector, and where its approach lane meets it (along the zebra).
  struct ZebraBeforeConnector {
    int crossing = -1;
    double lane_along = 0.0;
    double lane_half_width = 0.0;
  };
  struct ZebraWalker {
    int crossing = -1;
    double along = 0.0;        // its position along the zebra, from Crossing::a
    double speed_along = 0.0;  // towards b when positive
  };
  [[nodiscard]] static std::vector<ZebraBeforeConnector> zebras_before_connectors(const RoadNetwork& net);
  void collect_zebra_walkers();  // zebra_walkers_: the pedestrians crossing on zebras now
  [[nodiscard]] bool walker_yet_to_pass(const ZebraBeforeConnector& zebra) const noexcept {
    return zebra.crossing >= 0 && walker_yet_to_pass(zebra.crossing, zebra.lane_along, zebra.lane_half_width);
  }
  void place_walker(Actor& a) const;
  void walker_to_sidewalk(Actor& a, Vec2 p);

  std::shared_ptr<const Town> town_;
  WorldConfig config_;
  std::uint64_t seed_;
  Rng root_;
  RightOfWayArbiter arbiter_;
  std::unique_ptr<Footways> footways_;

  std::vector<Actor> actors_;
  std::vector<Rng> actor_rng_;  // per actor, for its own choices
  std::vector<Mover> movers_;   // per actor (lane followers use theirs)
  std::vector<Agent> agents_;
  std::vector<Mover> agent_movers_;
  std::vector<Localiser> localisers_;
  std::vector<StaticObstacle> obstacles_;
  std::vector<TrafficSource> sources_;
  std::vector<double> source_next_;
  int ego_ = -1;
  std::uint32_t next_track_id_ = 1;

  double time_s_ = 0.0;
  std::uint64_t steps_ = 0;
  bool sensed_last_step_ = false;

  std::vector<ObjectState> objects_;
  std::vector<CorridorBody> bodies_;
  std::vector<ZebraBeforeConnector> zebra_before_connector_;  // by lane id
  std::vector<ZebraWalker> zebra_walkers_;
  std::vector<Participant> participants_;
  std::vector<RightOfWay> decisions_;
  std::vector<int> participant_of_actor_;  // index into participants_, or -1
  std::vector<int> participant_of_agent_;
  std::vector<Contact> contacts_;
  std::vector<PathSample> path_scratch_;
  std::vector<PathSample> long_path_scratch_;
  std::vector<HeldLink> held_scratch_;
  std::vector<std::uint32_t> agent_obstruction_;  // by agent, from report_obstruction()

  std::unique_ptr<Lidar> lidar_;
  std::vector<LidarTarget> targets_;
  std::vector<std::uint32_t> hits_scratch_;
  SensedFrame frame_;
  Counters counters_;
};

}  // namespace s2d::sim
