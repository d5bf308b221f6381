#include "s2d/sim_harness/expert.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "s2d/sim_harness/metrics.hpp"
#include "s2d/sim_harness/world.hpp"
#include "lanes_for_tests.hpp"

namespace s2d::sim {
namespace {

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

World make_world(std::uint64_t seed = 1) {
  WorldConfig c;
  c.sensing.enabled = false;
  auto w = World::create(default_town(), c, seed);
  if (!w) ADD_FAILURE() << w.error().message;
  return std::move(*w);
}

struct Drive {
  RouteResult result;
  double max_lateral = 0.0;   // from the route
  int off_lane_steps = 0;
  int contacts = 0;
  std::vector<ExpertOutput> outputs;
};

// Runs the expert on the ego until the route ends (or max_s).
Drive drive(World& w, int ego, double max_s = 200.0, bool keep_outputs = false) {
  Drive d;
  Expert expert(w, ego, ExpertConfig{}, Rng(7));
  RouteMonitor monitor(w.agent(ego).track.route.polyline, RouteRules::v2xverse());
  monitor.tick(w.ego_sample(ego));
  while (!monitor.ended() && w.time_s() < max_s) {
    if (w.steps() % 2 == 0) {
      ExpertOutput out = expert.drive(w);
      w.set_control(ego, out.control);
      if (keep_outputs) d.outputs.push_back(std::move(out));
    }
    w.step();
    monitor.tick(w.ego_sample(ego));
    for (const Contact& c : w.contacts())
      if (c.agent == ego) {
        monitor.report_collision(c.kind, c.other_id);
        ++d.contacts;
      }
    d.max_lateral = std::max(d.max_lateral, std::abs(w.agent(ego).track.lateral));
    if (std::getenv("S2D_TRACE") && w.steps() % 10 == 0)
      std::printf("t %.1f s %.1f v %.2f lat %.2f steer %.2f lane %d\n", w.time_s(), w.agent(ego).track.progress,
                  w.agent(ego).state.speed_m_s, w.agent(ego).track.lateral, w.agent(ego).state.steer_rad,
                  w.agent(ego).track.route.lanes[w.agent(ego).track.lane_index]);
    d.off_lane_steps += w.agent(ego).outside_lanes ? 1 : 0;
  }
  if (!monitor.ended()) monitor.finish();
  d.result = monitor.result();
  return d;
}

// A route over the town through several turns: from a lane to a lane far across.
Route long_route(const RoadNetwork& net, double min_length) {
  const Bounds2 b = net.bounds();
  for (const Lane& from : net.lanes()) {
    if (from.is_connector() || from.length() < 40.0) continue;
    const Vec2 p = from.points.front();
    if (p.x > b.min.x + 0.3 * (b.max.x - b.min.x)) continue;
    for (const Lane& to : net.lanes()) {
      if (to.is_connector() || to.length() < 40.0) continue;
      if (to.points.front().x < b.max.x - 0.3 * (b.max.x - b.min.x)) continue;
      auto r = net.route(LanePoint{from.id, 5.0}, LanePoint{to.id, to.length() - 10.0});
      if (r && r->length > min_length) return *r;
    }
  }
  ADD_FAILURE() << "no route found";
  return {};
}

TEST(Expert, CompletesARouteWithTurnsOnAnEmptyTown) {
  World w = make_world();
  const Route route = long_route(w.network(), 300.0);
  const int ego = w.add_ego(route, 0.0);
  if (std::getenv("S2D_TRACE"))
    for (double s = 0; s < 150; s += 5) std::printf("route s %.0f heading %.3f  (%.1f, %.1f)\n", s, w.agent(ego).track.heading_at(s), w.agent(ego).track.point_at(s).x, w.agent(ego).track.point_at(s).y);
  const Drive d = drive(w, ego);
  std::printf("[ expert   ] %.0f m route: RC %.1f, DS %.1f, %.1f s, mean %.1f m/s, max lateral %.2f m, off-lane steps %d\n",
              route.length, d.result.route_completion, d.result.driving_score, d.result.duration_s, d.result.mean_speed_m_s,
              d.max_lateral, d.off_lane_steps);
  EXPECT_EQ(d.result.end, RouteEnd::kCompleted);
  EXPECT_EQ(d.contacts, 0);
  EXPECT_EQ(d.off_lane_steps, 0);
  EXPECT_LT(d.max_lateral, 0.8);
  EXPECT_GT(d.result.mean_speed_m_s, 5.0);
}

TEST(Expert, WaypointsAreTheFuturePlanInTheEgoFrame) {
  World w = make_world();
  const Route route = long_route(w.network(), 300.0);
  const int ego = w.add_ego(route, 6.0);
  Expert expert(w, ego, ExpertConfig{}, Rng(7));
  // Cruise for a while on the straight start, then check the geometry of the waypoints.
  ExpertOutput out;
  for (int k = 0; k < 30; ++k) {
    out = expert.drive(w);
    w.set_control(ego, out.control);
    w.step();
    w.step();
  }
  out = expert.drive(w);
  const Pose2 ego_frame = centre_pose(w.agent(ego).params, w.agent(ego).state);
  const auto& line = w.agent(ego).track.route.polyline;
  double along = 0.0;
  for (std::size_t j = 0; j < kWaypointCount; ++j) {
    EXPECT_GT(out.waypoints[j].x, j == 0 ? 0.0 : out.waypoints[j - 1].x) << j;  // ahead, in order
    // On the route (no overtaking here), and the ego-frame copy is the world point seen from
    // the footprint centre, x forward, y left.
    EXPECT_LT(distance_to_polyline(out.waypoints_world[j], line), 0.05) << j;
    const Vec2 local = ego_frame.to_local(out.waypoints_world[j]);
    EXPECT_NEAR(local.x, out.waypoints[j].x, 1e-9);
    EXPECT_NEAR(local.y, out.waypoints[j].y, 1e-9);
    along += norm(out.waypoints_world[j] - (j == 0 ? ego_frame.position() : out.waypoints_world[j - 1]));
  }
  EXPECT_GT(along, 20.0);
  // With nothing else on the road the plan comes true: where the ego actually is every 0.5 s
  // is where the waypoints said (the tracking error and the replanning every 0.1 s apart).
  w.set_control(ego, out.control);
  for (std::size_t j = 0; j < kWaypointCount; ++j) {
    for (int k = 0; k < 5; ++k) {
      w.step();
      w.step();
      w.set_control(ego, expert.drive(w).control);
    }
    const Vec2 at = w.agent(ego).body().pose.position();
    EXPECT_LT(norm(at - out.waypoints_world[j]), 0.6 + 0.15 * static_cast<double>(j)) << "waypoint " << j;
  }
  // TCP's speed convention: |wp0 - wp1| * 2 is the plan's speed around 0.75 s.
  EXPECT_NEAR(out.desired_speed_from_waypoints(), out.planned_speed, 1.0);
  EXPECT_GT(out.target_point.x, 4.0);
}

// A lane through a mid-block zebra with 28 m of it before the zebra and 12 m after.
struct ZebraSite {
  int lane = -1;
  const Crossing* zebra = nullptr;
  double station = 0.0;  // where the lane's centre line crosses the zebra
};

ZebraSite mid_block_zebra(const RoadNetwork& net) {
  for (const Crossing& c : net.crossings()) {
    if (c.intersection >= 0) continue;
    for (const Lane& l : net.lanes()) {
      if (l.is_connector() || l.road != c.road) continue;
      const Vec2 middle = 0.5 * (c.a + c.b);
      const double s = net.project(l.id, Pose2{middle.x, middle.y, 0.0}).station;
      if (s >= 28.0 && s <= l.length() - 12.0) return {l.id, &c, s};
    }
  }
  ADD_FAILURE() << "no mid-block zebra with room around it";
  return {};
}

struct ZebraQueueRun {
  double most_front_past_zebra = -1e9;  // while someone was yet to pass the ego's part of it
  double final_front_past_zebra = 0.0;
  int zebra_clear_decisions = 0;
  int contacts = 0;
};

// The ego comes at 5 m/s to a mid-block zebra, 25 m on. With `car_beyond`, a car stands
// 1.5 m beyond it, too close for the ego to clear the zebra behind it. With a walker's
// speed, someone sets off at once across the zebra through the ego's lane, from its far end
// (towards the lane) or its near end (beside the lane).
struct ZebraApproach {
  bool car_beyond = false;
  double walker_speed = 0.0;  // m/s; 0: nobody crosses
  bool from_near_end = false;
};

ZebraQueueRun approach_a_zebra(const ZebraApproach& setup) {
  ZebraQueueRun out;
  World w = make_world();
  const RoadNetwork& net = w.network();
  const ZebraSite site = mid_block_zebra(net);
  if (site.zebra == nullptr) return out;
  auto route = net.route_along({site.lane}, site.station - 25.0, net.lane(site.lane).length() - 1.0);
  if (!route) {
    ADD_FAILURE() << route.error().message;
    return out;
  }
  const int ego = w.add_ego(*route, 5.0);
  Expert expert(w, ego, ExpertConfig{}, Rng(7));
  const auto spans = expert.zebra_spans();
  const auto span = std::find_if(spans.begin(), spans.end(), [&](const Expert::ZebraSpan& z) { return z.crossing == site.zebra->id; });
  if (span == spans.end()) {
    ADD_FAILURE() << "the expert does not see its route cross the zebra";
    return out;
  }
  // Perpendicular to the lane, the zebra spans its width along the route, 25 m on.
  EXPECT_NEAR(span->to - span->from, site.zebra->width, 0.2);
  EXPECT_NEAR(0.5 * (span->from + span->to), 25.0, 0.3);

  if (setup.car_beyond) {
    VehicleParams car;
    const double leader_centre = site.station + 0.5 * site.zebra->width + 1.5 + 0.5 * car.length_m;
    auto leader_route = net.route_along({site.lane}, leader_centre, net.lane(site.lane).length());
    if (!leader_route) {
      ADD_FAILURE() << leader_route.error().message;
      return out;
    }
    const int leader = w.add_supporter(*leader_route, 0.0, car);  // nobody drives it: it stands
    const double leader_rear = net.project(site.lane, w.agent(leader).body().pose).station - 0.5 * car.length_m;
    EXPECT_NEAR(leader_rear - (site.station + 0.5 * site.zebra->width), 1.5, 0.3) << "the car stands 1.5 m beyond the zebra";
  }

  const ZebraAxis axis = axis_of(*site.zebra);
  if (setup.walker_speed > 0.0) {
    const bool from_b = (span->along < 0.5 * axis.length) != setup.from_near_end;
    ScriptedWalkerSpawn p;
    p.path = from_b ? std::vector<Vec2>{site.zebra->b, site.zebra->a} : std::vector<Vec2>{site.zebra->a, site.zebra->b};
    p.speed = setup.walker_speed;
    p.trigger.agent = -1;
    p.trigger.at_time_s = 0.0;
    w.add_scripted_walker(p);
  }
  const double half_length = 0.5 * w.agent(ego).params.length_m;
  while (w.time_s() < 40.0) {
    if (w.steps() % 2 == 0) {
      const ExpertOutput plan = expert.drive(w);
      w.set_control(ego, plan.control);
      out.zebra_clear_decisions += plan.reason == ExpertReason::kZebraClear ? 1 : 0;
    }
    w.step();
    out.contacts += static_cast<int>(std::count_if(w.contacts().begin(), w.contacts().end(), [&](const Contact& c) { return c.agent == ego; }));
    const double past = w.agent(ego).track.progress + half_length - span->from;
    if (w.walker_yet_to_pass(span->crossing, span->along, 0.5 * w.agent(ego).params.width_m))
      out.most_front_past_zebra = std::max(out.most_front_past_zebra, past);
    out.final_front_past_zebra = past;
  }
  return out;
}

TEST(Expert, WaitsShortOfAZebraThatSomeoneCrossesWhenTheQueueLeavesNoRoomBeyondIt) {
  // Slow enough that the ego, on its own, would be over the zebra before the walker came.
  const ZebraQueueRun crossing = approach_a_zebra({.car_beyond = true, .walker_speed = 0.3});
  EXPECT_GT(crossing.zebra_clear_decisions, 0);
  EXPECT_LT(crossing.most_front_past_zebra, 0.0) << "its front stayed short of the zebra while the walker was to pass";
  EXPECT_GT(crossing.most_front_past_zebra, -15.0) << "it came up to the zebra";
  EXPECT_EQ(crossing.contacts, 0);
  // Nobody on the zebra: it pulls up behind the car, over the zebra, as a queue does.
  const ZebraQueueRun empty = approach_a_zebra({.car_beyond = true});
  EXPECT_EQ(empty.zebra_clear_decisions, 0);
  EXPECT_GT(empty.final_front_past_zebra, 0.0);
  EXPECT_EQ(empty.contacts, 0);
}

TEST(Expert, GivesWayToAWalkerOnAZebraWhoGetsToItsLaneBeforeItWouldBeClear) {
  // No car ahead: setting off beside the ego's lane at 1.4 m/s, the walker is in it well
  // before the ego, 25 m off at 5 m/s, would have driven over the zebra (about 4 s); it
  // waits, then goes on.
  const ZebraQueueRun walker = approach_a_zebra({.walker_speed = 1.4, .from_near_end = true});
  EXPECT_GT(walker.zebra_clear_decisions, 0);
  EXPECT_LT(walker.most_front_past_zebra, 0.0) << "its front stayed short of the zebra while the walker was to pass";
  EXPECT_GT(walker.final_front_past_zebra, 0.0) << "it went on once they had passed";
  EXPECT_EQ(walker.contacts, 0);
}

TEST(Expert, DrivesOverAZebraWhoseWalkerGetsToItsLaneOnlyAfterItIsClear) {
  // At 0.3 m/s from the far end the walker needs over 20 s to reach the ego's lane: waiting
  // for everyone on a zebra kept the ego standing while walkers streamed across.
  const ZebraQueueRun walker = approach_a_zebra({.walker_speed = 0.3});
  EXPECT_EQ(walker.zebra_clear_decisions, 0);
  EXPECT_GT(walker.final_front_past_zebra, 0.0);
  EXPECT_EQ(walker.contacts, 0);
}

// The expert's own pass, as World.ACarThatPassedABicycleStaysOutWhileSomeoneStandsAheadInItsLane
// the background's: back in its lane only when whoever it would follow there leaves it room to
// brake in comfort; the band beside it alone would swing it back close behind a car standing
// ahead in that lane.
TEST(Expert, StaysOutAfterPassingABicycleWhileACarStandsAheadInItsLane) {
  World w = make_world();
  const RoadNetwork& net = w.network();
  const int lane = test_lanes::straight_lane_with_a_left_lane(net, 60.0);
  ASSERT_GE(lane, 0) << "no straight lane with a left lane in the town";
  // On through the intersection at its end, so that the route does not end with the pass.
  std::vector<int> lanes{lane};
  for (int s : net.lane(lane).successors)
    if (net.lane(s).movement == Movement::kStraight && !net.lane(s).successors.empty()) {
      lanes.push_back(s);
      lanes.push_back(net.lane(s).successors.front());
      break;
    }
  ASSERT_EQ(lanes.size(), 3u) << "no way straight on";
  BicycleSpawn bike;
  bike.at = {lane, 16.0};
  bike.speed = bike.desired_speed = 3.0;
  bike.path = lanes;
  w.add_bicycle(bike);
  // The car stands in the ego's lane about 10 m ahead of where the ego has passed the bicycle.
  auto mine = net.route_along(lanes, 3.0, net.lane(lanes.back()).length() - 1.0);
  auto theirs = net.route_along({lane}, 51.0, net.lane(lane).length() - 1.0);
  ASSERT_TRUE(mine && theirs);
  const int ego = w.add_ego(*mine, 6.0);
  const int stander = w.add_supporter(*theirs, 0.0);
  Expert expert(w, ego, ExpertConfig{}, Rng(7));
  RouteMonitor monitor(w.agent(ego).track.route.polyline, RouteRules::v2xverse());
  int overtaking = 0, contacts = 0;
  double hardest_brake = 0.0;
  while (!monitor.ended() && w.time_s() < 30.0) {
    if (w.steps() % 2 == 0) {
      const ExpertOutput plan = expert.drive(w);
      w.set_control(ego, plan.control);
      overtaking += plan.reason == ExpertReason::kOvertake ? 1 : 0;
      if (overtaking > 0) hardest_brake = std::max(hardest_brake, -plan.acceleration);
    }
    w.set_control(stander, VehicleControl{0.0, 0.0, 1.0});
    w.step();
    monitor.tick(w.ego_sample(ego));
    for (const Contact& c : w.contacts()) contacts += c.agent == ego ? 1 : 0;
  }
  EXPECT_GT(overtaking, 0) << "it passed the bicycle";
  EXPECT_EQ(contacts, 0);
  EXPECT_LE(hardest_brake, ExpertConfig{}.idm.comfort_decel) << "from the pass on, it never braked harder than in comfort";
}

}  // namespace
}  // namespace s2d::sim
