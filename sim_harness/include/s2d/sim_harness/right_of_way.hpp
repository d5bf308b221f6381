#pragma once
// Who goes first at an unsignalised intersection. The network says which connector lanes
// conflict; this turns that into conflict zones (the stretch of each connector that comes
// within reach of the other) and, every step, into a decision per road user: go, or stop at
// a given distance.
//
// The rule, deterministic and free of deadlock by construction:
//  1. Committed first: a road user already on its connector, or too close to stop before it
//     at `commit_decel`, keeps going; others yield to it. Between two committed ones, the
//     one nearer to (or inside) its conflict zone goes first.
//  2. Otherwise first come, first served: each road user gets an arrival stamp when it comes
//     within `approach_distance` of its connector (the time it would reach the connector at
//     its speed then, at least 3 m/s); the earlier stamp has priority, ties go to the lower
//     track id. This is a strict total order, so the "waits for" relation among road users
//     that are not committed has no cycle. Right-before-left is deliberately not used: at a
//     4-way where all four arms are occupied it is cyclic (everyone has someone on the right),
//     the classic deadlock of that rule. A road user held short of its connector by what is
//     ahead in its own way (`held_short`: a stopped car in front, no room beyond the box)
//     cannot take its turn, so it holds nobody to it: the others go by it, as drivers wave
//     the rest through while they wait for room, and it keeps its stamp for when it can go.
//     Otherwise one car waiting for its exit, and the queue behind it, stopped every arm of
//     a dense 4-way with the box empty (route_23 of the seed-3 suite).
//  3. Gap acceptance: a road user without priority still goes when the one with priority will
//     reach its zone later than our own clearing time plus a critical gap.
//  4. A yielding road user stops at the stop line (ahead of the zebra at the lane end); after
//     `creep_after_s` of waiting it creeps up to the lane end (over the zebra, not into the
//     intersection, so creeping never makes it committed), as drivers edge forward to see,
//     but not while a walker on that zebra is in, or walking towards, its lane's part of it:
//     walkers on a zebra keep to their line, and a car edging onto it stood in their way
//     (seed 2's route_09).
//  5. Inside the intersection (committed), yielding to another committed road user is given up
//     after `deadlock_patience_s` standing still while that one stands still too: committed road
//     users can hold each other up in a cycle (A waits for B by this rule, B for C, C is stopped
//     by A's body in its way), and only moving on breaks it. Moving on stays safe: every road
//     user still keeps its distance to whatever is in its path corridor.
// The "don't block the box" rule of the movers (do not enter without room beyond the
// intersection) keeps committed road users from being held up by their exit lanes.

#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "s2d/sim_harness/road_network.hpp"

namespace s2d::sim {

struct ConflictZone {
  int other = -1;                    // the conflicting connector
  double in = 0.0, out = 0.0;        // stations on this connector within reach of the other's path
  double other_in = 0.0, other_out = 0.0;
};

class ConflictMap {
 public:
  ConflictMap() = default;
  // `reach`: centre lines closer than this are in each other's way (two half car widths and a
  // margin, as the network's own conflict test).
  [[nodiscard]] static ConflictMap build(const RoadNetwork& net, double reach = 2.6);
  [[nodiscard]] std::span<const ConflictZone> zones(int connector) const noexcept;

 private:
  std::vector<std::vector<ConflictZone>> zones_;  // by lane id; empty for road lanes
};

struct RightOfWayParams {
  double approach_distance = 40.0;  // road users this close to their connector take part
  double critical_gap_s = 2.0;
  double commit_decel = 5.0;        // m/s^2: needing more to stop before the connector = committed
  double start_accel = 1.5;         // m/s^2: for clearing and arrival times from low speed
  double stop_line_setback = 4.0;   // the stop line is this far before the lane end (zebra + 1 m)
  double creep_after_s = 3.0;
  double zone_margin = 1.0;         // a committed road user yielding stops this short of the zone
  double deadlock_patience_s = 4.0;
};

struct Participant {
  std::uint32_t id = 0;
  int connector = -1;       // the connector it is on or approaching next
  double to_entry = 0.0;    // front bumper to the connector's start along its path (<= 0: on it)
  double speed = 0.0;
  double length = 4.5;
  double arrival_s = 0.0;   // first-come stamp
  double waiting_s = 0.0;   // time held so far at this connector
  bool zebra_busy = false;  // a walker in, or walking towards, its lane's part of the zebra before the connector
  bool held_short = false;  // stands short of the connector for what is ahead in its own way (rule 2)
};

struct RightOfWay {
  bool yield = false;
  double stop_distance = std::numeric_limits<double>::infinity();  // front bumper to where to stop
  std::uint32_t blocker = 0;  // the road user it yields to (the nearest stop's)
  bool committed = false;
};

class RightOfWayArbiter {
 public:
  RightOfWayArbiter() = default;
  RightOfWayArbiter(const RoadNetwork& net, RightOfWayParams params);

  [[nodiscard]] const RightOfWayParams& params() const noexcept { return params_; }
  [[nodiscard]] const ConflictMap& conflicts() const noexcept { return map_; }
  [[nodiscard]] bool committed(const Participant& p) const noexcept;

  // One decision per participant, in order. Participants with connector < 0 get "go".
  void decide(std::span<const Participant> participants, std::span<RightOfWay> out);

 private:
  [[nodiscard]] bool has_priority(const Participant& q, double dq, const Participant& p, double dp) const noexcept;

  const RoadNetwork* net_ = nullptr;
  RightOfWayParams params_;
  ConflictMap map_;
  std::vector<std::vector<std::uint32_t>> on_connector_;  // scratch: participants by connector
  std::vector<int> used_;                                 // connectors with entries in on_connector_
};

}  // namespace s2d::sim
