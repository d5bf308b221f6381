#include "s2d/sim_harness/path_corridor.hpp"

#include <algorithm>
#include <cmath>

namespace s2d::sim {

namespace {

// How far past either end of the sampled stretch a body still projects onto it: behind the
// start the path is extended straight (bands that reach behind a road user), beyond the end
// nothing is known.
constexpr double kBehindReach = 30.0;
// How far behind the rear and ahead of the front a return from passing looks for others.
constexpr double kHomeReach = 3.0;

struct Extent {
  double along = 0.0;
  double across = 0.0;
};

// Half extents of a box along and across a unit direction t.
Extent half_extent(const Box3& box, Vec2 axis, Vec2 t) noexcept {
  const double c = std::abs(dot(axis, t)), s = std::abs(cross(t, axis));
  const double hl = 0.5 * box.length, hw = 0.5 * box.width;
  return {hl * c + hw * s, hw * c + hl * s};
}

struct Bounds {
  Vec2 lo, hi;
  [[nodiscard]] bool near(Vec2 p, double margin) const noexcept {
    return p.x >= lo.x - margin && p.x <= hi.x + margin && p.y >= lo.y - margin && p.y <= hi.y + margin;
  }
};

Bounds bounds_of(std::span<const PathSample> path) noexcept {
  Bounds b{path.front().p, path.front().p};
  for (const PathSample& q : path) {
    b.lo = {std::min(b.lo.x, q.p.x), std::min(b.lo.y, q.p.y)};
    b.hi = {std::max(b.hi.x, q.p.x), std::max(b.hi.y, q.p.y)};
  }
  return b;
}

std::size_t nearest_sample(std::span<const PathSample> path, Vec2 c) noexcept {
  std::size_t best = 0;
  double best_d2 = 1e300;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const Vec2 d = c - path[i].p;
    const double d2 = dot(d, d);
    if (d2 < best_d2) {
      best_d2 = d2;
      best = i;
    }
  }
  return best;
}

bool in_corridor(const PathPosition& pos, double half_width) noexcept {
  return pos.on_path && std::abs(pos.lateral) - pos.half_across < half_width;
}

Box3 moved(const Box3& box, Vec2 by) noexcept {
  Box3 b = box;
  b.pose.x += by.x;
  b.pose.y += by.y;
  return b;
}

}  // namespace

namespace {

PathPosition locate(std::span<const PathSample> path, const Box3& box, Vec2 axis) noexcept {
  PathPosition pos;
  if (path.empty()) return pos;
  const std::size_t i = nearest_sample(path, box.pose.position());
  const PathSample& q = path[i];
  const Vec2 d = box.pose.position() - q.p;
  const Vec2 local{dot(d, q.tangent), cross(q.tangent, d)};
  const Extent e = half_extent(box, axis, q.tangent);
  const double spacing = path.size() > 1 ? path[1].s - path[0].s : 1.0;
  pos.s = q.s + local.x;
  pos.lateral = local.y;
  pos.half_along = e.along;
  pos.half_across = e.across;
  pos.on_path = !(i + 1 == path.size() && local.x > spacing) && !(i == 0 && local.x < -kBehindReach);
  return pos;
}

Vec2 axis_of(const Box3& box) noexcept { return {std::cos(box.pose.yaw), std::sin(box.pose.yaw)}; }

}  // namespace

PathPosition locate_on_path(std::span<const PathSample> path, const Box3& box) noexcept {
  return locate(path, box, axis_of(box));
}

Obstruction find_obstruction(std::span<const PathSample> path, std::span<const CorridorBody> bodies,
                             const CorridorQuery& q) noexcept {
  Obstruction best;
  if (path.size() < 2) return best;
  const Bounds bounds = bounds_of(path);
  const auto consider = [&](const CorridorBody& b, double gap, double along, bool predicted, const PathPosition& at) {
    if (gap >= best.gap) return;
    best = {true, gap, along, b.id, b.cls, predicted, at.lateral, at.half_across};
  };
  for (const CorridorBody& b : bodies) {
    if (b.id == q.self_id) continue;
    const Vec2 c = b.box.pose.position();
    const double body_speed = norm(b.velocity);
    const double reach = b.predict ? q.horizon_s * body_speed : 0.0;
    if (!bounds.near(c, q.half_width + 0.5 * (b.box.length + b.box.width) + reach)) continue;
    const Vec2 axis = axis_of(b.box);
    const PathPosition now = locate(path, b.box, axis);
    if (now.s > 0.0 && in_corridor(now, q.half_width)) {
      const Vec2 tangent = path[nearest_sample(path, c)].tangent;
      consider(b, std::max(0.0, now.s - now.half_along - q.front_offset), dot(b.velocity, tangent), false, now);
      continue;
    }
    if (!b.predict || body_speed < 0.2) continue;
    for (double t = q.step_s; t <= q.horizon_s + 1e-9; t += q.step_s) {
      const PathPosition then = locate(path, moved(b.box, t * b.velocity), axis);
      if (!(then.s > 0.0 && in_corridor(then, q.half_width))) continue;
      const double gap = then.s - then.half_along - q.front_offset;
      // Past the point before it gets there, with a margin: no conflict.
      const double clear_s = (gap + q.own_length + 2.0 * then.half_along) / std::max(q.speed, 1e-3);
      if (q.speed > 0.5 && clear_s + q.pass_margin_s < t) break;
      consider(b, std::max(0.0, gap), 0.0, true, now);
      break;
    }
  }
  return best;
}

bool band_clear(std::span<const PathSample> path, std::span<const CorridorBody> bodies, double lateral_lo,
                double lateral_hi, double s_from, double s_to, std::uint32_t self_id, std::uint32_t ignore_id) noexcept {
  if (path.size() < 2) return true;
  const Bounds bounds = bounds_of(path);
  const double margin = std::max(std::abs(lateral_lo), std::abs(lateral_hi)) + kBehindReach;
  for (const CorridorBody& b : bodies) {
    if (b.id == self_id || b.id == ignore_id) continue;
    if (!bounds.near(b.box.pose.position(), margin)) continue;
    const PathPosition pos = locate(path, b.box, axis_of(b.box));
    if (!pos.on_path) continue;
    const bool along = pos.s + pos.half_along >= s_from && pos.s - pos.half_along <= s_to;
    const bool across = pos.lateral + pos.half_across >= lateral_lo && pos.lateral - pos.half_across <= lateral_hi;
    if (along && across) return false;
  }
  return true;
}

bool home_lane_free(std::span<const PathSample> path, std::span<const CorridorBody> bodies, double to_home,
                    double half_width, double length, std::uint32_t self_id, std::uint32_t passed_id) noexcept {
  return band_clear(path, bodies, to_home - half_width - 0.3, to_home + half_width + 0.3, -(0.5 * length + kHomeReach),
                    0.5 * length + kHomeReach, self_id, passed_id);
}

bool room_to_follow(const Obstruction& ahead, IdmParams idm, double speed, std::uint32_t passed_id) noexcept {
  if (!ahead.found || ahead.predicted || ahead.id == passed_id) return true;
  idm.desired_speed = std::max(speed, 0.5);  // the braking term alone
  return idm_acceleration(idm, speed, ahead.gap, ahead.speed_along) > -idm.comfort_decel;
}

bool held_up(const Obstruction& ahead, double speed) noexcept {
  return speed < kHeldSpeed && ahead.found && !ahead.predicted && ahead.gap < kHeldGap;
}

double time_to_clear(const Obstruction& ahead, const IdmParams& idm, double speed, double distance) noexcept {
  const double own = time_to_cover(distance, speed, idm.max_accel, idm.desired_speed);
  if (!ahead.found || ahead.predicted || ahead.cls == ActorClass::kPedestrian) return own;
  const double v = std::max(ahead.speed_along, 0.0);
  const double ahead_to_go = distance + idm.min_gap + v * idm.time_headway - ahead.gap;
  if (ahead_to_go <= 0.0) return own;
  if (v <= 0.0) return std::numeric_limits<double>::infinity();
  return std::max(own, ahead_to_go / v);
}

OvertakePlan plan_overtake(const Obstruction& bicycle, const OvertakeRequest& r) noexcept {
  OvertakePlan plan;
  const double relative = r.free_speed - std::max(bicycle.speed_along, 0.0);
  if (relative < 1.5) return plan;
  // From behind it to 4 m ahead of it, with 4 m to spare before pulling out.
  const double pass_length = bicycle.gap + 2.0 + r.own_length + 8.0;
  const double pass_time = pass_length / relative;
  const double travel = pass_time * r.free_speed;
  if (travel + 5.0 > r.lane_remaining) return plan;
  const double hw = r.own_half_width;
  if (r.has_left_neighbour) {
    plan.offset = r.lane_width;
    plan.band_lo = plan.offset - hw - 0.3;
    plan.band_hi = plan.offset + hw + 0.3;
    plan.s_from = -25.0;
    plan.s_to = travel + 10.0;
  } else {
    plan.offset = bicycle.lateral + bicycle.half_across + r.clearance + hw;
    if (plan.offset > 0.5 * r.lane_width) return plan;
    plan.band_lo = plan.offset - hw - 0.3;
    plan.band_hi = plan.offset + hw + 0.5;
    plan.s_from = 0.0;
    plan.s_to = travel + r.oncoming_speed * pass_time + 10.0;
  }
  plan.feasible = true;
  return plan;
}

void sample_lane_path(const RoadNetwork& net, std::span<const int> lanes, double station, double lateral, double length,
                      double spacing, std::vector<PathSample>& out) {
  // Walks the lanes' own samples forward instead of searching for every station: this runs
  // for every road user every step.
  out.clear();
  std::size_t k = 0, i = 0;
  double st = std::max(station, 0.0);
  for (double s = 0.0; s <= length + 1e-9; s += spacing, st += spacing) {
    while (k < lanes.size() && st > net.lane(lanes[k]).length()) {
      st -= net.lane(lanes[k]).length();
      ++k;
      i = 0;
    }
    if (k >= lanes.size()) break;
    const Lane& lane = net.lane(lanes[k]);
    const auto& at = lane.stations;
    while (i + 2 < at.size() && at[i + 1] < st) ++i;
    const Vec2 d = lane.points[i + 1] - lane.points[i];
    const double len = at[i + 1] - at[i];
    const double u = len > 0.0 ? std::clamp((st - at[i]) / len, 0.0, 1.0) : 0.0;
    const Vec2 t = len > 0.0 ? (1.0 / len) * d : Vec2{1.0, 0.0};
    out.push_back({lane.points[i] + u * d + lateral * Vec2{-t.y, t.x}, t, s});
  }
}

}  // namespace s2d::sim
