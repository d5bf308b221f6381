#include "s2d/sim_harness/scenario.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <numbers>
#include <string>
#include <utility>

namespace s2d::sim {

namespace {

constexpr double kPi = std::numbers::pi;

constexpr std::array<ScenarioInfo, kScenarioKindCount> kCatalogue = {{
    {ScenarioKind::kPedestrianCrossing, "pedestrian_crossing",
     "pedestrians come round a building corner onto the zebra at an intersection, in front of a van that stops for "
     "them ahead of the ego"},
    {ScenarioKind::kBicycleOvertaking, "bicycle_overtaking",
     "a bicycle ahead in a single-lane street, hidden behind a van that passes it; oncoming traffic"},
    {ScenarioKind::kPedestrianBlindSpot, "pedestrian_blind_spot",
     "a pedestrian (sometimes a child) steps out from behind a truck parked at the kerb"},
    {ScenarioKind::kDenseIntersection, "dense_intersection",
     "the ego turns left across heavy traffic from every arm of a 4-way intersection"},
    {ScenarioKind::kHighSpeedRoad, "high_speed_road",
     "an arterial with faster traffic; a pedestrian crosses in front of a car stopped in the left lane"},
}};

std::size_t idx(int i) noexcept { return static_cast<std::size_t>(i); }
Vec2 left_of(Vec2 d) noexcept { return {-d.y, d.x}; }
Vec2 unit(Vec2 d) noexcept { return (1.0 / std::max(norm(d), 1e-12)) * d; }

template <class T>
void shuffle(std::vector<T>& v, Rng& rng) {
  for (std::size_t i = v.size(); i > 1; --i) {
    const auto j = static_cast<std::size_t>(rng.integer(0, static_cast<int>(i) - 1));
    std::swap(v[i - 1], v[j]);
  }
}

template <class T>
const T& pick(const std::vector<T>& v, Rng& rng) {
  return v[idx(rng.integer(0, static_cast<int>(v.size()) - 1))];
}

bool has_rsu(const Town& town, int intersection) {
  return std::any_of(town.rsus.begin(), town.rsus.end(), [&](const RsuSite& r) { return r.intersection == intersection; });
}

double heading_change(const Lane& lane) {
  double worst = 0.0;
  for (double h : lane.headings) worst = std::max(worst, std::abs(wrap_angle(h - lane.headings.front())));
  return worst;
}

// The parking strip beside a road lane on its right (0: none).
double parking_on_right(const RoadNetwork& net, const Lane& lane) {
  if (lane.road < 0) return 0.0;
  const Road& road = net.roads()[idx(lane.road)];
  const bool forward = std::find(road.forward_lanes.begin(), road.forward_lanes.end(), lane.id) != road.forward_lanes.end();
  return forward ? road.parking_right : road.parking_left;
}

double parking_on_left(const RoadNetwork& net, const Lane& lane) {
  if (lane.road < 0) return 0.0;
  const Road& road = net.roads()[idx(lane.road)];
  const bool forward = std::find(road.forward_lanes.begin(), road.forward_lanes.end(), lane.id) != road.forward_lanes.end();
  return forward ? road.parking_left : road.parking_right;
}

// The lanes of the other direction of a lane's road, kerb lane first.
const std::vector<int>& oncoming_lanes(const RoadNetwork& net, const Lane& lane) {
  static const std::vector<int> none;
  if (lane.road < 0) return none;
  const Road& road = net.roads()[idx(lane.road)];
  const bool forward = std::find(road.forward_lanes.begin(), road.forward_lanes.end(), lane.id) != road.forward_lanes.end();
  return forward ? road.backward_lanes : road.forward_lanes;
}

// The connector lane a road lane ends into that goes straight on, or any one, or -1.
int straight_successor(const RoadNetwork& net, int lane) {
  const auto& next = net.lane(lane).successors;
  for (int s : next)
    if (net.lane(s).movement == Movement::kStraight) return s;
  return next.empty() ? -1 : next.front();
}

int choose(const RoadNetwork& net, const std::vector<int>& options, Rng& rng, bool straight_first) {
  if (straight_first) {
    for (int o : options)
      if (!net.lane(o).is_connector() || net.lane(o).movement == Movement::kStraight) return o;
  }
  return pick(options, rng);
}

// A lane chain from `approach` metres before (lane, station) to `exit` metres after it.
struct Chain {
  std::vector<int> lanes;
  double start = 0.0;
  double goal = 0.0;
};

Chain chain_around(const RoadNetwork& net, int lane, double station, double approach, double exit, Rng& rng,
                   bool straight_first = false) {
  Chain c;
  c.lanes = {lane};
  double back = station;
  while (back < approach) {
    const auto& preds = net.lane(c.lanes.front()).predecessors;
    if (preds.empty()) break;
    const int p = choose(net, preds, rng, straight_first);
    c.lanes.insert(c.lanes.begin(), p);
    back += net.lane(p).length();
  }
  c.start = std::max(0.0, back - approach);
  // Start on a road lane, not inside an intersection.
  while (c.lanes.size() > 1 && net.lane(c.lanes.front()).is_connector()) {
    c.lanes.erase(c.lanes.begin());
    c.start = 0.0;
  }
  double ahead = net.lane(lane).length() - station;
  while (ahead < exit || net.lane(c.lanes.back()).is_connector()) {
    const auto& next = net.lane(c.lanes.back()).successors;
    if (next.empty()) break;
    const int s = choose(net, next, rng, straight_first);
    c.lanes.push_back(s);
    ahead += net.lane(s).length();
  }
  const double last = net.lane(c.lanes.back()).length();
  c.goal = std::clamp(last - (ahead - exit), std::min(5.0, last), last);
  return c;
}

// Walks `distance` metres back from (lane, station): where a road user must start to be there.
LanePoint back_along(const RoadNetwork& net, int lane, double station, double distance, Rng& rng, bool straight_first,
                     std::vector<int>* lanes_out = nullptr) {
  std::vector<int> lanes{lane};
  double back = station;
  while (back < distance) {
    const auto& preds = net.lane(lanes.front()).predecessors;
    if (preds.empty()) break;
    const int p = choose(net, preds, rng, straight_first);
    lanes.insert(lanes.begin(), p);
    back += net.lane(p).length();
  }
  LanePoint at{lanes.front(), std::max(0.0, back - distance)};
  while (lanes.size() > 1 && net.lane(lanes.front()).is_connector()) {
    lanes.erase(lanes.begin());
    at = {lanes.front(), 0.0};
  }
  if (lanes_out) *lanes_out = lanes;
  return at;
}

// A route of about `length` metres forward from (lane, station), through `first` lanes when
// given (first[0] == lane).
Route forward_route(const RoadNetwork& net, int lane, double station, double length, Rng& rng, bool straight_first,
                    std::vector<int> first = {}) {
  if (first.empty() || first.front() != lane) first = {lane};
  double ahead = net.lane(lane).length() - station;
  for (std::size_t k = 1; k < first.size(); ++k) ahead += net.lane(first[k]).length();
  while (ahead < length || net.lane(first.back()).is_connector()) {
    const auto& next = net.lane(first.back()).successors;
    if (next.empty()) break;
    const int s = choose(net, next, rng, straight_first);
    first.push_back(s);
    ahead += net.lane(s).length();
  }
  const double last = net.lane(first.back()).length();
  const double goal = std::clamp(last - (ahead - length), std::min(5.0, last), last);
  auto r = net.route_along(first, station, goal);
  return r ? *r : Route{};
}

VehicleParams van_params() {
  // A Sprinter-class panel van (the moving occluders of bicycle_overtaking, pedestrian_crossing and
  // high_speed_road).
  VehicleParams p;
  p.wheelbase_m = 3.66;
  p.length_m = 6.6;
  p.width_m = 2.02;
  p.height_m = 2.65;
  p.rear_axle_to_centre_m = 1.9;
  p.max_accel_m_s2 = 2.5;
  p.mass_kg = 2600.0;
  p.drag_area_m2 = 1.3;
  return p;
}

// ---- sites ---------------------------------------------------------------------------------

struct Site {
  int lane = -1;          // the lane the event is on (or, dense: the left-turning connector)
  int intersection = -1;
  int crossing = -1;
};

std::vector<Site> find_sites(const Town& town, ScenarioKind kind) {
  const RoadNetwork& net = town.network;
  std::vector<Site> sites;
  switch (kind) {
    case ScenarioKind::kPedestrianBlindSpot:
      for (const Lane& l : net.lanes()) {
        if (l.is_connector() || l.right_neighbour >= 0 || l.length() < 45.0) continue;
        if (parking_on_right(net, l) <= 0.0 || heading_change(l) > 0.05) continue;
        sites.push_back({l.id, -1, -1});
      }
      break;
    case ScenarioKind::kPedestrianCrossing:
      for (const Intersection& x : net.intersections()) {
        if (!has_rsu(town, x.id)) continue;
        for (const IntersectionArm& arm : x.arms) {
          const Vec2 right_arm = left_of(arm.direction);  // the cross road on the ego's right
          const bool corner = std::any_of(x.arms.begin(), x.arms.end(), [&](const IntersectionArm& b) { return dot(b.direction, right_arm) > 0.9; });
          if (!corner || arm.incoming.empty()) continue;
          const int lane = arm.incoming.front();
          if (net.lane(lane).length() < 30.0) continue;
          for (const Crossing& c : net.crossings())
            if (c.intersection == x.id && c.road == arm.road) sites.push_back({lane, x.id, c.id});
        }
      }
      break;
    case ScenarioKind::kBicycleOvertaking:
      for (const Lane& l : net.lanes()) {
        if (l.is_connector() || l.left_neighbour >= 0 || l.right_neighbour >= 0 || l.length() < 60.0) continue;
        if (heading_change(l) > 0.3 || l.predecessors.empty() || oncoming_lanes(net, l).empty()) continue;
        sites.push_back({l.id, -1, -1});
      }
      break;
    case ScenarioKind::kDenseIntersection:
      for (const Intersection& x : net.intersections()) {
        if (x.kind != IntersectionKind::kFourWay || !has_rsu(town, x.id)) continue;
        for (int c : x.connectors) {
          const Lane& con = net.lane(c);
          if (con.movement != Movement::kLeft || net.lane(con.predecessors.front()).length() < 40.0) continue;
          sites.push_back({c, x.id, -1});
        }
      }
      break;
    case ScenarioKind::kHighSpeedRoad:
      for (const Lane& l : net.lanes()) {
        if (l.is_connector() || l.road < 0 || !net.roads()[idx(l.road)].arterial) continue;
        if (l.right_neighbour >= 0 || l.left_neighbour < 0 || l.length() < 40.0) continue;
        const int next = straight_successor(net, l.id);
        if (next < 0 || net.lane(next).movement != Movement::kStraight) continue;
        const int x = net.lane(next).intersection;
        for (const Crossing& c : net.crossings())
          if (c.intersection == x && c.road == l.road) sites.push_back({l.id, x, c.id});
      }
      break;
  }
  return sites;
}

// ---- the builder ---------------------------------------------------------------------------

class Builder {
 public:
  Builder(const Town& town, Scenario& sc, const TrafficDensity& density, Rng rng)
      : town_(town), net_(town.network), sc_(sc), w_(sc.world), density_(density), rng_(rng) {}

  platform::Expected<void, InitError> build(ScenarioKind kind, const Site& site) {
    switch (kind) {
      case ScenarioKind::kPedestrianCrossing: build_crossing(site); break;
      case ScenarioKind::kBicycleOvertaking: build_bicycle(site); break;
      case ScenarioKind::kPedestrianBlindSpot: build_blind_spot(site); break;
      case ScenarioKind::kDenseIntersection: build_dense(site); break;
      case ScenarioKind::kHighSpeedRoad: build_high_speed(site); break;
    }
    if (!error_.empty()) return platform::unexpected(InitError{"scenario " + sc_.spec.name + ": " + error_});
    for (const RsuSite& rsu : town_.rsus) w_.add_rsu(rsu);
    add_background();
    return {};
  }

 private:
  // ---- shared pieces ----

  bool set_route(const Chain& c, double speed = 0.0) {
    auto r = net_.route_along(c.lanes, c.start, c.goal);
    if (!r) {
      error_ = r.error().message;
      return false;
    }
    sc_.route = *r;
    sc_.ego = w_.add_ego(*r, speed);
    keep_clear(w_.agent(sc_.ego).body().pose.position(), 20.0);
    return true;
  }

  void keep_clear(Vec2 p, double radius) { clear_.emplace_back(p, radius); }
  // No background vehicle on these lanes: the ego's way to its event stays the event's.
  void protect(const std::vector<int>& lanes) { protected_.insert(protected_.end(), lanes.begin(), lanes.end()); }

  int add_supporter(const Route& route, double speed = 0.0, const VehicleParams& params = {}) {
    if (route.lanes.empty()) return -1;
    const int a = w_.add_supporter(route, speed, params);
    sc_.supporters.push_back(a);
    keep_clear(w_.agent(a).body().pose.position(), 15.0);
    return a;
  }

  // The ego's route lanes up to and including `lane` (where its event is).
  std::vector<int> route_until(int lane) const {
    std::vector<int> out;
    for (int l : sc_.route.lanes) {
      out.push_back(l);
      if (l == lane) break;
    }
    return out;
  }

  // A route that starts `ahead` metres along the ego's (or just beyond the intersection that
  // falls in) and drives the rest of it and 250 m beyond; no lanes if it cannot start there.
  // With `leave_before`, one of the ego's lanes, it turns off at the intersection before that
  // lane instead (no lanes if there is none between its start and that lane, or no other way).
  struct AheadOnRoute {
    Route route;
    double along = 0.0;  // where it starts, in metres along the ego's route
  };
  AheadOnRoute route_from_ahead(double ahead, double half_length, const char* stream, int leave_before = -1) {
    const RouteTrack t = make_route_track(net_, sc_.route);
    const double s = std::min(ahead, 0.5 * t.route.length);
    std::size_t k = 0;
    while (k + 1 < t.lane_start.size() && t.lane_start[k + 1] <= s) ++k;
    double station = s - t.lane_start[k];
    // Not inside an intersection: just beyond it instead.
    while (net_.lane(sc_.route.lanes[k]).is_connector() && k + 1 < sc_.route.lanes.size()) {
      ++k;
      station = half_length + 1.0;
    }
    std::vector<int> lanes(sc_.route.lanes.begin() + static_cast<std::ptrdiff_t>(k), sc_.route.lanes.end());
    if (net_.lane(lanes.front()).is_connector()) return {};
    Rng r = rng_.stream(stream);
    if (leave_before >= 0 && !turn_off_before(lanes, leave_before, r)) return {};
    const double along = t.lane_start[k] + station;
    return {forward_route(net_, lanes.front(), station, sc_.route.length - along + 250.0, r, false, lanes), along};
  }

  // Cuts `lanes` (a route from a road lane) at the intersection before `lane` and takes
  // another way through it; false if the cut leaves no road lane or there is no other way.
  bool turn_off_before(std::vector<int>& lanes, int lane, Rng& r) const {
    const auto at = std::find(lanes.begin(), lanes.end(), lane);
    if (at == lanes.end() || at - lanes.begin() < 2 || !net_.lane(*(at - 1)).is_connector()) return false;
    const int route_connector = *(at - 1);
    lanes.erase(at - 1, lanes.end());
    std::vector<int> others;
    for (int next : net_.lane(lanes.back()).successors)
      if (next != route_connector) others.push_back(next);
    if (others.empty()) return false;
    lanes.push_back(pick(others, r));
    return true;
  }

  // A supporter `ahead` metres in front of the ego on its route, driving it and beyond.
  struct Leader {
    int agent = -1;      // -1: not placed
    double along = 0.0;  // where it starts, in metres along the ego's route
  };
  Leader add_leader(double ahead, const VehicleParams& params = {}, int leave_before = -1) {
    const AheadOnRoute at = route_from_ahead(ahead, 0.5 * params.length_m, "leader", leave_before);
    return {add_supporter(at.route, 0.0, params), at.along};
  }

  // A car of the event `ahead` metres in front of the ego, driving its route at `pace` x the
  // lane limits: hidden behind whatever supporter is between them (the see-through case of V2X).
  // Returns where it starts in metres along the ego's route (past an intersection that `ahead`
  // falls in), or -1 when it cannot start there.
  double add_event_car(double ahead, double pace, int leave_before = -1) {
    constexpr double kHalfCar = 2.4;
    const AheadOnRoute at = route_from_ahead(ahead, kHalfCar, "event_car", leave_before);
    const Route& route = at.route;
    if (route.lanes.empty()) return -1.0;
    VehicleSpawn v;
    v.at = {route.lanes.front(), route.start.station};
    v.path = route.lanes;
    v.body = VehicleBody::kCar;
    v.speed_factor = pace;
    v.event = true;
    sc_.events.push_back(w_.add_vehicle(v));
    keep_clear(net_.point_at(v.at.lane, v.at.station), 10.0);
    return at.along;
  }

  // A van 12-16 m ahead of the ego with `cars` cars ahead of it, each 11-14 m ahead of the
  // one behind, all driving the ego's route (up to the intersection before `leave_before`,
  // when given): the van hides the traffic in front of it from the ego and sees it, V2X's
  // see-through case (docs/architecture.md, "Two cars ahead of the van").
  Leader add_van_with_cars_ahead(Rng& r, double car_pace, int cars, int leave_before = -1) {
    const Leader van = add_leader(12.0 + r.uniform(0.0, 4.0), van_params(), leave_before);
    double behind = van.agent >= 0 ? van.along : -1.0;
    for (int k = 0; k < cars && behind >= 0.0; ++k) behind = add_event_car(behind + 11.0 + r.uniform(0.0, 3.0), car_pace, leave_before);
    return van;
  }

  void describe(const char* format, ...) __attribute__((format(printf, 2, 3))) {
    char buffer[400];
    va_list args;
    va_start(args, format);
    std::vsnprintf(buffer, sizeof buffer, format, args);
    va_end(args);
    sc_.description = buffer;
  }

  // Sets off when `by` (default: the ego) comes within trigger_distance + lead_s x its speed
  // of trigger_point (Trigger).
  std::uint32_t add_event_walker(std::vector<Vec2> path, double speed, Vec2 trigger_point, double trigger_distance,
                                 bool child = false, int by = -1, double lead_s = 0.0) {
    if (by < 0) by = sc_.ego;
    if (by < 0) {
      error_ = "an event pedestrian needs the agent that triggers it: the route comes first";
      return 0;
    }
    ScriptedWalkerSpawn spawn;
    spawn.path = std::move(path);
    spawn.speed = speed;
    spawn.trigger = {by, trigger_point, trigger_distance, 0.0, -1.0, lead_s};
    spawn.child = child;
    const std::uint32_t id = w_.add_scripted_walker(spawn);
    sc_.events.push_back(id);
    keep_clear(spawn.path.front(), 6.0);
    return id;
  }

  // ---- the kinds ----

  void build_blind_spot(const Site& site) {
    const Lane& lane = net_.lane(site.lane);
    Rng r = rng_.stream("blind_spot");
    const double park = parking_on_right(net_, lane);
    const double truck_length = r.uniform(7.0, 8.5);
    const double s_truck = std::clamp(0.5 * lane.length() + r.uniform(-3.0, 3.0), 13.0 + 0.5 * truck_length,
                                      lane.length() - 13.0 - 0.5 * truck_length - 6.0);
    const Pose2 at = net_.pose_at(lane.id, s_truck);
    const double strip = -(0.5 * lane.width + 0.5 * park);  // parking strip centre, from the lane centre
    const Vec2 c = at.to_parent({0.0, strip});
    const Box3 truck{{c.x, c.y, at.yaw}, 0.0, truck_length, 2.45, r.uniform(3.2, 3.6)};
    // Clear the strip from the truck to 6 m ahead of it: the pedestrian's gap.
    const Vec2 cc = at.to_parent({3.0, strip});
    const Box3 clear{{cc.x, cc.y, at.yaw}, 0.0, truck_length + 7.0, 2.0, 2.0};
    w_.park(ObstacleKind::kParkedTruck, truck, clear);

    // The pedestrian waits in the gap just ahead of the truck's nose, in its shadow, then
    // crosses the whole road.
    const double front = s_truck + 0.5 * truck_length;
    const Pose2 nose = net_.pose_at(lane.id, front);
    const bool child = r.bernoulli(0.3);
    const double speed = child ? r.uniform(2.0, 2.6) : r.uniform(1.5, 2.0);
    const double far_side = 0.5 * lane.width + 3.5 * static_cast<double>(oncoming_lanes(net_, lane).size()) +
                            parking_on_left(net_, lane) + 0.5 * town_.spec.sidewalk_width;
    const Vec2 wait = nose.to_parent({0.8, strip});
    const Vec2 step_out = nose.to_parent({1.0, -0.5 * lane.width + 0.2});
    const Vec2 across = nose.to_parent({2.0, far_side});
    // Set off so that the ego, at the pace it goes, arrives as the pedestrian reaches the
    // middle of its lane (as the crossing's by the van's: build_crossing). The fixed distance
    // before assumed the lane's limit, so a slower ego saw the pedestrian step out early; over
    // seeds 1-8 the event's samples hidden from the ego and seen by a supporter went 154 of
    // 754 -> 214 of 837; the expert's DS 100 on all eight either way, and expert-can's the
    // same before and after (seed 1's pedestrian collision included).
    const double to_lane_centre = norm(step_out - wait) + 0.5 * lane.width - 0.2;
    const double lead = to_lane_centre / speed;
    constexpr double kTriggerMargin = 4.0;  // metres, on top of lead x the ego's speed

    Chain ch = chain_around(net_, lane.id, front, 90.0 + r.uniform(0.0, 40.0), 120.0 + r.uniform(0.0, 60.0), r);
    if (!set_route(ch)) return;
    protect(route_until(lane.id));
    add_event_walker({wait, step_out, across}, speed, step_out, kTriggerMargin, child, -1, lead);
    // A van with two cars ahead of it that turn off at the intersection before the truck's
    // street: the van hides the cars from the ego on the way, and the ego still comes to the
    // truck on its own. The car ahead that passes the gap first then starts farther ahead,
    // clear of them.
    Rng see_through = r.stream("see_through");
    const Leader van = add_van_with_cars_ahead(see_through, 0.95, 2, lane.id);
    add_leader(van.agent >= 0 ? 42.0 : 35.0);
    // An oncoming car that is level with the gap about when the pedestrian steps out.
    const auto& oncoming = oncoming_lanes(net_, lane);
    if (!oncoming.empty()) {
      const int o = oncoming.back();
      const LanePosition at_gap = net_.project(o, Pose2{wait.x, wait.y, 0.0});
      // As far from the gap as the ego is from where the trigger fires at the lane's limit,
      // plus a little: both start from rest together.
      const RouteTrack t = make_route_track(net_, sc_.route);
      double ego_site = 0.0;
      for (std::size_t k = 0; k < t.route.lanes.size(); ++k)
        if (t.route.lanes[k] == lane.id) ego_site = t.lane_start[k] + front;
      const double distance = std::max(20.0, ego_site - (lane.speed_limit * lead + kTriggerMargin) + 10.0);
      std::vector<int> lanes;
      const LanePoint start = back_along(net_, o, at_gap.station, distance, r, false, &lanes);
      add_supporter(forward_route(net_, start.lane, start.station, 400.0, r, false, lanes));
      protect(lanes);
    }
    // Someone on the sidewalk behind the truck too.
    int piece = -1;
    double station = 0.0;
    if (nearest_sidewalk(at.to_parent({0.0, strip - 0.5 * park - 1.5}), piece, station)) {
      w_.add_walker({piece, station, r.bernoulli(0.5) ? 1 : -1, 0.0, false});
    }
    const bool pair = van.agent >= 0;
    describe("%s: %s steps out from behind a %.1f m truck parked on road %d (lane %d)%s; supporters: %sa car ahead, an "
             "oncoming car",
             "pedestrian_blind_spot", child ? "a child" : "a pedestrian", truck_length, lane.road, lane.id,
             pair ? ", a van and two cars ahead of it turn off before that street" : "", pair ? "the van, " : "");
  }

  void build_crossing(const Site& site) {
    Rng r = rng_.stream("crossing");
    const Intersection& x = net_.intersections()[idx(site.intersection)];
    const Lane& approach = net_.lane(site.lane);
    const IntersectionArm* arm = nullptr;
    for (const IntersectionArm& a : x.arms)
      if (!a.incoming.empty() && a.incoming.front() == site.lane) arm = &a;
    if (!arm) {
      error_ = "no arm for the crossing site";
      return;
    }
    const Vec2 d = arm->direction, side = left_of(d);  // side: the ego's right, where the cross road leaves
    const double hw = net_.roads()[idx(arm->road)].lanes_half_width();
    const double radius = town_.spec.corner_radius, sw = town_.spec.sidewalk_width;
    const Vec2 corner = x.centre + arm->setback * d + (hw + radius) * side;
    const double rho = radius - 0.5 * sw;
    const Crossing& zebra = net_.crossings()[idx(site.crossing)];
    const bool a_near = dot(zebra.a - x.centre, side) > 0.0;
    const Vec2 near_end = a_near ? zebra.a : zebra.b, far_end = a_near ? zebra.b : zebra.a;

    // Along the cross road's footway towards the corner, round it, onto the zebra and over.
    std::vector<Vec2> path;
    const double lead_in = r.uniform(3.0, 6.0);
    path.push_back(corner - rho * d + lead_in * side);
    for (int k = 0; k <= 8; ++k) {
      const double theta = 0.5 * kPi * (1.0 - k / 8.0);
      path.push_back(corner - rho * (std::cos(theta) * side + std::sin(theta) * d));
    }
    path.push_back(near_end);
    path.push_back(far_end);
    path.push_back(far_end + 2.0 * d);
    double walk = 0.0;
    for (std::size_t k = 1; k + 2 < path.size(); ++k) walk += norm(path[k] - path[k - 1]);
    const int group = 1 + r.integer(0, 2);
    const double speed = r.uniform(1.3, 1.6);
    // The van ahead of the ego reaches the zebra as they reach its lane: it stops for them
    // and hides them from the ego queued behind it, the stopped vehicle of the "multiple
    // threat" crashes at real crossings. (Triggered by the ego, they crossed after the van
    // had passed, in the ego's full view.)
    const double to_lane = walk + 0.5 * sw + 0.5 * approach.width;
    // Set off by the van's own pace, to_lane / speed seconds before it gets to the zebra:
    // a fixed distance that assumed 7 m/s set them off at once when the van started at rest
    // within it, and they had crossed before it came (seed 3). Over pedestrian_crossing's
    // seeds 1-8 the walkers' samples within 30 m ahead of the ego went 1273 -> 1935, those
    // hidden from it and seen by a supporter 157 -> 308. Setting off 1.5 or 3 s earlier than
    // that measured lower (278 and 248 of 1896 and 1602).
    const double lead = to_lane / speed;

    Chain ch = chain_around(net_, approach.id, approach.length(), 80.0 + r.uniform(0.0, 40.0), 140.0 + r.uniform(0.0, 60.0), r);
    if (!set_route(ch)) return;
    protect(route_until(approach.id));
    // The cars ahead are slower than the van, which then follows them closely: the seed-1 suite's
    // pedestrian_crossing share of actors hidden and seen by a supporter went 0.088 -> 0.194
    // with it; at the drawn pace (0.85-1.05) it pulled away later in the approach and showed
    // itself (0.160).
    const Leader van = add_van_with_cars_ahead(r, 0.75, 2);
    for (int k = 0; k < group; ++k) {
      // In single file on the footway, side by side on the zebra.
      std::vector<Vec2> p = path;
      p.front() = p.front() + (1.0 * k) * side;
      const double beside = k == 0 ? 0.0 : (k == 1 ? 0.7 : -0.7);
      for (std::size_t j = p.size() - 3; j < p.size(); ++j) p[j] = p[j] + beside * d;
      add_event_walker(p, speed, near_end, 3.0, false, van.agent, lead);
    }
    // A car on the cross road, coming to the intersection, sees round the corner.
    for (const IntersectionArm& b : x.arms) {
      if (dot(b.direction, side) < 0.9 || b.incoming.empty()) continue;
      const int lane = b.incoming.front();
      const double station = std::max(0.0, net_.lane(lane).length() - 35.0);
      add_supporter(forward_route(net_, lane, station, 400.0, r, true));
    }
    describe("pedestrian_crossing: %d pedestrian%s round the corner onto the zebra of intersection %d in front of "
             "the van ahead of the ego, two cars ahead of the van; supporters: the van, the intersection's RSU, a car on the "
             "cross road",
             group, group > 1 ? "s come" : " comes", x.id);
  }

  void build_bicycle(const Site& site) {
    Rng r = rng_.stream("bicycle");
    const Lane& lane = net_.lane(site.lane);
    // The ego starts on the street itself, behind the van that follows the bicycle, all three
    // at the bicycle's pace: the van hides the bicycle from the ego while it cannot pass
    // (oncoming traffic, then the next intersection), the situation of the paper's figure. An
    // approach through the previous intersection let the van and the bicycle get away while
    // the ego waited there, and the ego never saw the van between it and the bicycle.
    const double bike_station = 30.0 + r.uniform(0.0, 4.0);
    const double van_station = bike_station - r.uniform(13.0, 15.0);
    const double speed = r.uniform(4.0, 5.0);
    Chain ch = chain_around(net_, lane.id, 4.0, 0.0, 200.0 + r.uniform(0.0, 60.0), r);
    if (!set_route(ch, speed)) return;
    std::vector<int> from_site;
    bool on = false;
    for (int l : sc_.route.lanes) {
      on = on || l == lane.id;
      if (on) from_site.push_back(l);
    }
    protect(route_until(lane.id));
    BicycleSpawn bike;
    bike.at = {lane.id, bike_station};
    bike.speed = speed;
    bike.desired_speed = speed;
    bike.path = from_site;
    bike.event = true;
    sc_.events.push_back(w_.add_bicycle(bike));
    keep_clear(net_.point_at(lane.id, bike_station), 12.0);
    // The van between the ego and the bicycle: it hides the bicycle, sees it and the oncoming
    // traffic, and passes when it can.
    add_supporter(forward_route(net_, lane.id, van_station, 450.0, r, false, from_site), speed, van_params());
    // Oncoming traffic on the other lane.
    const auto& oncoming = oncoming_lanes(net_, lane);
    const int o = oncoming.front();
    w_.add_traffic_source({{o, 3.0}, r.uniform(5.0, 9.0), 0.0, 1e9, 7.0});
    for (double s : {12.0, 45.0}) {
      if (s + 6.0 > net_.lane(o).length()) continue;
      VehicleSpawn v;
      v.at = {o, s};
      v.speed = 6.0;
      w_.add_vehicle(v);
    }
    describe("bicycle_overtaking: a bicycle at %.1f m/s on road %d (lane %d) behind a van that passes it, oncoming "
             "traffic; supporters: the van", bike.desired_speed, lane.road, lane.id);
  }

  void build_dense(const Site& site) {
    Rng r = rng_.stream("dense");
    const Lane& turn = net_.lane(site.lane);
    const Intersection& x = net_.intersections()[idx(site.intersection)];
    const int approach = turn.predecessors.front();
    Chain ch = chain_around(net_, turn.id, 0.0, 70.0 + r.uniform(0.0, 30.0), 130.0 + r.uniform(0.0, 60.0), r);
    if (!set_route(ch)) return;
    protect(route_until(approach));
    // The ego queued behind a van and a car ahead of it, all three turning left: the van hides
    // the car and much of the box from the ego. Over dense seeds 1-60: the share of actors
    // hidden and seen by a supporter 0.032 -> 0.173, two routes blocked either way (a car at
    // 0.75 x the limits, as the crossing's: four, the three coming later to a fuller box). Two
    // cars, as on the other kinds, left three of dense seeds 1-100 blocked against one: four
    // vehicles in the queue for gaps in the cross traffic.
    Rng see_through = r.stream("see_through");
    const bool pair = add_van_with_cars_ahead(see_through, 0.95, 1).agent >= 0;
    Vec2 in_dir;
    for (const IntersectionArm& a : x.arms)
      if (std::find(a.incoming.begin(), a.incoming.end(), approach) != a.incoming.end()) in_dir = a.direction;
    for (const IntersectionArm& a : x.arms) {
      if (std::find(a.incoming.begin(), a.incoming.end(), approach) != a.incoming.end()) continue;
      const bool opposite = dot(a.direction, in_dir) < -0.9;
      for (std::size_t k = 0; k < a.incoming.size(); ++k) {
        const int lane = a.incoming[k];
        const double len = net_.lane(lane).length();
        w_.add_traffic_source({{lane, std::max(3.0, len - 45.0)}, r.uniform(3.0, 4.5), 0.0, 1e9, 6.0});
        // Queued at the stop line from the start; opposite, the first in the inner lane is a supporter.
        const bool inner = k + 1 == a.incoming.size();
        for (int q = 0; q < 2; ++q) {
          const double s = len - 6.5 - 7.5 * q;
          if (s < 3.0) continue;
          if (opposite && inner && q == 0) {
            Rng rr = r.stream("opposite");
            std::vector<int> first{lane};
            const int straight = straight_successor(net_, lane);
            if (straight >= 0) first.push_back(straight);
            add_supporter(forward_route(net_, lane, s, 400.0, rr, true, first));
            continue;
          }
          VehicleSpawn v;
          v.at = {lane, s};
          v.speed = 0.0;
          w_.add_vehicle(v);
        }
      }
    }
    describe("dense_intersection: the ego turns left at intersection %d across traffic from every arm%s; supporters: "
             "%sthe RSU, the first car queued opposite",
             x.id, pair ? ", behind a van and a car ahead of it" : "", pair ? "the van, " : "");
  }

  void build_high_speed(const Site& site) {
    Rng r = rng_.stream("high_speed");
    const Lane& lane = net_.lane(site.lane);
    const Crossing& zebra = net_.crossings()[idx(site.crossing)];
    Chain ch = chain_around(net_, lane.id, lane.length(), 130.0 + r.uniform(0.0, 40.0), 110.0 + r.uniform(0.0, 40.0), r, true);
    if (!set_route(ch)) return;
    protect(route_until(lane.id));
    fast_arterials_ = true;
    // A van with two cars ahead of it in the ego's lane that turn off at the intersection before
    // the site's street: hidden from the ego on the way, and gone before the zebra, where the
    // ego meets the pedestrian on its own (a van that stays takes that from it: it stops for
    // the pedestrian and the ego waits behind).
    Rng see_through = r.stream("see_through");
    const bool pair = add_van_with_cars_ahead(see_through, 0.95, 2, lane.id).agent >= 0;
    // A van in the left lane, a little ahead: it stops for the pedestrian and hides them. It
    // starts beside the first lane of the route that has a left lane: routes that begin on a
    // street of one lane each way had no supporter vehicle before. The seed-1 suite's
    // high_speed_road share of actors hidden and seen by a supporter: 0.016 with a car beside
    // the route's start, 0.095 with a van, 0.131 with it placed so and setting the pedestrian
    // off (below).
    // (The site lane has one, find_sites, so the search ends there at the latest.)
    std::size_t k0 = 0;
    while (k0 + 1 < sc_.route.lanes.size() && net_.lane(sc_.route.lanes[k0]).left_neighbour < 0) ++k0;
    const Lane& first = net_.lane(sc_.route.lanes[k0]);
    int van = -1;
    if (first.left_neighbour >= 0) {
      const double from = k0 == 0 ? sc_.route.start.station : 0.0;
      const double s = std::min(from + 12.0, net_.lane(first.left_neighbour).length() - 1.0);
      std::vector<int> lanes{first.left_neighbour};
      van = add_supporter(forward_route(net_, first.left_neighbour, s, 450.0, r, true, lanes), 0.0, van_params());
      // Its lanes up to the site are kept free too.
      std::vector<int> left;
      for (int l : sc_.route.lanes) {
        const int n = net_.lane(l).left_neighbour;
        if (n >= 0) left.push_back(n);
        if (l == lane.id) break;
      }
      protect(left);
    }
    // The pedestrian comes from the far side (across the oncoming lanes).
    const Vec2 travel = unit(lane.points.back() - lane.points[lane.points.size() - 3]);
    const bool a_far = cross(travel, zebra.a - lane.points.back()) > 0.0;
    const Vec2 far_end = a_far ? zebra.a : zebra.b, near_end = a_far ? zebra.b : zebra.a;
    const double speed = r.uniform(1.4, 1.8);
    const LanePosition on_lane = net_.project(lane.id, Pose2{near_end.x, near_end.y, 0.0});
    const Vec2 conflict = net_.point_at(lane.id, on_lane.station);
    const std::vector<Vec2> path{far_end, near_end, near_end + 2.0 * unit(near_end - far_end)};
    if (van >= 0 && lane.left_neighbour >= 0) {
      // Set off by the van's pace, to reach its lane as it reaches the zebra (as the
      // crossing's by its van): it stops for them and hides them from the ego behind it.
      const LanePosition on_left = net_.project(lane.left_neighbour, Pose2{near_end.x, near_end.y, 0.0});
      const Vec2 van_conflict = net_.point_at(lane.left_neighbour, on_left.station);
      add_event_walker(path, speed, van_conflict, 3.0, false, van, norm(van_conflict - far_end) / speed);
    } else {
      // Without the van, a fixed distance from the ego at 0.95 x the limit.
      const double to_lane = norm(conflict - far_end);
      add_event_walker(path, speed, conflict, 0.95 * lane.speed_limit * to_lane / speed + 5.0);
    }
    describe("high_speed_road: a pedestrian crosses arterial road %d from the far side at intersection %d, in front of "
             "a van in the left lane%s; faster traffic; supporters: %sthe van in the left lane, the RSU",
             lane.road, zebra.intersection, pair ? "; a van and two cars ahead of it turn off before that road" : "",
             pair ? "the van ahead, " : "");
  }

  // ---- background ----

  bool nearest_sidewalk(Vec2 p, int& piece, double& station) const {
    double best = 4.0;
    bool found = false;
    for (const Sidewalk& s : net_.sidewalks()) {
      const auto st = cumulative_length(s.points);
      for (std::size_t i = 0; i + 1 < s.points.size(); ++i) {
        const Vec2 a = s.points[i], dd = s.points[i + 1] - a;
        const double len2 = dot(dd, dd);
        const double u = len2 > 0.0 ? std::clamp(dot(p - a, dd) / len2, 0.0, 1.0) : 0.0;
        const double dist = norm(p - (a + u * dd));
        if (dist < best) {
          best = dist;
          found = true;
          piece = s.id;
          station = st[i] + u * (st[i + 1] - st[i]);
        }
      }
    }
    return found;
  }

  bool clear_of_events(Vec2 p) const {
    for (const auto& [q, radius] : clear_)
      if (norm(p - q) < radius) return false;
    return true;
  }

  void add_background() {
    Rng r = rng_.stream("background");
    const auto& line = sc_.route.polyline;
    if (line.size() < 2) return;
    // Vehicles and bicycles at spawn points near the route, off the protected lanes.
    std::vector<LanePoint> spawns = town_.vehicle_spawn_points(10.0);
    shuffle(spawns, r);
    int vehicles = 0, bicycles = 0;
    std::vector<Vec2> placed;
    for (const LanePoint& p : spawns) {
      if (vehicles >= density_.vehicles && bicycles >= density_.bicycles) break;
      if (std::find(protected_.begin(), protected_.end(), p.lane) != protected_.end()) continue;
      const Vec2 at = net_.point_at(p.lane, p.station);
      if (!clear_of_events(at) || distance_to_polyline(at, line) > density_.vehicle_radius_m) continue;
      if (std::any_of(placed.begin(), placed.end(), [&](Vec2 q) { return norm(q - at) < 9.0; })) continue;
      const Lane& lane = net_.lane(p.lane);
      const bool kerb = lane.right_neighbour < 0;
      if (bicycles < density_.bicycles && kerb && r.bernoulli(0.15)) {
        BicycleSpawn b;
        b.at = p;
        b.speed = 4.0;
        w_.add_bicycle(b);
        ++bicycles;
      } else if (vehicles < density_.vehicles) {
        VehicleSpawn v;
        v.at = p;
        v.speed = 0.6 * lane.speed_limit;
        const bool arterial = lane.road >= 0 && net_.roads()[idx(lane.road)].arterial;
        if (fast_arterials_ && arterial) v.speed_factor = r.uniform(1.0, 1.15);
        w_.add_vehicle(v);
        ++vehicles;
      } else {
        continue;
      }
      placed.push_back(at);
    }
    // Pedestrians on the footways along the route.
    std::vector<SidewalkPoint> points = town_.sidewalk_points(5.0);
    shuffle(points, r);
    int walkers = 0;
    for (const SidewalkPoint& p : points) {
      if (walkers >= density_.pedestrians) break;
      if (!clear_of_events(p.pose.position()) || distance_to_polyline(p.pose.position(), line) > density_.pedestrian_radius_m) continue;
      w_.add_walker({p.sidewalk, p.station, r.bernoulli(0.5) ? 1 : -1, density_.cross_probability, false});
      ++walkers;
    }
  }

  const Town& town_;
  const RoadNetwork& net_;
  Scenario& sc_;
  World& w_;
  TrafficDensity density_;
  Rng rng_;
  std::string error_;
  std::vector<std::pair<Vec2, double>> clear_;
  std::vector<int> protected_;
  bool fast_arterials_ = false;
};

}  // namespace

std::span<const ScenarioInfo> scenario_catalogue() noexcept { return kCatalogue; }

std::string_view to_string(ScenarioKind kind) noexcept { return kCatalogue[static_cast<std::size_t>(kind)].name; }

std::optional<ScenarioKind> scenario_by_name(std::string_view name) noexcept {
  for (const ScenarioInfo& s : kCatalogue)
    if (s.name == name) return s.kind;
  return std::nullopt;
}

TownSpec sil_town_spec() noexcept {
  TownSpec s;
  s.rsu_count = 8;           // every 4-way of the default layout, and one T
  s.midblock_crossings = 6;
  s.parked_truck_share = 0.35;
  return s;
}

int site_count(const Town& town, ScenarioKind kind) { return static_cast<int>(find_sites(town, kind).size()); }

platform::Expected<Scenario, InitError> build_scenario(std::shared_ptr<const Town> town, const RouteSpec& spec,
                                                       const WorldConfig& config, const TrafficDensity& density) {
  if (!town) return platform::unexpected(InitError{"scenario: no town"});
  const std::vector<Site> sites = find_sites(*town, spec.kind);
  if (sites.empty())
    return platform::unexpected(InitError{"scenario " + std::string(to_string(spec.kind)) + ": this town has no site for it"});
  auto world = World::create(town, config, spec.seed);
  if (!world) return platform::unexpected(world.error());
  Scenario sc{spec, {}, std::move(*world), -1, {}, {}, {}};
  const Site& site = sites[idx(((spec.site % static_cast<int>(sites.size())) + static_cast<int>(sites.size())) %
                               static_cast<int>(sites.size()))];
  Builder builder(*town, sc, density, Rng(spec.seed).stream("scenario"));
  if (auto ok = builder.build(spec.kind, site); !ok) return platform::unexpected(ok.error());
  return sc;
}

RouteSpec scenario_route(const Town& town, ScenarioKind kind, std::uint64_t seed) {
  RouteSpec spec;
  spec.name = std::string(to_string(kind));
  spec.kind = kind;
  spec.seed = seed;
  Rng r = Rng(seed).stream("site");
  const int n = std::max(1, site_count(town, kind));
  spec.site = r.integer(0, n - 1);
  return spec;
}

std::vector<RouteSpec> route_suite(const Town& town, std::uint64_t seed, int count) {
  std::vector<RouteSpec> suite;
  const Rng root = Rng(seed).stream("suite");
  std::array<std::vector<int>, kScenarioKindCount> order;
  for (std::size_t k = 0; k < kScenarioKindCount; ++k) {
    const int n = std::max(1, site_count(town, static_cast<ScenarioKind>(k)));
    for (int i = 0; i < n; ++i) order[k].push_back(i);
    Rng r = root.stream("order").stream(k);
    shuffle(order[k], r);
  }
  std::array<std::size_t, kScenarioKindCount> used{};
  for (int i = 0; i < count; ++i) {
    const auto k = static_cast<std::size_t>(i) % kScenarioKindCount;
    RouteSpec spec;
    char name[32];
    std::snprintf(name, sizeof name, "route_%02d", i);
    spec.name = name;
    spec.kind = static_cast<ScenarioKind>(k);
    Rng seeds = root.stream("route").stream(static_cast<std::uint64_t>(i));
    spec.seed = seeds.next();
    spec.site = order[k][used[k]++ % order[k].size()];
    suite.push_back(spec);
  }
  return suite;
}

}  // namespace s2d::sim
