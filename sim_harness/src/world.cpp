#include "s2d/sim_harness/world.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

namespace s2d::sim {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = std::numbers::pi;
constexpr double kPathSpacing = 1.0;      // corridor samples, metres
constexpr double kFootwayJoin = 1.5;      // sidewalk pieces whose ends are this close connect
constexpr double kZebraSnap = 1.0;        // a zebra's end lies on a sidewalk within this
constexpr double kSourceClearance = 12.0; // a traffic source emits only with nobody this close
constexpr double kPathReserve = 60.0;     // lane followers keep this much path beyond their look-ahead
// A walker on a zebra has passed a lane once this far beyond its side: a car there may edge up.
constexpr double kZebraLaneMargin = 1.0;  // m

std::size_t idx(int i) noexcept { return static_cast<std::size_t>(i); }
Vec2 heading_vector(double yaw) noexcept { return {std::cos(yaw), std::sin(yaw)}; }
Vec2 left_of(Vec2 d) noexcept { return {-d.y, d.x}; }

Material obstacle_material(ObstacleKind kind) noexcept {
  switch (kind) {
    case ObstacleKind::kBuilding: return Material::kBuilding;
    case ObstacleKind::kWall: return Material::kWall;
    case ObstacleKind::kParkedCar:
    case ObstacleKind::kParkedTruck: return Material::kVehicle;
  }
  return Material::kBuilding;
}

double diagonal(const Box3& b) noexcept { return std::hypot(b.length, b.width); }

bool may_touch(const Box3& a, const Box3& b) noexcept {
  return norm(a.pose.position() - b.pose.position()) <= 0.5 * (diagonal(a) + diagonal(b));
}

// The connector a lane path is on or approaches next, and the distance from a front bumper at
// `front_station` on lanes[first] to that connector's start (<= 0 once on it).
struct NextConnector {
  int connector = -1;
  double to_entry = kInf;
};

NextConnector next_connector(const RoadNetwork& net, std::span<const int> lanes, std::size_t first,
                             double front_station, double horizon) {
  if (first >= lanes.size()) return {};
  const Lane& here = net.lane(lanes[first]);
  if (here.is_connector()) return {here.id, -front_station};
  double to_start = here.length() - front_station;
  for (std::size_t k = first + 1; k < lanes.size() && to_start < horizon; ++k) {
    const Lane& l = net.lane(lanes[k]);
    if (l.is_connector()) return {l.id, to_start};
    to_start += l.length();
  }
  return {};
}

}  // namespace

// By lane id: the zebra that a connector's road users cross just before it (the one of its
// intersection on its approach's road), and where along that zebra the approach lane meets
// it; crossing -1 for other lanes and for arms without a zebra.
std::vector<World::ZebraBeforeConnector> World::zebras_before_connectors(const RoadNetwork& net) {
  std::vector<ZebraBeforeConnector> out(net.lanes().size());
  for (const Lane& l : net.lanes()) {
    if (!l.is_connector() || l.predecessors.empty()) continue;
    const Lane& approach = net.lane(l.predecessors.front());
    for (const Crossing& c : net.crossings()) {
      if (c.intersection != l.intersection || c.road != approach.road) continue;
      out[idx(l.id)] = {c.id, axis_of(c).along(approach.points.back()), 0.5 * approach.width};
    }
  }
  return out;
}

std::string_view to_string(AgentRole role) noexcept {
  switch (role) {
    case AgentRole::kEgo: return "ego";
    case AgentRole::kSupporterVehicle: return "supporter_vehicle";
    case AgentRole::kRsu: return "rsu";
  }
  return "unknown";
}

// ---- routes ----------------------------------------------------------------------------------

RouteTrack make_route_track(const RoadNetwork& net, Route route) {
  RouteTrack t;
  t.route = std::move(route);
  t.cumulative = cumulative_length(t.route.polyline);
  double start = -t.route.start.station;
  for (int lane : t.route.lanes) {
    t.lane_start.push_back(start);
    start += net.lane(lane).length();
  }
  if (t.lane_start.empty()) t.lane_start.push_back(0.0);
  return t;
}

namespace {

std::size_t segment_at(const std::vector<double>& cumulative, double s) noexcept {
  if (cumulative.size() < 2) return 0;
  const auto it = std::upper_bound(cumulative.begin(), cumulative.end(), s);
  const std::size_t i = it == cumulative.begin() ? 0 : static_cast<std::size_t>(it - cumulative.begin()) - 1;
  return std::min(i, cumulative.size() - 2);
}

}  // namespace

Vec2 RouteTrack::point_at(double s) const noexcept {
  const auto& line = route.polyline;
  if (line.size() < 2) return line.empty() ? Vec2{} : line.front();
  const std::size_t i = segment_at(cumulative, s);
  const double span = cumulative[i + 1] - cumulative[i];
  const double t = span > 0.0 ? std::clamp((s - cumulative[i]) / span, 0.0, 1.0) : 0.0;
  return line[i] + t * (line[i + 1] - line[i]);
}

double RouteTrack::heading_at(double s) const noexcept {
  const auto& line = route.polyline;
  if (line.size() < 2) return 0.0;
  const std::size_t i = segment_at(cumulative, s);
  const Vec2 d = line[i + 1] - line[i];
  return std::atan2(d.y, d.x);
}

void advance_route_track(RouteTrack& t, Vec2 p, double window) noexcept {
  const auto& line = t.route.polyline;
  if (line.size() < 2) return;
  const double window_end = t.progress + window;
  double best_d = kInf, best_s = t.progress, best_lat = t.lateral;
  std::size_t best_seg = t.segment;
  for (std::size_t i = t.segment; i + 1 < line.size() && t.cumulative[i] <= window_end; ++i) {
    const Vec2 a = line[i], ab = line[i + 1] - line[i];
    const double len = t.cumulative[i + 1] - t.cumulative[i];
    if (len <= 0.0) continue;
    const double lo = std::clamp((t.progress - t.cumulative[i]) / len, 0.0, 1.0);
    const double hi = std::clamp((window_end - t.cumulative[i]) / len, 0.0, 1.0);
    const double u = std::clamp(dot(p - a, ab) / (len * len), lo, hi);
    const Vec2 q = a + u * ab;
    const double d = norm(p - q);
    if (d < best_d) {
      best_d = d;
      best_s = t.cumulative[i] + u * len;
      best_seg = i;
      best_lat = cross(ab, p - q) >= 0.0 ? d : -d;
    }
  }
  if (best_s >= t.progress) {
    t.progress = best_s;
    t.segment = best_seg;
  }
  t.lateral = best_lat;
  while (t.lane_index + 1 < t.lane_start.size() && t.lane_start[t.lane_index + 1] <= t.progress) ++t.lane_index;
}

const AgentSweep* SensedFrame::sweep_of(int agent) const noexcept {
  for (const AgentSweep& s : sweeps)
    if (s.agent == agent) return &s;
  return nullptr;
}

std::uint32_t SensedFrame::most_hits_but(int agent, std::size_t object) const noexcept {
  std::uint32_t best = 0;
  for (const AgentSweep& s : sweeps)
    if (s.agent != agent) best = std::max(best, s.object_hits[object]);
  return best;
}

// ---- private parts -----------------------------------------------------------------------

struct World::Mover {
  int connector = -1;     // the connector of the arrival stamp below
  double arrival_s = 0.0;
  double waiting_s = 0.0;
  std::uint32_t held_by = 0;  // what holds it up while it is at most creeping (0: nothing)
  double held_s = 0.0;        // how long that same body has held it
  bool held_short = false;    // stands short of its next connector for what is ahead in its own way

  // The clock restarts whenever another body holds it or none does (holder 0).
  void note_holder(std::uint32_t holder, double dt) {
    held_s = holder != 0 && holder == held_by ? held_s + dt : 0.0;
    held_by = holder;
  }
};

// The footways as a graph: sidewalk pieces joined where their ends meet, and the zebras
// whose ends lie on them.
struct World::Footways {
  struct Link {
    int sidewalk = -1;
    bool at_end = false;  // joined at that piece's last point
  };
  struct Stop {
    double station = 0.0;
    int crossing = -1;
    bool at_a = true;  // this sidewalk holds the zebra's end `a`
  };

  const RoadNetwork* net;
  std::vector<std::array<std::vector<Link>, 2>> links;  // per piece: [at start], [at end]
  std::vector<std::vector<Stop>> stops;                 // per piece, by station
  std::vector<std::vector<double>> stations;

  explicit Footways(const RoadNetwork& n) : net(&n) {
    const auto& walks = n.sidewalks();
    links.resize(walks.size());
    stops.resize(walks.size());
    for (const Sidewalk& w : walks) stations.push_back(cumulative_length(w.points));
    for (std::size_t i = 0; i < walks.size(); ++i)
      for (std::size_t j = 0; j < walks.size(); ++j) {
        if (i == j) continue;
        for (int ei = 0; ei < 2; ++ei)
          for (int ej = 0; ej < 2; ++ej) {
            const Vec2 pi = ei ? walks[i].points.back() : walks[i].points.front();
            const Vec2 pj = ej ? walks[j].points.back() : walks[j].points.front();
            if (norm(pi - pj) < kFootwayJoin) links[i][idx(ei)].push_back({static_cast<int>(j), ej == 1});
          }
      }
    for (const Crossing& c : n.crossings()) {
      for (const bool at_a : {true, false}) {
        int piece = -1;
        double station = 0.0;
        if (project(at_a ? c.a : c.b, kZebraSnap, piece, station)) stops[idx(piece)].push_back({station, c.id, at_a});
      }
    }
    for (auto& list : stops)
      std::sort(list.begin(), list.end(), [](const Stop& a, const Stop& b) {
        return a.station < b.station || (a.station == b.station && a.crossing < b.crossing);
      });
  }

  [[nodiscard]] double length(int piece) const noexcept { return stations[idx(piece)].back(); }

  [[nodiscard]] Pose2 pose(int piece, double station) const noexcept {
    const auto& pts = net->sidewalks()[idx(piece)].points;
    const auto& s = stations[idx(piece)];
    const std::size_t i = segment_at(s, station);
    const double span = s[i + 1] - s[i];
    const double t = span > 0.0 ? std::clamp((station - s[i]) / span, 0.0, 1.0) : 0.0;
    const Vec2 d = pts[i + 1] - pts[i];
    const Vec2 p = pts[i] + t * d;
    return {p.x, p.y, std::atan2(d.y, d.x)};
  }

  bool project(Vec2 p, double max_distance, int& piece, double& station) const noexcept {
    double best = max_distance;
    bool found = false;
    const auto& walks = net->sidewalks();
    for (std::size_t k = 0; k < walks.size(); ++k) {
      const auto& pts = walks[k].points;
      for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
        const Vec2 d = pts[i + 1] - pts[i];
        const double len2 = dot(d, d);
        const double u = len2 > 0.0 ? std::clamp(dot(p - pts[i], d) / len2, 0.0, 1.0) : 0.0;
        const double dist = norm(p - (pts[i] + u * d));
        if (dist < best) {
          best = dist;
          found = true;
          piece = static_cast<int>(k);
          station = stations[k][i] + u * (stations[k][i + 1] - stations[k][i]);
        }
      }
    }
    return found;
  }
};

// ---- construction ------------------------------------------------------------------------

World::World(std::shared_ptr<const Town> town, const WorldConfig& config, std::uint64_t seed)
    : town_(std::move(town)),
      config_(config),
      seed_(seed),
      root_(seed),
      arbiter_(town_->network, config.traffic.right_of_way),
      footways_(std::make_unique<Footways>(town_->network)),
      obstacles_(town_->obstacles),
      zebra_before_connector_(zebras_before_connectors(town_->network)) {}

World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;
World::~World() = default;

platform::Expected<World, InitError> World::create(std::shared_ptr<const Town> town, const WorldConfig& config,
                                                   std::uint64_t seed) {
  if (!town) return platform::unexpected(InitError{"world: no town"});
  if (!(config.dt > 0.0 && config.dt <= 0.2)) return platform::unexpected(InitError{"world: dt must be in (0, 0.2] s"});
  if (config.steps_per_frame < 1) return platform::unexpected(InitError{"world: steps_per_frame must be >= 1"});
  if (config.sensing.every_n_frames < 1) return platform::unexpected(InitError{"world: sensing.every_n_frames must be >= 1"});
  World w(std::move(town), config, seed);
  auto lidar = Lidar::create(config.lidar, 1024);
  if (!lidar) return platform::unexpected(lidar.error());
  w.lidar_ = std::make_unique<Lidar>(std::move(*lidar));
  return w;
}

int World::add_agent(AgentRole role, const Pose2& rear_axle, double speed, const VehicleParams& params) {
  Agent a;
  a.index = static_cast<int>(agents_.size());
  a.role = role;
  a.track_id = next_track_id();
  a.params = params;
  a.state.pose = rear_axle;
  a.state.speed_m_s = std::max(speed, 0.0);
  a.sensor_height = config_.vehicle_sensor_height_m;
  a.reported_pose = a.sensor_pose();
  localisers_.emplace_back(root_, a.track_id, config_.localisation);
  agents_.push_back(std::move(a));
  agent_movers_.push_back({});
  agent_obstruction_.push_back(0);
  if (role == AgentRole::kEgo && ego_ < 0) ego_ = agents_.back().index;
  return agents_.back().index;
}

int World::add_vehicle_agent(AgentRole role, const Pose2& rear_axle, double speed, const VehicleParams& params) {
  return add_agent(role, rear_axle, speed, params);
}

namespace {

Pose2 rear_axle_at(const RoadNetwork& net, LanePoint at, const VehicleParams& params) {
  const Pose2 centre = net.pose_at(at.lane, at.station);
  const Vec2 rear = centre.to_parent({-params.rear_axle_to_centre_m, 0.0});
  return {rear.x, rear.y, centre.yaw};
}

}  // namespace

int World::add_ego(Route route, double speed, const VehicleParams& params) {
  const int i = add_agent(AgentRole::kEgo, rear_axle_at(network(), route.start, params), speed, params);
  agents_[idx(i)].has_route = true;
  agents_[idx(i)].track = make_route_track(network(), std::move(route));
  return i;
}

int World::add_supporter(Route route, double speed, const VehicleParams& params) {
  const int i = add_agent(AgentRole::kSupporterVehicle, rear_axle_at(network(), route.start, params), speed, params);
  agents_[idx(i)].has_route = true;
  agents_[idx(i)].track = make_route_track(network(), std::move(route));
  return i;
}

int World::add_rsu(const RsuSite& site) {
  Agent a;
  a.index = static_cast<int>(agents_.size());
  a.role = AgentRole::kRsu;
  a.track_id = next_track_id();
  a.rsu_site = site.id;
  a.rsu_pose = site.pose;
  a.sensor_height = site.height;
  a.reported_pose = site.pose;
  localisers_.emplace_back(root_, a.track_id, config_.localisation);
  agents_.push_back(std::move(a));
  agent_movers_.push_back({});
  agent_obstruction_.push_back(0);
  return agents_.back().index;
}

Actor& World::new_actor(ActorClass cls, Behaviour behaviour, const BodySize& size, bool event) {
  Actor a;
  a.track_id = next_track_id();
  a.cls = cls;
  a.behaviour = behaviour;
  a.size = size;
  a.box.length = size.length;
  a.box.width = size.width;
  a.box.height = size.height;
  a.event = event;
  a.spawn_index = actors_.size();
  actor_rng_.push_back(root_.stream("actor").stream(a.track_id));
  movers_.push_back({});
  actors_.push_back(std::move(a));
  return actors_.back();
}

std::uint32_t World::add_vehicle(const VehicleSpawn& spawn) {
  Rng sizing = root_.stream("actor_size").stream(next_track_id_);
  Actor& a = new_actor(ActorClass::kVehicle, Behaviour::kLaneFollower, sample_size(ActorClass::kVehicle, sizing, spawn.body),
                       spawn.event);
  Rng& r = actor_rng_.back();
  LaneFollowerState& l = a.lane;
  l.path = spawn.path.empty() ? std::vector<int>{spawn.at.lane} : spawn.path;
  l.route_locked = !spawn.path.empty();
  l.station = spawn.at.station;
  l.speed_factor = spawn.speed_factor < 0.0 ? r.uniform(0.85, 1.05) : spawn.speed_factor;
  l.idm = config_.traffic.car_idm;
  l.idm.time_headway = r.uniform(1.1, 1.7);
  l.idm.min_gap = r.uniform(1.6, 2.6);
  a.speed = std::max(spawn.speed, 0.0);
  extend_path(a, 150.0);
  place_on_lane(a);
  ++counters_.vehicles_spawned;
  return a.track_id;
}

std::uint32_t World::add_bicycle(const BicycleSpawn& spawn) {
  Rng sizing = root_.stream("actor_size").stream(next_track_id_);
  Actor& a = new_actor(ActorClass::kBicycle, Behaviour::kLaneFollower, sample_size(ActorClass::kBicycle, sizing), spawn.event);
  Rng& r = actor_rng_.back();
  LaneFollowerState& l = a.lane;
  l.path = spawn.path.empty() ? std::vector<int>{spawn.at.lane} : spawn.path;
  l.route_locked = !spawn.path.empty();
  l.station = spawn.at.station;
  l.idm = config_.traffic.bicycle_idm;
  l.desired_speed = spawn.desired_speed < 0.0 ? r.uniform(4.0, 6.0) : spawn.desired_speed;
  const double lane_width = network().lane(spawn.at.lane).width;
  // At the right edge of the lane: kerb clearance plus half the bicycle.
  l.home_lateral = -(0.5 * lane_width - 0.5 * a.size.width - config_.traffic.bicycle_kerb_clearance);
  l.lateral = l.lateral_target = l.home_lateral;
  a.speed = std::max(spawn.speed, 0.0);
  extend_path(a, 150.0);
  place_on_lane(a);
  return a.track_id;
}

std::uint32_t World::add_walker(const WalkerSpawn& spawn) {
  Rng sizing = root_.stream("actor_size").stream(next_track_id_);
  Actor& a = new_actor(ActorClass::kPedestrian, Behaviour::kWalker, sample_size(ActorClass::kPedestrian, sizing), spawn.event);
  Rng& r = actor_rng_.back();
  WalkerState& w = a.walk;
  w.sidewalk = spawn.sidewalk;
  w.station = std::clamp(spawn.station, 0.0, footways_->length(spawn.sidewalk));
  w.direction = spawn.direction >= 0 ? 1 : -1;
  // Walking speeds of adults in town: 1.1-1.6 m/s (e.g. the 1.2 m/s design speed of crossings
  // and the 1.4 m/s median of observed pedestrians); children are carried in the same range.
  w.speed = r.uniform(1.1, 1.6);
  w.offset = r.uniform(-0.8, 0.8);
  w.cross_probability = spawn.cross_probability;
  a.speed = w.speed;
  place_walker(a);
  return a.track_id;
}

std::uint32_t World::add_scripted_walker(const ScriptedWalkerSpawn& spawn) {
  Rng sizing = root_.stream("actor_size").stream(next_track_id_);
  BodySize size = sample_size(ActorClass::kPedestrian, sizing);
  if (spawn.child) size = {0.35, 0.4, sizing.uniform(1.1, 1.3)};
  Actor& a = new_actor(ActorClass::kPedestrian, Behaviour::kScriptedWalker, size, spawn.event);
  a.script.path = spawn.path;
  a.script.speed = spawn.speed;
  a.script.trigger = spawn.trigger;
  a.walk.speed = spawn.speed;
  a.walk.offset = 0.0;
  a.walk.cross_probability = 0.0;  // once done, it walks on and does not cross again
  const Vec2 p = spawn.path.empty() ? Vec2{} : spawn.path.front();
  const Vec2 d = spawn.path.size() > 1 ? spawn.path[1] - spawn.path[0] : Vec2{1.0, 0.0};
  a.box.pose = {p.x, p.y, std::atan2(d.y, d.x)};
  return a.track_id;
}

void World::add_obstacle(ObstacleKind kind, const Box3& box) {
  obstacles_.push_back(StaticObstacle{static_cast<int>(obstacles_.size()), kind, box});
}

void World::park(ObstacleKind kind, const Box3& box, const Box3& clear) {
  std::erase_if(obstacles_, [&](const StaticObstacle& o) {
    return o.parked_vehicle() && footprints_overlap(o.box, clear);
  });
  for (std::size_t k = 0; k < obstacles_.size(); ++k) obstacles_[k].id = static_cast<int>(k);
  add_obstacle(kind, box);
}

void World::add_traffic_source(const TrafficSource& source) {
  sources_.push_back(source);
  source_next_.push_back(source.start_s);
}

void World::set_control(int agent, const VehicleControl& control) noexcept {
  if (agent < 0 || idx(agent) >= agents_.size()) return;
  agents_[idx(agent)].control = control;
}

void World::report_obstruction(int agent, std::uint32_t track_id) noexcept {
  if (agent < 0 || idx(agent) >= agents_.size()) return;
  agent_obstruction_[idx(agent)] = track_id;
}

void World::report_held_short(int agent, bool held) noexcept {
  if (agent < 0 || idx(agent) >= agent_movers_.size()) return;
  agent_movers_[idx(agent)].held_short = held;
}

const Actor* World::find_actor(std::uint32_t track_id) const noexcept {
  for (const Actor& a : actors_)
    if (a.track_id == track_id) return &a;
  return nullptr;
}

const RightOfWay& World::right_of_way(int agent) const noexcept {
  static const RightOfWay go{};
  if (agent < 0 || idx(agent) >= participant_of_agent_.size()) return go;
  const int p = participant_of_agent_[idx(agent)];
  return p < 0 ? go : decisions_[idx(p)];
}

EgoSample World::ego_sample(int agent) const noexcept {
  const Agent& a = agents_[idx(agent)];
  return {time_s_, a.body(), a.state.speed_m_s, a.outside_lanes};
}

bool World::outside_lanes(const Box3& footprint) const noexcept {
  const std::span<const int> lanes = network().raster().lanes_at(footprint.pose.position());
  for (int lane : lanes)
    if (std::abs(network().project(lane, footprint.pose).heading_error) < 0.5 * kPi) return false;
  return true;
}

// ---- the step ----------------------------------------------------------------------------

void World::step() {
  const double dt = config_.dt;
  rebuild_objects();
  decide_right_of_way();
  for (std::size_t i = 0; i < actors_.size(); ++i) {
    if (!actors_[i].active) continue;
    switch (actors_[i].behaviour) {
      case Behaviour::kLaneFollower: update_lane_follower(i, dt); break;
      case Behaviour::kWalker: update_walker(i, dt); break;
      case Behaviour::kScriptedWalker: update_scripted(i, dt); break;
    }
  }
  update_agents(dt);
  time_s_ += dt;
  ++steps_;
  run_sources();
  despawn_far();
  clear_gridlocks();
  rebuild_objects();
  detect_contacts();
  sensed_last_step_ = false;
  if (steps_ % static_cast<std::uint64_t>(config_.steps_per_frame) == 0) {
    for (std::size_t k = 0; k < agents_.size(); ++k)
      if (agents_[k].active) agents_[k].reported_pose = localisers_[k].report(agents_[k].sensor_pose());
    if (config_.sensing.enabled && frame() % static_cast<std::uint64_t>(config_.sensing.every_n_frames) == 0) sense();
  }
}

void World::rebuild_objects() {
  objects_.clear();
  bodies_.clear();
  for (const Agent& a : agents_) {
    if (!a.active || !a.is_vehicle()) continue;
    ObjectState o;
    o.track_id = a.track_id;
    o.cls = ActorClass::kVehicle;
    o.box = a.body();
    o.velocity = a.state.speed_m_s * heading_vector(a.state.pose.yaw);
    o.agent = true;
    o.agent_index = a.index;
    objects_.push_back(o);
  }
  for (std::size_t i = 0; i < actors_.size(); ++i) {
    const Actor& a = actors_[i];
    if (!a.active) continue;
    ObjectState o;
    o.track_id = a.track_id;
    o.cls = a.cls;
    o.box = a.box;
    o.velocity = a.velocity;
    o.event = a.event;
    o.actor = static_cast<int>(i);
    objects_.push_back(o);
  }
  for (const ObjectState& o : objects_) {
    bodies_.push_back({o.track_id, o.cls, o.box, o.velocity, o.cls != ActorClass::kVehicle});
  }
}

void World::decide_right_of_way() {
  const RoadNetwork& net = network();
  const double horizon = config_.traffic.right_of_way.approach_distance;
  participants_.clear();
  participant_of_actor_.assign(actors_.size(), -1);
  participant_of_agent_.assign(agents_.size(), -1);
  collect_zebra_walkers();
  const auto enlist = [&](Mover& m, std::uint32_t id, NextConnector nc, double speed, double length) {
    if (nc.connector < 0 || nc.to_entry > horizon) return -1;
    if (m.connector != nc.connector) {
      m.connector = nc.connector;
      m.arrival_s = time_s_ + std::max(nc.to_entry, 0.0) / std::max(speed, 3.0);
      m.waiting_s = 0.0;
    }
    participants_.push_back({id, nc.connector, nc.to_entry, speed, length, m.arrival_s, m.waiting_s,
                             walker_yet_to_pass(zebra_before_connector_[idx(nc.connector)]), m.held_short});
    return static_cast<int>(participants_.size()) - 1;
  };
  for (std::size_t i = 0; i < actors_.size(); ++i) {
    const Actor& a = actors_[i];
    if (!a.active || a.behaviour != Behaviour::kLaneFollower) continue;
    const NextConnector nc = next_connector(net, a.lane.path, 0, a.lane.station + 0.5 * a.size.length, horizon);
    participant_of_actor_[i] = enlist(movers_[i], a.track_id, nc, a.speed, a.size.length);
  }
  for (std::size_t k = 0; k < agents_.size(); ++k) {
    const Agent& a = agents_[k];
    if (!a.active || !a.has_route) continue;
    const double front = a.track.lane_station() + 0.5 * a.params.length_m;
    const NextConnector nc = next_connector(net, a.track.route.lanes, a.track.lane_index, front, horizon);
    participant_of_agent_[k] = enlist(agent_movers_[k], a.track_id, nc, a.state.speed_m_s, a.params.length_m);
  }
  decisions_.resize(participants_.size());
  arbiter_.decide(participants_, decisions_);
  // Waiting time: held (yielding and nearly stopped) at the same connector.
  const auto count_wait = [&](Mover& m, int p, double speed) {
    if (p < 0) return;
    // Held: yielding and nearly stopped. The count survives a moment of "go" at walking pace
    // (the patience rule of RightOfWayArbiter needs it to), and ends once it is on its way.
    if (decisions_[idx(p)].yield && speed < 0.5) {
      m.waiting_s += config_.dt;
    } else if (speed > 2.0) {
      m.waiting_s = 0.0;
    }
  };
  for (std::size_t i = 0; i < actors_.size(); ++i) count_wait(movers_[i], participant_of_actor_[i], actors_[i].speed);
  for (std::size_t k = 0; k < agents_.size(); ++k) count_wait(agent_movers_[k], participant_of_agent_[k], agents_[k].state.speed_m_s);
}

// ---- lane followers ----------------------------------------------------------------------

void World::extend_path(Actor& a, double min_length) {
  const RoadNetwork& net = network();
  auto& path = a.lane.path;
  double ahead = net.lane(path.front()).length() - a.lane.station;
  for (std::size_t k = 1; k < path.size(); ++k) ahead += net.lane(path[k]).length();
  Rng& r = actor_rng_[a.spawn_index];
  while (ahead < min_length) {
    const auto& next = net.lane(path.back()).successors;
    if (next.empty()) break;
    const int pick = next[idx(r.integer(0, static_cast<int>(next.size()) - 1))];
    path.push_back(pick);
    ahead += net.lane(pick).length();
  }
}

void World::place_on_lane(Actor& a) const {
  const Pose2 lane_pose = network().pose_at(a.lane.path.front(), a.lane.station);
  const Vec2 c = lane_pose.to_parent({0.0, a.lane.lateral});
  const double drift = std::atan2(a.lane.lateral_rate, std::max(a.speed, 1.0));
  a.box.pose = {c.x, c.y, wrap_angle(lane_pose.yaw + drift)};
  a.velocity = a.speed * heading_vector(lane_pose.yaw) + a.lane.lateral_rate * left_of(heading_vector(lane_pose.yaw));
}

double World::advisory_speed(const Actor& a) const {
  const RoadNetwork& net = network();
  const auto& path = a.lane.path;
  const double factor = a.cls == ActorClass::kBicycle ? 1.0 : a.lane.speed_factor;
  const auto limit = [&](int lane) {
    const double l = net.lane(lane).speed_limit * factor;
    return a.cls == ActorClass::kBicycle ? std::min(l, a.lane.desired_speed) : l;
  };
  double v = limit(path.front());
  double dist = net.lane(path.front()).length() - a.lane.station - 0.5 * a.size.length;
  // A lower limit ahead is met at it: v^2 = v_limit^2 + 2 b d.
  for (std::size_t k = 1; k < path.size() && dist < 60.0; ++k) {
    const double l = limit(path[k]);
    v = std::min(v, std::sqrt(l * l + 2.0 * config_.traffic.advisory_decel * std::max(dist, 0.0)));
    dist += net.lane(path[k]).length();
  }
  return v;
}

double World::box_blocked_stop(const Actor& a, const Obstruction& leader) const {
  // Do not enter an intersection without room beyond it for the whole body.
  if (!leader.found || leader.speed_along > 1.0) return kInf;
  const RoadNetwork& net = network();
  const auto& path = a.lane.path;
  if (path.size() < 2 || net.lane(path.front()).is_connector() || !net.lane(path[1]).is_connector()) return kInf;
  const double to_entry = net.lane(path.front()).length() - a.lane.station - 0.5 * a.size.length;
  const double to_exit = to_entry + net.lane(path[1]).length();
  if (to_entry <= 0.0 || stopping_decel(a.speed, to_entry) > config_.traffic.right_of_way.commit_decel) return kInf;
  if (leader.gap < to_entry || leader.gap > to_exit + a.size.length + 1.0) return kInf;
  return std::max(0.0, to_entry - config_.traffic.right_of_way.stop_line_setback);
}

// room_to_follow on its home lane's path.
bool World::room_to_follow_at_home(const Actor& a, const CorridorQuery& q) {
  const LaneFollowerState& l = a.lane;
  const double look = path_scratch_.empty() ? 35.0 : path_scratch_.back().s;
  sample_lane_path(network(), l.path, l.station, l.home_lateral, look, kPathSpacing, long_path_scratch_);
  return room_to_follow(find_obstruction(long_path_scratch_, bodies_, q), l.idm, a.speed, static_cast<std::uint32_t>(l.overtaking));
}

void World::consider_overtaking(Actor& a, const Obstruction& leader, const CorridorQuery& q) {
  LaneFollowerState& l = a.lane;
  const RoadNetwork& net = network();
  const Lane& lane = net.lane(l.path.front());
  const double hw = 0.5 * a.size.width;
  if (l.overtaking >= 0) {
    // Passing: back home once the bicycle is well behind; back off if the way closes first,
    // but only into a home lane with nobody beside (high_speed_road seed 8: a car that gave up
    // swung back into the ego level with it). The path runs at the current offset, so the
    // home band is taken relative to it.
    const CorridorBody* passed = nullptr;
    for (const CorridorBody& b : bodies_)
      if (b.id == static_cast<std::uint32_t>(l.overtaking)) passed = &b;
    const PathPosition pos = passed ? locate_on_path(path_scratch_, passed->box) : PathPosition{};
    const bool passed_it = !passed || pos.s + pos.half_along < -0.5 * a.size.length - 4.0;
    const bool still_ahead = !passed_it && pos.s - pos.half_along > 0.5 * a.size.length;
    const bool way_closed = still_ahead && !band_clear(path_scratch_, bodies_, l.lateral_target - hw - 0.2,
                                                       l.lateral_target + hw + 0.3, 0.0, path_scratch_.back().s,
                                                       a.track_id, static_cast<std::uint32_t>(l.overtaking));
    if ((passed_it || way_closed) &&
        home_lane_free(path_scratch_, bodies_, l.home_lateral - l.lateral, hw, a.size.length, a.track_id,
                       static_cast<std::uint32_t>(l.overtaking)) &&
        room_to_follow_at_home(a, q)) {
      l.overtaking = -1;
      l.lateral_target = l.home_lateral;
    }
    return;
  }
  if (!leader.found || leader.cls != ActorClass::kBicycle || leader.predicted || leader.gap > 25.0) return;
  if (lane.is_connector()) return;
  OvertakeRequest request;
  request.own_half_width = hw;
  request.own_length = a.size.length;
  request.free_speed = advisory_speed(a);
  request.lane_width = lane.width;
  request.has_left_neighbour = lane.left_neighbour >= 0;
  request.lane_remaining = lane.length() - l.station - 0.5 * a.size.length;
  request.clearance = config_.traffic.overtake_clearance;
  request.oncoming_speed = config_.traffic.oncoming_speed_assumed;
  const OvertakePlan plan = plan_overtake(leader, request);
  if (!plan.feasible) return;
  sample_lane_path(net, l.path, l.station, 0.0, plan.s_to + 5.0, 2.0, long_path_scratch_);
  if (long_path_scratch_.empty() || long_path_scratch_.back().s < plan.s_to) return;
  if (!band_clear(long_path_scratch_, bodies_, plan.band_lo, plan.band_hi, plan.s_from, plan.s_to, a.track_id, leader.id)) return;
  l.lateral_target = plan.offset;
  l.overtaking = static_cast<std::int32_t>(leader.id);
  ++counters_.overtakes_started;
}

void World::update_lane_follower(std::size_t i, double dt) {
  Actor& a = actors_[i];
  LaneFollowerState& l = a.lane;
  const RoadNetwork& net = network();
  const double v = a.speed;
  const double look = std::max(35.0, 3.5 * v + 20.0);
  if (!l.route_locked || l.path.size() < 3) extend_path(a, look + kPathReserve);
  sample_lane_path(net, l.path, l.station, l.lateral, look, kPathSpacing, path_scratch_);

  CorridorQuery q;
  q.self_id = a.track_id;
  q.half_width = 0.5 * a.size.width + config_.traffic.corridor_margin;
  q.front_offset = 0.5 * a.size.length;
  q.speed = v;
  q.own_length = a.size.length;
  const Obstruction leader = find_obstruction(path_scratch_, bodies_, q);

  IdmParams p = l.idm;
  p.desired_speed = std::max(advisory_speed(a), 0.5);
  double acc = idm_acceleration(p, v, leader.found ? leader.gap : kInf, leader.speed_along);
  // Stop targets: the front bumper comes to rest half a metre short of them.
  const auto stop_at = [&](double distance) {
    if (std::isfinite(distance)) acc = std::min(acc, idm_acceleration(p, v, distance + p.min_gap - 0.5, 0.0));
  };
  const int part = participant_of_actor_[i];
  if (part >= 0 && decisions_[idx(part)].yield) stop_at(decisions_[idx(part)].stop_distance);
  const double box_stop = box_blocked_stop(a, leader);
  stop_at(box_stop);
  if (a.cls == ActorClass::kVehicle) consider_overtaking(a, leader, q);

  const double v_next = std::max(0.0, v + acc * dt);
  const double travelled = 0.5 * (v + v_next) * dt;
  const double max_shift = config_.traffic.lateral_speed * dt;
  const double shift = std::clamp(l.lateral_target - l.lateral, -max_shift, max_shift);
  l.lateral += shift;
  l.lateral_rate = shift / dt;
  l.station += travelled;
  while (l.path.size() > 1 && l.station > net.lane(l.path.front()).length()) {
    l.station -= net.lane(l.path.front()).length();
    l.path.erase(l.path.begin());
  }
  if (l.path.size() == 1) l.station = std::min(l.station, net.lane(l.path.front()).length());
  a.speed = v_next;
  // Held: at most creeping, with a body (not a predicted crossing) close in its way; the
  // pointer clear_gridlocks() follows. Creeping counts: road users in a gridlock inch into
  // each other's gaps and stop again, never faster than a walk.
  const bool held = held_up(leader, v_next);
  movers_[i].note_holder(held ? leader.id : 0, dt);
  movers_[i].held_short = held || std::isfinite(box_stop);
  place_on_lane(a);
}

// ---- pedestrians -------------------------------------------------------------------------

void World::collect_zebra_walkers() {
  const auto& crossings = network().crossings();
  zebra_walkers_.clear();
  for (const Actor& a : actors_) {
    if (!a.active) continue;
    if (a.behaviour == Behaviour::kWalker) {
      // Walkers waiting at the kerb are left out: a car edging onto the zebra holds them
      // there (zebra_clear), and counting them kept cars at dense 4-ways from ever edging up.
      if (a.walk.mode != WalkerState::Mode::kCrossing) continue;
      const ZebraAxis z = axis_of(crossings[idx(a.walk.crossing)]);
      zebra_walkers_.push_back({a.walk.crossing, z.along(a.box.pose.position()), dot(a.velocity, z.u)});
      continue;
    }
    // Scripted walkers follow their own paths, over a zebra or not: on it is where they are,
    // once they walk. Before their cue they stand where the scenario put them (the blind
    // spot's walker behind its truck, which may be at a zebra's end), as a walker at the kerb.
    if (a.behaviour != Behaviour::kScriptedWalker || a.speed <= 0.0) continue;
    for (const Crossing& c : crossings) {
      const ZebraAxis z = axis_of(c);
      const double along = z.along(a.box.pose.position());
      if (along > 0.0 && along < z.length && std::abs(z.across(a.box.pose.position())) < 0.5 * c.width + 0.5) {
        zebra_walkers_.push_back({c.id, along, dot(a.velocity, z.u)});
      }
    }
  }
}

bool World::walker_yet_to_pass(int crossing, double along, double half_width) const noexcept {
  return std::isfinite(walker_arrival_s(crossing, along, half_width));
}

double World::walker_arrival_s(int crossing, double along, double half_width) const noexcept {
  const double reach = half_width + kZebraLaneMargin;
  double first = std::numeric_limits<double>::infinity();
  for (const ZebraWalker& w : zebra_walkers_) {
    if (w.crossing != crossing) continue;
    const bool past = (w.speed_along > 0.0 && w.along > along + reach) || (w.speed_along < 0.0 && w.along < along - reach);
    if (past) continue;
    if (w.speed_along == 0.0) return 0.0;  // standing on the zebra: in the way until they go
    const double to_part = w.speed_along > 0.0 ? (along - reach) - w.along : w.along - (along + reach);
    first = std::min(first, std::max(to_part, 0.0) / std::abs(w.speed_along));
  }
  return first;
}

bool World::zebra_clear(int crossing) const {
  const Crossing& c = network().crossings()[idx(crossing)];
  const ZebraAxis z = axis_of(c);
  const double len = z.length;
  if (len <= 0.0) return true;
  const Vec2 n = left_of(z.u);
  for (const CorridorBody& b : bodies_) {
    if (b.cls == ActorClass::kPedestrian) continue;
    const double x = z.along(b.box.pose.position()), y = z.across(b.box.pose.position());
    const double reach = 0.5 * c.width + 0.5 * b.box.length;
    if (x > -1.0 && x < len + 1.0 && std::abs(y) < reach) return false;  // on the zebra or at its edge
    const Vec2 h = heading_vector(b.box.pose.yaw);
    const double toward = dot(h, n);
    if (std::abs(toward) < 0.5 || y * toward >= 0.0) continue;  // not heading at the zebra
    const double t = std::abs(y) / std::abs(toward);
    const double x_at = x + t * dot(h, z.u);
    if (x_at < -2.0 || x_at > len + 2.0) continue;  // passes beside it
    const double distance = (std::abs(y) - reach) / std::abs(toward);
    if (distance > 60.0) continue;
    const double speed = norm(b.velocity);
    if (stopping_decel(speed, distance - 1.0) > config_.traffic.walker_comfort_decel) return false;
  }
  return true;
}

void World::place_walker(Actor& a) const {
  WalkerState& w = a.walk;
  switch (w.mode) {
    case WalkerState::Mode::kSidewalk: {
      const Pose2 p = footways_->pose(w.sidewalk, w.station);
      const Vec2 c = p.to_parent({0.0, w.offset});
      const double yaw = w.direction > 0 ? p.yaw : wrap_angle(p.yaw + kPi);
      a.box.pose = {c.x, c.y, yaw};
      a.speed = w.speed;
      a.velocity = w.speed * heading_vector(yaw);
      break;
    }
    case WalkerState::Mode::kWaitingToCross:
    case WalkerState::Mode::kCrossing: {
      const Crossing& c = network().crossings()[idx(w.crossing)];
      const Vec2 d = w.cross_to - w.cross_from;
      const double len = std::max(norm(d), 1e-6);
      const Vec2 u = (1.0 / len) * d;
      const double across = std::clamp(w.offset, -0.5 * c.width + 0.3, 0.5 * c.width - 0.3);
      const double along = w.mode == WalkerState::Mode::kCrossing ? w.cross_progress : 0.6;
      const Vec2 p = w.cross_from + along * u + across * left_of(u);
      const double yaw = std::atan2(u.y, u.x);
      a.box.pose = {p.x, p.y, yaw};
      const bool moving = w.mode == WalkerState::Mode::kCrossing;
      a.speed = moving ? w.speed : 0.0;
      a.velocity = a.speed * u;
      break;
    }
    case WalkerState::Mode::kStanding:
      a.speed = 0.0;
      a.velocity = {};
      break;
  }
}

void World::walker_to_sidewalk(Actor& a, Vec2 p) {
  WalkerState& w = a.walk;
  int piece = -1;
  double station = 0.0;
  a.behaviour = Behaviour::kWalker;
  if (!footways_->project(p, 2.5, piece, station)) {
    w.mode = WalkerState::Mode::kStanding;
    a.box.pose.x = p.x;
    a.box.pose.y = p.y;
    place_walker(a);
    return;
  }
  w.mode = WalkerState::Mode::kSidewalk;
  w.sidewalk = piece;
  w.station = station;
  w.direction = actor_rng_[a.spawn_index].bernoulli(0.5) ? 1 : -1;
  w.last_crossing_station = station;
  place_walker(a);
}

void World::update_walker(std::size_t i, double dt) {
  Actor& a = actors_[i];
  WalkerState& w = a.walk;
  Rng& r = actor_rng_[i];
  switch (w.mode) {
    case WalkerState::Mode::kSidewalk: {
      const double s0 = w.station, s1 = s0 + w.direction * w.speed * dt;
      for (const Footways::Stop& stop : footways_->stops[idx(w.sidewalk)]) {
        const bool passed = (s0 - stop.station) * (s1 - stop.station) <= 0.0;
        if (!passed || std::abs(stop.station - w.last_crossing_station) < 3.0) continue;
        w.last_crossing_station = stop.station;
        if (!r.bernoulli(w.cross_probability)) continue;
        const Crossing& c = network().crossings()[idx(stop.crossing)];
        w.mode = WalkerState::Mode::kWaitingToCross;
        w.crossing = stop.crossing;
        w.cross_from = stop.at_a ? c.a : c.b;
        w.cross_to = stop.at_a ? c.b : c.a;
        w.station = stop.station;
        w.waited_s = 0.0;
        place_walker(a);
        return;
      }
      const double len = footways_->length(w.sidewalk);
      if (s1 < 0.0 || s1 > len) {
        const bool at_end = s1 > len;
        const auto& links = footways_->links[idx(w.sidewalk)][at_end ? 1 : 0];
        if (links.empty()) {
          w.direction = -w.direction;
          w.station = std::clamp(s1, 0.0, len);
        } else {
          const Footways::Link& next = links[idx(r.integer(0, static_cast<int>(links.size()) - 1))];
          w.sidewalk = next.sidewalk;
          w.station = next.at_end ? footways_->length(next.sidewalk) : 0.0;
          w.direction = next.at_end ? -1 : 1;
          w.last_crossing_station = -1e9;
        }
      } else {
        w.station = s1;
      }
      break;
    }
    case WalkerState::Mode::kWaitingToCross:
      if (zebra_clear(w.crossing)) {
        w.mode = WalkerState::Mode::kCrossing;
        w.cross_progress = 0.6;
        ++counters_.zebra_crossings;
      } else if ((w.waited_s += dt) > config_.traffic.walker_give_up_s) {
        w.mode = WalkerState::Mode::kSidewalk;
      }
      break;
    case WalkerState::Mode::kCrossing:
      w.cross_progress += w.speed * dt;
      if (w.cross_progress >= norm(w.cross_to - w.cross_from)) {
        walker_to_sidewalk(a, w.cross_to);
        return;
      }
      break;
    case WalkerState::Mode::kStanding: break;
  }
  place_walker(a);
}

void World::update_scripted(std::size_t i, double dt) {
  Actor& a = actors_[i];
  ScriptedWalkState& s = a.script;
  if (!s.triggered) {
    const int k = s.trigger.agent;
    const bool near = k >= 0 && idx(k) < agents_.size() && agents_[idx(k)].active &&
                      norm(agents_[idx(k)].sensor_pose().position() - s.trigger.point) <=
                          s.trigger.distance + s.trigger.lead_s * agents_[idx(k)].state.speed_m_s;
    const bool due = s.trigger.at_time_s >= 0.0 && time_s_ >= s.trigger.at_time_s;
    if (near || due) {
      s.triggered = true;
      s.triggered_at_s = time_s_;
    }
  }
  a.speed = 0.0;
  a.velocity = {};
  if (!s.triggered || time_s_ < s.triggered_at_s + s.trigger.delay_s || s.path.size() < 2) return;
  s.progress += s.speed * dt;
  double left = s.progress;
  for (std::size_t k = 0; k + 1 < s.path.size(); ++k) {
    const Vec2 d = s.path[k + 1] - s.path[k];
    const double len = norm(d);
    if (left <= len && len > 0.0) {
      const Vec2 u = (1.0 / len) * d;
      const Vec2 p = s.path[k] + left * u;
      a.box.pose = {p.x, p.y, std::atan2(u.y, u.x)};
      a.speed = s.speed;
      a.velocity = s.speed * u;
      return;
    }
    left -= len;
  }
  s.done = true;
  walker_to_sidewalk(a, s.path.back());
}

// ---- agents ------------------------------------------------------------------------------

void World::update_agents(double dt) {
  for (Agent& a : agents_) {
    if (!a.active || !a.is_vehicle()) continue;
    const Vec2 before = a.body().pose.position();
    a.state = sim::step(a.params, a.state, a.control, dt);
    const std::uint32_t holder = agent_obstruction_[idx(a.index)];
    agent_movers_[idx(a.index)].note_holder(a.state.speed_m_s < kHeldSpeed ? holder : 0, dt);
    if (!a.has_route) continue;
    const Vec2 after = a.body().pose.position();
    advance_route_track(a.track, after, std::max(10.0, 2.0 * norm(after - before)));
    // A supporter leaves the world at the end of its route (it has served its purpose).
    if (a.role == AgentRole::kSupporterVehicle && a.track.remaining() < 2.0) a.active = false;
  }
}

void World::run_sources() {
  for (std::size_t k = 0; k < sources_.size(); ++k) {
    const TrafficSource& s = sources_[k];
    if (time_s_ < source_next_[k] || time_s_ > s.end_s) continue;
    const Vec2 p = network().point_at(s.at.lane, s.at.station);
    bool clear = true;
    for (const ObjectState& o : objects_)
      if (norm(o.box.pose.position() - p) < kSourceClearance) clear = false;
    if (!clear) {
      source_next_[k] = time_s_ + 0.5;
      continue;
    }
    VehicleSpawn spawn;
    spawn.at = s.at;
    spawn.speed = s.speed;
    add_vehicle(spawn);
    source_next_[k] = time_s_ + s.interval_s;
  }
}

void World::clear_gridlocks() {
  const double patience = config_.traffic.gridlock_clear_s;
  if (!(patience > 0.0)) return;
  held_scratch_.clear();
  for (std::size_t i = 0; i < actors_.size(); ++i) {
    const Actor& a = actors_[i];
    if (a.active) held_scratch_.push_back({a.track_id, movers_[i].held_by, movers_[i].held_s, !a.event});
  }
  for (const Agent& a : agents_) {
    const Mover& m = agent_movers_[idx(a.index)];
    if (a.active && a.is_vehicle()) held_scratch_.push_back({a.track_id, m.held_by, m.held_s, false});
  }
  // The newest of the ring leaves (the same choice in every run), as the last one into a
  // blocked box is the one that backs out in town.
  const int pick = gridlock_to_clear(held_scratch_, patience);
  if (pick < 0) return;
  const std::uint32_t leaving = held_scratch_[idx(pick)].id;
  for (std::size_t i = 0; i < actors_.size(); ++i)
    if (actors_[i].track_id == leaving) actors_[i].active = false;
  for (std::vector<Mover>* movers : {&movers_, &agent_movers_}) {
    for (Mover& m : *movers)
      if (m.held_by == leaving) m.note_holder(0, 0.0);
  }
  ++counters_.gridlocks_cleared;
}

void World::despawn_far() {
  const double limit = config_.traffic.despawn_distance_m;
  if (!(limit > 0.0) || ego_ < 0) return;
  const Vec2 ego = agents_[idx(ego_)].body().pose.position();
  for (Actor& a : actors_) {
    if (!a.active || a.event || a.behaviour != Behaviour::kLaneFollower) continue;
    if (norm(a.box.pose.position() - ego) > limit) {
      a.active = false;
      ++counters_.vehicles_despawned;
    }
  }
}

void World::detect_contacts() {
  contacts_.clear();
  for (Agent& a : agents_) {
    if (!a.active || !a.is_vehicle()) continue;
    const Box3 body = a.body();
    for (const ObjectState& o : objects_) {
      if (o.track_id == a.track_id || !may_touch(body, o.box)) continue;
      if (footprints_overlap(body, o.box)) contacts_.push_back({a.index, collision_kind_of(o.cls), o.track_id});
    }
    for (std::size_t k = 0; k < obstacles_.size(); ++k) {
      const Box3& ob = obstacles_[k].box;
      if (!may_touch(body, ob) || !footprints_overlap(body, ob)) continue;
      contacts_.push_back({a.index, CollisionKind::kStatic, static_cast<std::uint64_t>(kStaticIdBase) + k});
    }
    a.outside_lanes = outside_lanes(body);
  }
}

// ---- sensing -----------------------------------------------------------------------------

void World::sense_now() {
  rebuild_objects();
  sense();
}

void World::sense() {
  // The frame's objects are the road users and then the parked vehicles; the LiDAR targets
  // start with the same objects in the same order, so the first hit counts are theirs.
  frame_.objects = objects_;
  for (std::size_t k = 0; k < obstacles_.size(); ++k) {
    if (!obstacles_[k].parked_vehicle()) continue;
    ObjectState o;
    o.track_id = static_cast<std::uint32_t>(kStaticIdBase) + static_cast<std::uint32_t>(k);
    o.cls = ActorClass::kVehicle;
    o.box = obstacles_[k].box;
    o.parked = true;
    frame_.objects.push_back(o);
  }
  targets_.clear();
  for (const ObjectState& o : frame_.objects) {
    targets_.push_back({o.box, static_cast<std::int32_t>(o.track_id), material_of(o.cls)});
  }
  for (std::size_t k = 0; k < obstacles_.size(); ++k) {
    if (obstacles_[k].parked_vehicle()) continue;
    targets_.push_back({obstacles_[k].box, kStaticIdBase + static_cast<std::int32_t>(k), obstacle_material(obstacles_[k].kind)});
  }
  if (targets_.size() > lidar_->max_targets()) {
    auto bigger = Lidar::create(config_.lidar, 2 * targets_.size());
    if (bigger) *lidar_ = std::move(*bigger);
  }
  hits_scratch_.resize(targets_.size());

  frame_.frame = frame();
  frame_.time_s = time_s_;
  std::size_t used = 0;
  const bool has_ego = ego_ >= 0 && agents_[idx(ego_)].active;
  const Vec2 ego_at = has_ego ? agents_[idx(ego_)].sensor_pose().position() : Vec2{};
  const double range = config_.sensing.max_agent_distance_m;
  const Rng lidar_root = root_.stream("lidar");
  for (const Agent& a : agents_) {
    if (!a.active) continue;
    if (has_ego && range > 0.0 && a.index != ego_ && norm(a.sensor_pose().position() - ego_at) > range) continue;
    if (used == frame_.sweeps.size()) frame_.sweeps.emplace_back();
    AgentSweep& s = frame_.sweeps[used++];
    s.agent = a.index;
    s.true_pose = a.sensor_pose();
    s.reported_pose = a.reported_pose;
    s.sensor_height = a.sensor_height;
    s.points.resize(lidar_->max_points());
    s.labels.resize(config_.sensing.keep_labels ? lidar_->max_points() : 0);
    const LidarPose pose{s.true_pose, a.sensor_height,
                         a.is_vehicle() ? static_cast<std::int32_t>(a.track_id) : kNoBody};
    const Rng noise = lidar_root.stream(a.track_id).stream(frame_.frame);
    auto stats = lidar_->sweep(targets_, pose, noise, {s.points, s.labels, hits_scratch_});
    s.stats = stats ? *stats : SweepStats{};
    s.points.resize(s.stats.points);
    if (config_.sensing.keep_labels) s.labels.resize(s.stats.points);
    s.object_hits.assign(hits_scratch_.begin(), hits_scratch_.begin() + static_cast<std::ptrdiff_t>(frame_.objects.size()));
    ++counters_.sweeps;
  }
  frame_.sweeps.resize(used);
  sensed_last_step_ = true;
}

}  // namespace s2d::sim
