#include "s2d/sim_harness/right_of_way.hpp"

#include <algorithm>
#include <cmath>

#include "s2d/sim_harness/traffic_models.hpp"

namespace s2d::sim {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::size_t idx(int i) noexcept { return static_cast<std::size_t>(i); }

// The stations of `a` whose points come within `reach` of b's centre line: [first, last].
bool zone_on(const Lane& a, const Lane& b, double reach, double& in, double& out) {
  in = kInf;
  out = -kInf;
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    if (distance_to_polyline(a.points[i], b.points) < reach) {
      in = std::min(in, a.stations[i]);
      out = std::max(out, a.stations[i]);
    }
  }
  return in <= out;
}

}  // namespace

ConflictMap ConflictMap::build(const RoadNetwork& net, double reach) {
  ConflictMap m;
  m.zones_.resize(net.lanes().size());
  for (const Lane& a : net.lanes()) {
    for (int other : a.conflicts) {
      const Lane& b = net.lane(other);
      ConflictZone z;
      z.other = other;
      // Merging connectors meet only at their common end: the zone is their last stretch.
      if (!zone_on(a, b, reach, z.in, z.out)) z.in = z.out = a.length();
      if (!zone_on(b, a, reach, z.other_in, z.other_out)) z.other_in = z.other_out = b.length();
      m.zones_[idx(a.id)].push_back(z);
    }
  }
  return m;
}

std::span<const ConflictZone> ConflictMap::zones(int connector) const noexcept {
  if (connector < 0 || idx(connector) >= zones_.size()) return {};
  return zones_[idx(connector)];
}

RightOfWayArbiter::RightOfWayArbiter(const RoadNetwork& net, RightOfWayParams params)
    : net_(&net), params_(params), map_(ConflictMap::build(net)), on_connector_(net.lanes().size()) {}

bool RightOfWayArbiter::committed(const Participant& p) const noexcept {
  if (p.connector < 0) return false;
  return p.to_entry <= 0.0 || stopping_decel(p.speed, p.to_entry) > params_.commit_decel;
}

bool RightOfWayArbiter::has_priority(const Participant& q, double dq, const Participant& p, double dp) const noexcept {
  const bool cq = committed(q), cp = committed(p);
  if (cq != cp) return cq;
  if (cq) return dq < dp || (dq == dp && q.id < p.id);
  return q.arrival_s < p.arrival_s || (q.arrival_s == p.arrival_s && q.id < p.id);
}

void RightOfWayArbiter::decide(std::span<const Participant> ps, std::span<RightOfWay> out) {
  for (int c : used_) on_connector_[idx(c)].clear();
  used_.clear();
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const int c = ps[i].connector;
    if (c < 0 || idx(c) >= on_connector_.size()) continue;
    if (on_connector_[idx(c)].empty()) used_.push_back(c);
    on_connector_[idx(c)].push_back(static_cast<std::uint32_t>(i));
  }
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Participant& p = ps[i];
    RightOfWay& decision = out[i];
    decision = {};
    if (p.connector < 0 || idx(p.connector) >= on_connector_.size()) continue;
    decision.committed = committed(p);
    const double top_speed = net_->lane(p.connector).speed_limit;
    double first_zone = kInf;  // front bumper to the nearest conflict zone still ahead
    for (const ConflictZone& z : map_.zones(p.connector)) {
      const double dp = p.to_entry + z.in;
      if (p.to_entry + z.out + p.length < 0.0) continue;  // already through this zone
      if (dp > 0.0) first_zone = std::min(first_zone, dp);
      if (dp <= 0.0) continue;  // inside it: the way out is forward
      for (std::uint32_t k : on_connector_[idx(z.other)]) {
        const Participant& q = ps[k];
        const double dq = q.to_entry + z.other_in;
        if (q.to_entry + z.other_out + q.length < 0.0) continue;  // through it
        if (q.held_short && !committed(q)) continue;               // not taking its turn now
        if (!has_priority(q, dq, p, dp)) continue;
        if (decision.committed && p.waiting_s > params_.deadlock_patience_s && q.speed < 0.3) continue;
        const double their_arrival = dq <= 0.0 ? 0.0
                                     : q.speed > 1.0 ? dq / q.speed
                                                     : time_to_cover(dq, q.speed, params_.start_accel,
                                                                     net_->lane(q.connector).speed_limit);
        const double our_clearing = time_to_cover(p.to_entry + z.out + p.length, p.speed, params_.start_accel, top_speed);
        if (accepts_gap(GapAcceptance{params_.critical_gap_s}, our_clearing, their_arrival)) continue;
        double stop = decision.committed ? dp - params_.zone_margin : p.to_entry - params_.stop_line_setback;
        if (stop < 0.0) stop = std::max(0.0, dp - params_.zone_margin);
        if (stop < decision.stop_distance) {
          decision.stop_distance = stop;
          decision.blocker = q.id;
        }
        decision.yield = true;
      }
    }
    // Creep: after waiting a while, edge up from the stop line to the lane end.
    if (decision.yield && !decision.committed && p.waiting_s > params_.creep_after_s && !p.zebra_busy) {
      const double creep_to = std::min(first_zone - params_.zone_margin, p.to_entry - 0.5);
      decision.stop_distance = std::max(decision.stop_distance, creep_to);
    }
  }
}

}  // namespace s2d::sim
