#include "s2d/sim_harness/world.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "lanes_for_tests.hpp"

namespace s2d::sim {
namespace {

using test_lanes::straight_lane_with_a_left_lane;

constexpr double kPi = std::numbers::pi;

std::shared_ptr<const Town> default_town() {
  static const std::shared_ptr<const Town> town = [] {
    auto t = generate_town(TownSpec{}, 1);
    if (!t) {
      ADD_FAILURE() << t.error().message;
      return std::make_shared<const Town>();
    }
    return std::make_shared<const Town>(std::move(*t));
  }();
  return town;
}

WorldConfig quiet_config() {
  WorldConfig c;
  c.sensing.enabled = false;
  return c;
}

World make_world(std::uint64_t seed = 1, WorldConfig config = quiet_config()) {
  auto w = World::create(default_town(), config, seed);
  if (!w) ADD_FAILURE() << w.error().message;
  return std::move(*w);
}

// The longest road lane (not a connector) of the town.
int longest_road_lane(const RoadNetwork& net) {
  int best = -1;
  for (const Lane& l : net.lanes())
    if (!l.is_connector() && (best < 0 || l.length() > net.lane(best).length())) best = l.id;
  return best;
}

// Pairs of vehicles or bicycles whose footprints overlap now.
int overlapping_pairs(const World& w, std::string* what = nullptr) {
  int n = 0;
  const auto& objs = w.objects();
  for (std::size_t i = 0; i < objs.size(); ++i)
    for (std::size_t j = i + 1; j < objs.size(); ++j) {
      if (objs[i].cls == ActorClass::kPedestrian || objs[j].cls == ActorClass::kPedestrian) continue;
      if (norm(objs[i].box.pose.position() - objs[j].box.pose.position()) > 12.0) continue;
      if (footprints_overlap(objs[i].box, objs[j].box)) {
        ++n;
        if (what) {
          char buf[200];
          std::snprintf(buf, sizeof buf, "t=%.2f ids %u (%.1f,%.1f) and %u (%.1f,%.1f)\n", w.time_s(), objs[i].track_id,
                        objs[i].box.pose.x, objs[i].box.pose.y, objs[j].track_id, objs[j].box.pose.x, objs[j].box.pose.y);
          *what += buf;
        }
      }
    }
  return n;
}

void populate_traffic(World& w, int vehicles, double spacing, std::uint64_t seed) {
  const auto spawns = w.town().vehicle_spawn_points(spacing);
  Rng r = Rng(seed).stream("test/spawn");
  std::vector<LanePoint> chosen;
  for (const LanePoint& p : spawns) {
    if (static_cast<int>(chosen.size()) >= vehicles) break;
    if (!r.bernoulli(0.5)) continue;
    chosen.push_back(p);
  }
  for (const LanePoint& p : chosen) {
    VehicleSpawn s;
    s.at = p;
    s.speed = 5.0;
    w.add_vehicle(s);
  }
}

TEST(World, IdmFollowingInADenseLaneHasNoRearEndCollisions) {
  World w = make_world();
  const RoadNetwork& net = w.network();
  const int lane = longest_road_lane(net);
  ASSERT_GE(lane, 0);
  ASSERT_GT(net.lane(lane).length(), 125.0);
  // Ten cars at 8 m/s with 10 m between centres (0.7 s headway), towards a
  // pedestrian standing in the lane: the platoon must stop one behind the other, then start
  // again when the pedestrian walks off at t = 25 s.
  for (int k = 0; k < 10; ++k) {
    VehicleSpawn s;
    s.at = {lane, 6.0 + 10.0 * k};
    s.speed = 8.0;
    s.body = VehicleBody::kCar;
    w.add_vehicle(s);
  }
  const Pose2 block = net.pose_at(lane, 122.0);
  ScriptedWalkerSpawn ped;
  ped.path = {block.position(), block.to_parent({0.0, 8.0})};
  ped.speed = 1.4;
  ped.trigger.agent = -1;
  ped.trigger.at_time_s = 25.0;
  w.add_scripted_walker(ped);
  std::string what;
  int overlaps = 0;
  double slowest_at_20 = 1e9, fastest_at_20 = 0.0;
  for (int step = 0; step < 20 * 60; ++step) {
    w.step();
    overlaps += overlapping_pairs(w, overlaps < 3 ? &what : nullptr);
    if (step == 20 * 20) {
      for (const Actor& a : w.actors()) {
        if (a.cls != ActorClass::kVehicle) continue;
        slowest_at_20 = std::min(slowest_at_20, a.speed);
        fastest_at_20 = std::max(fastest_at_20, a.speed);
      }
    }
  }
  EXPECT_EQ(overlaps, 0) << what;
  EXPECT_LT(fastest_at_20, 1.0) << "the platoon has queued behind the pedestrian";
  // Moving again after the pedestrian has gone.
  int moving = 0;
  for (const Actor& a : w.actors()) moving += a.cls == ActorClass::kVehicle && a.speed > 2.0 ? 1 : 0;
  EXPECT_GE(moving, 5);
  (void)slowest_at_20;
}

// A scripted walker put on a zebra (the blind spot's child behind a truck at a zebra's end)
// stands in nobody's way until their cue: counting them then held every car at that zebra
// for good (pedestrian_blind_spot seed 27, blocked). Once they walk, the part of the zebra
// ahead of them is theirs until they have passed it.
TEST(World, AScriptedWalkerOnAZebraIsInTheWayOnlyOnceTheyWalk) {
  World w = make_world();
  const Crossing& c = w.network().crossings().front();
  const ZebraAxis z = axis_of(c);
  ASSERT_GT(z.length, 6.0);
  const double part = 0.5 * z.length, half_width = 1.0, margin = 1.0;  // a lane's middle
  ScriptedWalkerSpawn ped;
  ped.path = {c.a + 0.5 * z.u, c.b};  // standing on the zebra by its end a, then across to b
  ped.speed = 1.5;
  ped.trigger.agent = -1;
  ped.trigger.at_time_s = 2.0;
  w.add_scripted_walker(ped);
  for (int step = 0; step < 20; ++step) w.step();  // 1 s: still standing
  EXPECT_FALSE(w.walker_yet_to_pass(c.id, part, half_width));
  EXPECT_TRUE(std::isinf(w.walker_arrival_s(c.id, part, half_width)));
  for (int step = 0; step < 30; ++step) w.step();  // walking since t = 2 s
  ASSERT_TRUE(w.walker_yet_to_pass(c.id, part, half_width));
  const double gap = part - half_width - margin - z.along(w.actors().back().box.pose.position());
  ASSERT_GT(gap, 0.0);
  // Within a 0.05 s step: the world lists who is on a zebra before the walkers move.
  EXPECT_NEAR(w.walker_arrival_s(c.id, part, half_width), gap / ped.speed, 0.06);
  for (int step = 0; step < 20 * 10; ++step) w.step();  // at b, off the zebra
  EXPECT_FALSE(w.walker_yet_to_pass(c.id, part, half_width));
  EXPECT_TRUE(std::isinf(w.walker_arrival_s(c.id, part, half_width)));
}

TEST(World, ACarThatPassedABicycleStaysOutWhileSomeoneStandsAheadInItsLane) {
  World w = make_world();
  const RoadNetwork& net = w.network();
  const int lane = straight_lane_with_a_left_lane(net, 60.0);
  ASSERT_GE(lane, 0) << "no straight lane with a left lane in the town";
  BicycleSpawn bike;
  bike.at = {lane, 13.0};
  bike.speed = bike.desired_speed = 3.0;
  bike.path = {lane};
  w.add_bicycle(bike);
  VehicleSpawn car;
  car.at = {lane, 3.0};
  car.speed = 10.0;
  car.speed_factor = 12.0 / net.lane(lane).speed_limit;
  car.path = {lane};
  w.add_vehicle(car);
  // Someone stands in the car's lane 38 m beyond the bicycle: when the car, at 12 m/s, has
  // passed the bicycle, they are some 15 m ahead of it, too close to swing back in front of.
  auto route = net.route_along({lane}, 51.0, net.lane(lane).length() - 1.0);
  ASSERT_TRUE(route) << route.error().message;
  const int stander = w.add_ego(*route, 0.0);
  std::string overlaps;
  for (int step = 0; step < 20 * 8; ++step) {
    w.set_control(stander, VehicleControl{0.0, 0.0, 1.0});
    w.step();
    overlapping_pairs(w, &overlaps);
  }
  EXPECT_GE(w.counters().overtakes_started, 1u) << "the car passed the bicycle";
  EXPECT_EQ(overlaps, "");
}

// The town's arbiter with default parameters, and the first connector of the network that
// has a conflicting one (`mine`) with that one (`theirs`; both -1: none).
struct ArbiterAtAConflict {
  const RoadNetwork& net = default_town()->network;
  RightOfWayParams params;
  RightOfWayArbiter arbiter{net, params};
  int mine = -1, theirs = -1;
  double at_stop_line = params.stop_line_setback + 0.1;  // front bumper to the connector

  ArbiterAtAConflict() {
    for (const Lane& l : net.lanes())
      if (l.is_connector() && !l.conflicts.empty()) {
        mine = l.id;
        theirs = l.conflicts.front();
        return;
      }
  }
};

TEST(RightOfWay, AYielderCreepsOverItsZebraOnlyWhileNoOneWalksOnIt) {
  ArbiterAtAConflict c;
  ASSERT_GE(c.mine, 0);
  // p waits at its stop line, q has come first and is about to enter its own, too close for
  // p to accept the gap.
  const double stop_line = c.at_stop_line - c.params.stop_line_setback;
  Participant p{1, c.mine, c.at_stop_line, 0.0, 4.5, 10.0, c.params.creep_after_s + 1.0, false};
  const Participant q{2, c.theirs, 1.0, 6.0, 4.5, 0.0, 0.0, false};
  std::vector<RightOfWay> out(2);

  c.arbiter.decide(std::vector<Participant>{p, q}, out);
  ASSERT_TRUE(out[0].yield);
  const double creep = out[0].stop_distance;
  EXPECT_GT(creep, stop_line + 1.0) << "free zebra: it edges up past the stop line";

  p.zebra_busy = true;
  c.arbiter.decide(std::vector<Participant>{p, q}, out);
  ASSERT_TRUE(out[0].yield);
  EXPECT_NEAR(out[0].stop_distance, stop_line, 1e-9) << "someone on the zebra: it stays";

  p.zebra_busy = false;
  p.waiting_s = 0.5 * c.params.creep_after_s;
  c.arbiter.decide(std::vector<Participant>{p, q}, out);
  EXPECT_NEAR(out[0].stop_distance, stop_line, 1e-9) << "not waited long enough yet";
}

TEST(RightOfWay, ARoadUserHeldShortOfItsConnectorHoldsNobodyToItsTurn) {
  ArbiterAtAConflict c;
  ASSERT_GE(c.mine, 0);
  // Both stand at their stop lines; q came first.
  const Participant p{1, c.mine, c.at_stop_line, 0.0, 4.5, 10.0, 0.0, false, false};
  Participant q{2, c.theirs, c.at_stop_line, 0.0, 4.5, 5.0, 0.0, false, false};
  std::vector<RightOfWay> out(2);

  c.arbiter.decide(std::vector<Participant>{p, q}, out);
  EXPECT_TRUE(out[0].yield) << "q's turn first";
  EXPECT_EQ(out[0].blocker, 2u);
  EXPECT_FALSE(out[1].yield);

  q.held_short = true;  // a stopped car ahead of q, or no room beyond the box for it
  c.arbiter.decide(std::vector<Participant>{p, q}, out);
  EXPECT_FALSE(out[0].yield) << "q cannot take its turn now: p goes";
  EXPECT_FALSE(out[1].yield) << "q keeps its turn for when what holds it moves (p yields again unless committed)";

  q.to_entry = -1.0;  // on its connector: committed, whatever holds it
  c.arbiter.decide(std::vector<Participant>{p, q}, out);
  EXPECT_TRUE(out[0].yield) << "a committed road user keeps its priority";
}

TEST(World, IntersectionsFlowWithoutDeadlockOverALongRun) {
  // The rules of the road alone, without the gridlock safety net.
  WorldConfig config = quiet_config();
  config.traffic.gridlock_clear_s = 0.0;
  World w = make_world(3, config);
  populate_traffic(w, 60, 10.0, 3);
  std::string what;
  int overlaps = 0;
  std::vector<double> odometer(w.actors().size(), 0.0);
  std::vector<Vec2> last(w.actors().size());
  for (std::size_t i = 0; i < last.size(); ++i) last[i] = w.actors()[i].box.pose.position();
  double stuck_worst = 0.0;
  std::vector<double> still(w.actors().size(), 0.0);
  const int steps = 20 * 300;  // five minutes
  for (int step = 0; step < steps; ++step) {
    w.step();
    overlaps += overlapping_pairs(w, overlaps < 3 ? &what : nullptr);
    for (std::size_t i = 0; i < last.size(); ++i) {
      const Actor& a = w.actors()[i];
      odometer[i] += norm(a.box.pose.position() - last[i]);
      last[i] = a.box.pose.position();
      still[i] = a.speed < 0.1 ? still[i] + w.config().dt : 0.0;
      stuck_worst = std::max(stuck_worst, still[i]);
    }
  }
  double total = 0.0;
  for (double d : odometer) total += d;
  std::printf("[ world    ] 60 vehicles, 300 s: mean distance %.0f m, longest standstill %.1f s, %llu overtakes\n",
              total / static_cast<double>(odometer.size()), stuck_worst,
              static_cast<unsigned long long>(w.counters().overtakes_started));
  EXPECT_EQ(overlaps, 0) << what;
  EXPECT_EQ(w.counters().gridlocks_cleared, 0u);
  // Everybody keeps moving: no vehicle stands for more than a minute, and on average they
  // cover most of the distance free driving would.
  EXPECT_LT(stuck_worst, 60.0);
  EXPECT_GT(total / static_cast<double>(odometer.size()), 0.5 * 300.0 * 7.0);
}

}  // namespace
}  // namespace s2d::sim
