#include "s2d/sim_harness/expert.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

namespace s2d::sim {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kCycle = 0.1;          // the expert decides every runtime cycle
constexpr double kGravity = 9.80665;
constexpr double kPedestrianGap = 4.0;  // IDM standstill gap kept to people, metres
constexpr double kEndOverrun = 10.0;    // the plan runs on this far past the route's end
constexpr double kPathBehind = 4.0;     // the planned path starts this far behind the footprint centre
constexpr double kZebraMargin = 1.0;    // waiting short of a zebra, the front stays this far off it
constexpr double kZebraLookahead = 40.0;  // m: zebras this far ahead of the front are watched
constexpr double kZebraClearMargin_s = 1.0;  // clear of a zebra this long before a walker gets there
constexpr double kSlowLeader = 2.5;     // m/s: a leader this slow may stop beyond the next zebra
constexpr double kLeaderStopDecel = 3.0;  // m/s^2: how it is assumed to come to rest

std::size_t idx(int i) noexcept { return static_cast<std::size_t>(i); }
Vec2 left_of(Vec2 d) noexcept { return {-d.y, d.x}; }

// Where the route crosses the zebra's line between its ends: the route arc length there, the
// sine of the angle between them and the place on the zebra; nothing if it does not.
struct RouteCrossing {
  double s = 0.0;
  double sine = 1.0;
  double along = 0.0;  // on the zebra
};
std::optional<RouteCrossing> route_crossing(const RouteTrack& t, const ZebraAxis& z) noexcept {
  const auto& line = t.route.polyline;
  for (std::size_t i = 0; i + 1 < line.size(); ++i) {
    const double yp = z.across(line[i]), yq = z.across(line[i + 1]);
    const double len = t.cumulative[i + 1] - t.cumulative[i];
    if ((yp > 0.0) == (yq > 0.0) || len <= 0.0) continue;
    const double u = yp / (yp - yq);
    const double along = z.along(line[i] + u * (line[i + 1] - line[i]));
    if (along < 0.0 || along > z.length) continue;
    return RouteCrossing{t.cumulative[i] + u * len, std::abs(cross(z.u, (1.0 / len) * (line[i + 1] - line[i]))), along};
  }
  return std::nullopt;
}

std::size_t route_lane_at(const RouteTrack& t, double s) noexcept {
  const auto it = std::upper_bound(t.lane_start.begin(), t.lane_start.end(), s);
  return it == t.lane_start.begin() ? 0 : static_cast<std::size_t>(it - t.lane_start.begin()) - 1;
}

}  // namespace

std::string_view to_string(ExpertReason reason) noexcept {
  switch (reason) {
    case ExpertReason::kCruise: return "cruise";
    case ExpertReason::kFollow: return "follow";
    case ExpertReason::kYield: return "yield";
    case ExpertReason::kPedestrian: return "pedestrian";
    case ExpertReason::kOvertake: return "overtake";
    case ExpertReason::kBlockedBox: return "blocked_box";
    case ExpertReason::kZebraClear: return "zebra_clear";
    case ExpertReason::kRouteEnd: return "route_end";
  }
  return "unknown";
}

Expert::Expert(const World& world, int agent, ExpertConfig config, const Rng& noise)
    : agent_(agent), config_(config), noise_(noise.stream("expert/noise")) {
  // The sparse plan, as the leaderboard hands agents their route: every turning connector's
  // start and end (a change of road option), a point every target_spacing metres between,
  // and the route's end.
  const RouteTrack& t = world.agent(agent).track;
  const RoadNetwork& net = world.network();
  for (std::size_t k = 0; k < t.route.lanes.size(); ++k) {
    const Lane& lane = net.lane(t.route.lanes[k]);
    if (lane.movement != Movement::kLeft && lane.movement != Movement::kRight) continue;
    targets_.push_back(t.lane_start[k]);
    targets_.push_back(t.lane_start[k] + lane.length());
  }
  for (double s = config_.target_spacing_m; s < t.route.length; s += config_.target_spacing_m) targets_.push_back(s);
  targets_.push_back(t.route.length);
  std::sort(targets_.begin(), targets_.end());
  // Points closer than 10 m to the one before add nothing a learner could use.
  std::vector<double> kept;
  for (double s : targets_)
    if (s > 0.0 && (kept.empty() || s - kept.back() > 10.0 || s == t.route.length)) kept.push_back(s);
  targets_ = std::move(kept);

  for (const Crossing& c : net.crossings()) {
    const auto at = route_crossing(t, axis_of(c));
    if (!at) continue;
    const double half = 0.5 * c.width / std::max(at->sine, 0.3);
    zebras_.push_back({at->s - half, at->s + half, c.id, at->along});
  }
  std::sort(zebras_.begin(), zebras_.end(), [](const ZebraSpan& a, const ZebraSpan& b) { return a.from < b.from; });
}

// ---- path and speed ------------------------------------------------------------------------

void Expert::build_path(const World& world, const Agent& me) {
  (void)world;
  const RouteTrack& t = me.track;
  const double v = me.state.speed_m_s;
  const double length = std::max(50.0, 4.0 * v + 35.0);
  const double ramp = std::max(10.0, 2.5 * v);
  const Vec2 end = t.route.polyline.back();
  const double end_heading = t.heading_at(t.route.length);
  const Vec2 start = t.route.polyline.front();
  const double start_heading = t.heading_at(0.0);
  path_.clear();
  for (double s = -kPathBehind; s <= length + 1e-9; s += 1.0) {
    const double rs = t.progress + s;
    Vec2 p;
    double h;
    if (rs < 0.0) {
      h = start_heading;
      p = start + rs * Vec2{std::cos(h), std::sin(h)};
    } else if (rs <= t.route.length) {
      p = t.point_at(rs);
      h = t.heading_at(rs);
    } else {
      h = end_heading;
      p = end + (rs - t.route.length) * Vec2{std::cos(h), std::sin(h)};
    }
    const Vec2 tangent{std::cos(h), std::sin(h)};
    const double offset = lateral_ + (lateral_target_ - lateral_) * std::clamp(s / ramp, 0.0, 1.0);
    path_.push_back({p + offset * left_of(tangent), tangent, s});
  }
}

double Expert::speed_limit_at(const World& world, const Agent& me, double route_s) const {
  const RouteTrack& t = me.track;
  const std::size_t k = std::min(route_lane_at(t, route_s), t.route.lanes.size() - 1);
  return world.network().lane(t.route.lanes[k]).speed_limit;
}

void Expert::build_speed_profile(const World& world, const Agent& me) {
  speed_cap_.assign(path_.size(), kInf);
  for (std::size_t i = 0; i < path_.size(); ++i) {
    const std::size_t a = i >= 2 ? i - 2 : 0, b = std::min(i + 2, path_.size() - 1);
    const double turn = std::abs(wrap_angle(path_[b].heading() - path_[a].heading()));
    const double curvature = b > a ? turn / (path_[b].s - path_[a].s) : 0.0;
    const double curve_cap = std::sqrt(config_.max_lateral_accel / std::max(curvature, 1e-4));
    speed_cap_[i] = std::min(speed_limit_at(world, me, me.track.progress + path_[i].s), curve_cap);
  }
}

double Expert::allowed_speed(double front) const noexcept {
  double v = kInf;
  for (std::size_t i = 0; i < path_.size(); ++i) {
    const double ahead = std::max(0.0, path_[i].s - front);
    v = std::min(v, std::sqrt(speed_cap_[i] * speed_cap_[i] + 2.0 * config_.advisory_decel * ahead));
  }
  return v;
}

Vec2 Expert::path_point(double s) const noexcept {
  if (path_.empty()) return {};
  const double from = s - path_.front().s;
  if (from <= 0.0) return path_.front().p + from * path_.front().tangent;
  const auto i = static_cast<std::size_t>(from);  // samples are 1 m apart
  if (i + 1 >= path_.size()) return path_.back().p + (s - path_.back().s) * path_.back().tangent;
  const double u = s - path_[i].s;
  return path_[i].p + u * (path_[i + 1].p - path_[i].p);
}

double Expert::path_curvature(double s) const noexcept {
  if (path_.size() < 5) return 0.0;
  const double from = std::clamp(s - path_.front().s, 2.0, static_cast<double>(path_.size() - 3));
  const auto i = static_cast<std::size_t>(from);
  const double turn = wrap_angle(path_[i + 2].heading() - path_[i - 2].heading());
  return turn / (path_[i + 2].s - path_[i - 2].s);
}

double Expert::steer_for(const Agent& me) const noexcept {
  const VehicleParams& vp = me.params;
  const double v = std::max(me.state.speed_m_s, 2.0);
  const Pose2& rear = me.state.pose;
  // The rear axle against the path: its projection on the nearest sample's tangent.
  std::size_t best = 0;
  double best_d2 = 1e300;
  for (std::size_t i = 0; i < path_.size() && i < 12; ++i) {
    const Vec2 d = rear.position() - path_[i].p;
    if (dot(d, d) < best_d2) {
      best_d2 = dot(d, d);
      best = i;
    }
  }
  const PathSample& q = path_[best];
  const Vec2 d = rear.position() - q.p;
  const double s_rear = q.s + dot(d, q.tangent);
  const double lateral = cross(q.tangent, d);
  const double heading_error = wrap_angle(rear.yaw - q.heading());
  const double feedforward = std::atan(vp.wheelbase_m * path_curvature(s_rear + v * config_.preview_s));
  const double w = config_.steer_omega;
  const double k_lateral = vp.wheelbase_m * w * w / (v * v);
  const double k_heading = 2.0 * config_.steer_damping * w * vp.wheelbase_m / v;
  const double delta = feedforward - k_lateral * lateral - k_heading * heading_error;
  return std::clamp(delta / vp.max_steer_rad, -1.0, 1.0);
}

double Expert::plan_accel(double speed, double front, double leader_s, double leader_speed, bool pedestrian,
                          double stop_s) const noexcept {
  IdmParams p = config_.idm;
  p.desired_speed = std::max(allowed_speed(front), 0.3);
  double a = idm_acceleration(p, speed, kInf, 0.0);
  if (std::isfinite(leader_s)) {
    IdmParams q = p;
    if (pedestrian) q.min_gap = kPedestrianGap;
    a = std::min(a, idm_acceleration(q, speed, std::max(leader_s - front, 0.0), leader_speed));
  }
  if (std::isfinite(stop_s)) a = std::min(a, idm_acceleration(p, speed, std::max(stop_s - front, 0.0) + p.min_gap - 0.5, 0.0));
  return a;
}

// ---- decisions -----------------------------------------------------------------------------

// long_path_: its route's centre line from where it is, `length` metres on (no further than
// the route's end), a sample every `spacing` metres.
void Expert::sample_route_ahead(const RouteTrack& t, double length, double spacing) {
  long_path_.clear();
  for (double s = 0.0; s <= length && t.progress + s <= t.route.length; s += spacing) {
    const double h = t.heading_at(t.progress + s);
    long_path_.push_back({t.point_at(t.progress + s), {std::cos(h), std::sin(h)}, s});
  }
}

// room_to_follow on its route, as far ahead as its path goes: the lane it moves back to.
bool Expert::room_to_follow_on_route(const World& world, const Agent& me, const CorridorQuery& query) {
  sample_route_ahead(me.track, path_.back().s, 1.0);
  return room_to_follow(find_obstruction(long_path_, world.bodies(), query), config_.idm, me.state.speed_m_s,
                        static_cast<std::uint32_t>(overtaking_));
}

void Expert::update_overtaking(const World& world, const Agent& me, const Obstruction& leader, const CorridorQuery& query) {
  const double hw = 0.5 * me.params.width_m, half_length = 0.5 * me.params.length_m;
  if (overtaking_ >= 0) {
    const CorridorBody* passed = nullptr;
    for (const CorridorBody& b : world.bodies())
      if (b.id == static_cast<std::uint32_t>(overtaking_)) passed = &b;
    const PathPosition pos = passed ? locate_on_path(path_, passed->box) : PathPosition{};
    const bool passed_it = !passed || pos.s + pos.half_along < -half_length - 4.0;
    const bool still_ahead = !passed_it && pos.s - pos.half_along > half_length;
    const bool way_closed = still_ahead && !band_clear(path_, world.bodies(), lateral_target_ - hw - 0.2,
                                                       lateral_target_ + hw + 0.3, 0.0, path_.back().s, me.track_id,
                                                       static_cast<std::uint32_t>(overtaking_));
    if ((passed_it || way_closed) &&
        home_lane_free(path_, world.bodies(), -lateral_, hw, me.params.length_m, me.track_id,
                       static_cast<std::uint32_t>(overtaking_)) &&
        room_to_follow_on_route(world, me, query)) {
      overtaking_ = -1;
      lateral_target_ = 0.0;
    }
    return;
  }
  if (!config_.overtake_bicycles || !leader.found || leader.cls != ActorClass::kBicycle || leader.predicted || leader.gap > 25.0) {
    return;
  }
  const RouteTrack& t = me.track;
  const RoadNetwork& net = world.network();
  const double front = t.progress + half_length;
  const std::size_t k = std::min(route_lane_at(t, front), t.route.lanes.size() - 1);
  const Lane& lane = net.lane(t.route.lanes[k]);
  if (lane.is_connector()) return;
  OvertakeRequest request;
  request.own_half_width = hw;
  request.own_length = me.params.length_m;
  request.free_speed = allowed_speed(half_length);
  request.lane_width = lane.width;
  request.has_left_neighbour = lane.left_neighbour >= 0;
  request.lane_remaining = t.lane_start[k] + lane.length() - front;
  request.clearance = config_.overtake_clearance;
  request.oncoming_speed = config_.oncoming_speed;
  const OvertakePlan plan = plan_overtake(leader, request);
  if (!plan.feasible) return;
  sample_route_ahead(t, plan.s_to + 5.0, 2.0);
  if (long_path_.empty() || long_path_.back().s < plan.s_to) return;
  if (!band_clear(long_path_, world.bodies(), plan.band_lo, plan.band_hi, plan.s_from, plan.s_to, me.track_id, leader.id)) return;
  overtaking_ = static_cast<std::int32_t>(leader.id);
  lateral_target_ = plan.offset;
}

double Expert::box_stop(const World& world, const Agent& me, const Obstruction& leader) const {
  if (!leader.found || leader.speed_along > 1.0) return kInf;
  const RouteTrack& t = me.track;
  const RoadNetwork& net = world.network();
  const double front = t.progress + 0.5 * me.params.length_m;
  for (std::size_t k = t.lane_index; k < t.route.lanes.size(); ++k) {
    const Lane& lane = net.lane(t.route.lanes[k]);
    if (!lane.is_connector()) continue;
    const double to_entry = t.lane_start[k] - front;
    if (to_entry <= 0.0 || to_entry > 40.0) return kInf;
    // Committed once it cannot stop at the stop line in comfort: braking for the box after
    // that stood the ego on the zebra before it, where a walker walked into it
    // (high_speed_road 96).
    const double to_line = to_entry - world.arbiter().params().stop_line_setback;
    if (stopping_decel(me.state.speed_m_s, to_line) > world.arbiter().params().commit_decel) return kInf;
    if (leader.gap < to_entry || leader.gap > to_entry + lane.length() + me.params.length_m + 1.0) return kInf;
    return std::max(0.0, to_line);
  }
  return kInf;
}

// Metres from the front to where it waits short of a zebra ahead while someone crossing
// there is yet to pass its part of it and it would not be clear of the zebra before they get
// there, or the road user it follows stops too close beyond the zebra for its body to clear
// it. Walkers on their way keep walking and walk into a car standing on their way: waiting
// only for a car ahead that stops just beyond (dense_intersection seed 26) left the ego
// following a slow car onto the zebra as a walker reached its lane (route_13 of the seed-4
// suite); waiting for everyone on the zebra kept it standing while walkers streamed across
// from the far kerb (high_speed_road 82). Infinite when it need not wait, or cannot stop in
// comfort (then the corridor's pedestrian rule is what stops it).
double Expert::zebra_stop(const World& world, const Agent& me, const Obstruction& leader) const {
  const double front = me.track.progress + 0.5 * me.params.length_m;
  const double leader_rear = rest_of_slow_leader(front, leader);
  for (const ZebraSpan& z : zebras_) {
    if (z.from <= front) continue;  // passed, or already on it: clear it
    const double to_zebra = z.from - front;
    if (to_zebra > kZebraLookahead) return kInf;
    const double arrival = world.walker_arrival_s(z.crossing, z.along, 0.5 * me.params.width_m);
    if (!std::isfinite(arrival)) continue;
    const bool no_room = z.from < leader_rear && leader_rear - z.to < me.params.length_m + config_.idm.min_gap;
    const double clear_after = to_zebra + (z.to - z.from) + me.params.length_m;
    if (!no_room && arrival > time_to_clear(leader, config_.idm, me.state.speed_m_s, clear_after) + kZebraClearMargin_s) continue;
    if (stopping_decel(me.state.speed_m_s, to_zebra) > world.arbiter().params().commit_decel) return kInf;
    return std::max(0.0, to_zebra - kZebraMargin);
  }
  return kInf;
}

// Where the back of a slow road user it follows comes to rest, if it is slowing to a stop
// (waiting for it to stand, below 1 m/s as box_stop does, found the ego already on the
// zebra: dense_intersection seed 26); -infinity when there is none.
double Expert::rest_of_slow_leader(double front, const Obstruction& leader) const {
  if (!leader.found || leader.predicted || leader.cls == ActorClass::kPedestrian) return -kInf;
  if (leader.speed_along > kSlowLeader) return -kInf;
  const double v_leader = std::max(leader.speed_along, 0.0);
  return front + leader.gap + v_leader * v_leader / (2.0 * kLeaderStopDecel);
}

VehicleControl Expert::pursue(const Agent& me, double accel) const {
  const VehicleParams& vp = me.params;
  const double v = me.state.speed_m_s;
  VehicleControl c;
  c.steer = steer_for(me);
  // Longitudinal: the demanded acceleration plus what rolling and drag take away.
  const double resistance = vp.rolling_resistance * kGravity + vp.drag_per_metre() * v * v;
  const double drive = accel + resistance;
  if (drive >= 0.0) {
    c.throttle = std::clamp(drive / vp.max_accel_m_s2, 0.0, 1.0);
  } else {
    c.brake = std::clamp(-drive / vp.max_brake_decel_m_s2, 0.0, 1.0);
  }
  if (v < 0.2 && accel < 0.2) {  // hold at a standstill
    c.throttle = 0.0;
    c.brake = std::max(c.brake, 0.4);
  }
  return c;
}

void Expert::add_noise(VehicleControl& c, double dt) {
  const ControlNoise& n = config_.noise;
  const double decay = dt / n.correlation_s, spread = std::sqrt(2.0 * dt / n.correlation_s);
  noise_steer_ += -noise_steer_ * decay + n.steer_sigma * spread * noise_.normal();
  noise_accel_ += -noise_accel_ * decay + n.accel_sigma * spread * noise_.normal();
  c.steer = std::clamp(c.steer + noise_steer_, -1.0, 1.0);
  if (c.brake > 0.0) {
    c.brake = std::clamp(c.brake - noise_accel_, 0.0, 1.0);
  } else {
    c.throttle = std::clamp(c.throttle + noise_accel_, 0.0, 1.0);
  }
}

ExpertOutput Expert::drive(const World& world) {
  const Agent& me = world.agent(agent_);
  const double v = me.state.speed_m_s;
  const double half_length = 0.5 * me.params.length_m;
  lateral_ += std::clamp(lateral_target_ - lateral_, -config_.lateral_speed * kCycle, config_.lateral_speed * kCycle);
  build_path(world, me);
  build_speed_profile(world, me);

  CorridorQuery q;
  q.self_id = me.track_id;
  q.half_width = 0.5 * me.params.width_m + config_.corridor_margin;
  q.front_offset = half_length;
  q.speed = v;
  q.own_length = me.params.length_m;
  q.horizon_s = config_.horizon_s;
  const Obstruction leader = find_obstruction(path_, world.bodies(), q);
  update_overtaking(world, me, leader, q);

  // What stops it: the right of way, a blocked box, the end of the plan past the route.
  const RightOfWay& rw = world.right_of_way(agent_);
  const double yield_s = rw.yield ? half_length + rw.stop_distance : kInf;
  const double box = box_stop(world, me, leader);
  const double box_s = std::isfinite(box) ? half_length + box : kInf;
  const double zebra = zebra_stop(world, me, leader);
  const double zebra_s = std::isfinite(zebra) ? half_length + zebra : kInf;
  const double end_s = me.track.remaining() + kEndOverrun;
  const double stop_s = std::min({yield_s, box_s, zebra_s, end_s});
  const double leader_s = leader.found ? half_length + leader.gap : kInf;
  const bool pedestrian = leader.found && leader.cls == ActorClass::kPedestrian;
  const double lead_speed = leader.found ? leader.speed_along : 0.0;

  ExpertOutput out;
  out.acceleration = plan_accel(v, half_length, leader_s, lead_speed, pedestrian, stop_s);
  out.held_short = held_up(leader, v) || std::isfinite(box);
  // Why: whichever constraint gives the lowest acceleration.
  const double free = plan_accel(v, half_length, kInf, 0.0, false, end_s);
  const double with_leader = plan_accel(v, half_length, leader_s, lead_speed, pedestrian, end_s);
  if (out.acceleration < free - 1e-9) {
    if (with_leader <= out.acceleration + 1e-9 && leader.found) {
      out.reason = pedestrian ? ExpertReason::kPedestrian : ExpertReason::kFollow;
      out.obstruction = leader.id;
    } else if (stop_s == yield_s) {
      out.reason = ExpertReason::kYield;
      out.obstruction = rw.blocker;
    } else if (stop_s == box_s) {
      out.reason = ExpertReason::kBlockedBox;
    } else if (stop_s == zebra_s) {
      out.reason = ExpertReason::kZebraClear;
    } else {
      out.reason = ExpertReason::kRouteEnd;
    }
  }
  if (out.reason == ExpertReason::kCruise && overtaking_ >= 0) out.reason = ExpertReason::kOvertake;

  // The plan: the same rules rolled out 5 s at 0.1 s, the leader moving on at its speed.
  double pos = 0.0, speed = v;
  const Pose2 ego = centre_pose(me.params, me.state);
  for (int k = 1; k <= 50; ++k) {
    const double t = k * kCycle;
    const double lead_at = leader_s + (leader.predicted ? 0.0 : std::max(lead_speed, 0.0) * t);
    const double a = plan_accel(speed, pos + half_length, lead_at, lead_speed, pedestrian, stop_s);
    speed = std::max(0.0, speed + a * kCycle);
    pos += speed * kCycle;
    if (k == 5) out.planned_speed = speed;
    if (k % 5 == 0) {
      const std::size_t j = idx(k / 5 - 1);
      out.waypoints_world[j] = path_point(pos);
      out.waypoints[j] = ego.to_local(out.waypoints_world[j]);
    }
  }
  const RouteTrack& t = me.track;
  double target = t.route.length;
  for (double s : targets_)
    if (s > t.progress + config_.target_min_distance_m) {
      target = s;
      break;
    }
  out.target_point_world = t.point_at(target);
  out.target_point = ego.to_local(out.target_point_world);
  out.planned_path.reserve(path_.size());
  for (const PathSample& p : path_) out.planned_path.push_back(p.p);

  out.control = pursue(me, out.acceleration);
  if (config_.noise.enabled) add_noise(out.control, kCycle);
  return out;
}

}  // namespace s2d::sim
