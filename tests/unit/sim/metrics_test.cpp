#include "s2d/sim_harness/metrics.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace s2d::sim {
namespace {

// Ticks of 0.125 s (exact in binary) and positions built from integers, so that the hand
// numbers below are exact.
constexpr double kDt = 0.125;

EgoSample at(int tick, double x, double y, double speed, bool outside = false) {
  EgoSample e;
  e.time_s = tick * kDt;
  e.footprint.pose = {x, y, 0.0};
  e.speed_m_s = speed;
  e.outside_route_lanes = outside;
  return e;
}

RouteMonitor straight100(RouteRules rules = RouteRules::leaderboard()) {
  return RouteMonitor({{0.0, 0.0}, {100.0, 0.0}}, rules);
}

// 8 m/s along x (1 m per tick) up to `stop_x`, then standing there until the route ends.
// `on_tick(monitor, tick, x)` may report events after each tick.
template <typename F>
int drive_then_stand(RouteMonitor& m, int stop_x, F on_tick) {
  int tick = 0;
  for (; !m.ended() && tick < 100000; ++tick) {
    const int x = tick < stop_x ? tick : stop_x;
    m.tick(at(tick, x, 0.0, tick < stop_x ? 8.0 : 0.0));
    on_tick(m, tick, x);
  }
  return tick;
}
void no_events(RouteMonitor&, int, int) {}

TEST(RouteMetrics, DrivenSixtyMetresThenBlocked) {
  // V2Xverse's blocked rule (below 0.5 m/s for 30 s) ends it before the 88 s timeout.
  RouteMonitor m = straight100(RouteRules::v2xverse());
  drive_then_stand(m, 60, no_events);
  const RouteResult r = m.result();
  EXPECT_EQ(r.end, RouteEnd::kAgentBlocked);
  EXPECT_DOUBLE_EQ(r.route_completion, 60.0);
  EXPECT_DOUBLE_EQ(r.infraction_penalty, 1.0);
  EXPECT_DOUBLE_EQ(r.driving_score, 60.0);
  EXPECT_EQ(r.infractions.agent_blocked, 1U);
  // Last tick at or above 0.5 m/s: tick 59 (t = 7.375 s); blocked at the first tick more
  // than 30 s later, t = 37.5 s.
  EXPECT_EQ(r.duration_s, 37.5);
  EXPECT_EQ(r.odometer_m, 60.0);
  EXPECT_DOUBLE_EQ(r.mean_speed_m_s, 1.6);
}

TEST(RouteMetrics, WithLeaderboardRulesTheSameDriveTimesOutFirst) {
  // 180 s blocked limit vs floor(0.8 * 100 + 5) = 85 s route timeout.
  RouteMonitor m = straight100();
  EXPECT_EQ(m.timeout_s(), 85.0);
  drive_then_stand(m, 60, no_events);
  const RouteResult r = m.result();
  EXPECT_EQ(r.end, RouteEnd::kTimeout);
  EXPECT_EQ(r.infractions.route_timeout, 1U);
  EXPECT_EQ(r.infractions.agent_blocked, 0U);
  EXPECT_EQ(r.duration_s, 85.0);
  EXPECT_DOUBLE_EQ(r.route_completion, 60.0);
}

TEST(RouteMetrics, OneVehicleCollisionGivesPenaltySixTenths) {
  RouteMonitor m = straight100(RouteRules::v2xverse());
  drive_then_stand(m, 60, [](RouteMonitor& mon, int tick, int) {
    if (tick == 30) mon.report_collision(CollisionKind::kVehicle, 12);
  });
  const RouteResult r = m.result();
  EXPECT_DOUBLE_EQ(r.route_completion, 60.0);
  EXPECT_DOUBLE_EQ(r.infraction_penalty, 0.6);
  EXPECT_DOUBLE_EQ(r.driving_score, 36.0);
  EXPECT_EQ(r.infractions.collisions_vehicle, 1U);
  EXPECT_DOUBLE_EQ(r.collisions_per_km, 1.0 / 0.060);
}

TEST(RouteMetrics, TwoPedestrianCollisionsGiveAQuarter) {
  RouteMonitor m = straight100(RouteRules::v2xverse());
  drive_then_stand(m, 60, [](RouteMonitor& mon, int tick, int) {
    if (tick == 20) mon.report_collision(CollisionKind::kPedestrian, 1);
    if (tick == 40) mon.report_collision(CollisionKind::kPedestrian, 2);
  });
  const RouteResult r = m.result();
  EXPECT_DOUBLE_EQ(r.infraction_penalty, 0.25);
  EXPECT_DOUBLE_EQ(r.driving_score, 15.0);
  EXPECT_EQ(r.infractions.collisions_pedestrian, 2U);
}

TEST(RouteMetrics, PenaltiesMultiplyAcrossKinds) {
  RouteMonitor m = straight100();
  for (int tick = 0; tick <= 100; ++tick) {
    m.tick(at(tick, tick, 0.0, 8.0));
    if (tick == 10) m.report_collision(CollisionKind::kStatic, 100);
    if (tick == 50) m.report_collision(CollisionKind::kVehicle, 200);
  }
  const RouteResult r = m.result();
  EXPECT_EQ(r.end, RouteEnd::kCompleted);
  EXPECT_DOUBLE_EQ(r.infraction_penalty, 0.65 * 0.6);
  EXPECT_DOUBLE_EQ(r.driving_score, 100.0 * 0.65 * 0.6);
  EXPECT_DOUBLE_EQ(r.collisions_per_km, 2.0 / 0.1);
  EXPECT_EQ(r.duration_s, 12.5);
  EXPECT_DOUBLE_EQ(r.mean_speed_m_s, 8.0);
}

TEST(RouteMetrics, ContinuousContactWithOneObjectCountsOnce) {
  RouteMonitor m = straight100();
  // Pushing against vehicle 5 from tick 20 to 60 (2.5 s to 7.5 s) while creeping 0.1 m per
  // tick, 4 m in all: the same id within 5 s of the counted collision is ignored.
  for (int tick = 0; tick <= 60; ++tick) {
    const double x = tick <= 20 ? tick : 20.0 + 0.1 * (tick - 20);
    m.tick(at(tick, x, 0.0, 1.0));
    if (tick >= 20) m.report_collision(CollisionKind::kVehicle, 5);
  }
  EXPECT_EQ(m.result().infractions.collisions_vehicle, 1U);
}

TEST(RouteMetrics, AnotherContactAtTheSameSpotIsAMicroCollision) {
  RouteMonitor m = straight100();
  for (int tick = 0; tick <= 25; ++tick) m.tick(at(tick, tick <= 20 ? tick : 20.0, 0.0, 1.0));
  m.report_collision(CollisionKind::kStatic, 9);
  m.tick(at(26, 22.0, 0.0, 1.0));                  // 2 m on: within 3 m of the first spot
  m.report_collision(CollisionKind::kVehicle, 10);  // a different object: still ignored
  EXPECT_EQ(m.result().infractions.collisions(), 1U);
  m.tick(at(27, 23.5, 0.0, 1.0));                   // 3.5 m on: outside the 3 m area
  m.report_collision(CollisionKind::kVehicle, 10);
  EXPECT_EQ(m.result().infractions.collisions(), 2U);
}

TEST(RouteMetrics, TheSameObjectCountsAgainAfterFiveSecondsElsewhere) {
  RouteMonitor m = straight100();
  m.tick(at(0, 0.0, 0.0, 1.0));
  m.tick(at(1, 10.0, 0.0, 1.0));
  m.report_collision(CollisionKind::kPedestrian, 3);
  m.tick(at(40, 20.0, 0.0, 1.0));  // 4.875 s later, 10 m on: the id is still remembered
  m.report_collision(CollisionKind::kPedestrian, 3);
  EXPECT_EQ(m.result().infractions.collisions_pedestrian, 1U);
  m.tick(at(62, 30.0, 0.0, 1.0));  // 7.625 s after the counted one
  m.report_collision(CollisionKind::kPedestrian, 3);
  EXPECT_EQ(m.result().infractions.collisions_pedestrian, 2U);
}

TEST(RouteMetrics, DeviationBeyondThirtyMetresEndsTheRoute) {
  RouteMonitor m = straight100();
  int tick = 0;
  for (; tick <= 40; ++tick) m.tick(at(tick, tick, 0.0, 8.0));
  // Leave the route sideways at x = 40.
  for (int y = 1; y < 30; ++y) {
    m.tick(at(tick++, 40.0, y, 8.0));
    ASSERT_FALSE(m.ended()) << y;
  }
  m.tick(at(tick++, 40.0, 30.0, 8.0));
  const RouteResult r = m.result();
  EXPECT_EQ(r.end, RouteEnd::kRouteDeviation);
  EXPECT_EQ(r.infractions.route_deviation, 1U);
  EXPECT_DOUBLE_EQ(r.route_completion, 40.0);
  EXPECT_DOUBLE_EQ(r.driving_score, 40.0);  // deviation ends the route; it carries no penalty [LB]
}

TEST(RouteMetrics, TravellingThirtyPercentOfTheRouteFarFromItIsADeviation) {
  // 20 m beside the route: within 30 m but beyond the 15 m "safe" distance.
  RouteMonitor m = straight100();
  int tick = 0;
  for (; !m.ended() && tick <= 100; ++tick) m.tick(at(tick, tick, 20.0, 8.0));
  const RouteResult r = m.result();
  EXPECT_EQ(r.end, RouteEnd::kRouteDeviation);
  EXPECT_DOUBLE_EQ(r.route_completion, 31.0);  // 31 m far from the route > 30 % of 100 m
}

TEST(RouteMetrics, TimeoutAtRouteLengthOverMinimumSpeedPlusDelay) {
  // floor(0.8 s/m * 100 m + 5 s) = 85 s, i.e. a 1.25 m/s minimum average speed plus 5 s.
  RouteMonitor m = straight100();
  int tick = 0;
  for (; !m.ended(); ++tick) m.tick(at(tick, tick / 20.0, 0.0, 0.4));  // 0.4 m/s: not blocked
  const RouteResult r = m.result();
  EXPECT_EQ(r.end, RouteEnd::kTimeout);
  EXPECT_EQ(tick - 1, 680);  // t = 85 s
  EXPECT_DOUBLE_EQ(r.route_completion, 34.0);
  EXPECT_EQ(RouteMonitor({{0.0, 0.0}, {0.0, 257.3}}).timeout_s(), std::floor(0.8 * 257.3 + 5.0));
  EXPECT_EQ(RouteMonitor({{0.0, 0.0}, {0.0, 100.0}}, RouteRules::v2xverse()).timeout_s(), 88.0);
}

TEST(RouteMetrics, CompletionNeedsToArriveWithinTenMetresOfTheEnd) {
  RouteMonitor m = straight100();
  int tick = 0;
  for (; tick <= 105; ++tick) m.tick(at(tick, std::min(tick, 100), 12.0, 8.0));  // 12 m beside
  EXPECT_FALSE(m.ended());
  EXPECT_NEAR(m.result().route_completion, 100.0, 1e-12);  // progress, but not arrived
  m.tick(at(tick++, 100.0, 9.0, 1.0));
  EXPECT_EQ(m.end_reason(), RouteEnd::kCompleted);
  EXPECT_DOUBLE_EQ(m.result().route_completion, 100.0);
}

TEST(RouteMetrics, ProgressIsMonotoneAndCannotJumpToANearbyLaterLeg) {
  // A hairpin: out along y = 0, back along y = 8.
  RouteMonitor m({{0.0, 0.0}, {50.0, 0.0}, {50.0, 8.0}, {0.0, 8.0}});
  ASSERT_EQ(m.route_length_m(), 108.0);
  int tick = 0;
  for (; tick <= 30; ++tick) m.tick(at(tick, tick, 0.0, 8.0));
  EXPECT_EQ(m.progress_m(), 30.0);
  m.tick(at(tick++, 25.0, 0.0, 8.0));  // back: progress stays
  EXPECT_EQ(m.progress_m(), 30.0);
  // Onto the return leg's line at x = 30 (s = 78 there): only max(10 m, twice the 9.4 m
  // moved) ahead is searched, all of it on the first leg.
  m.tick(at(tick++, 30.0, 8.0, 8.0));
  EXPECT_EQ(m.progress_m(), 30.0);
  EXPECT_FALSE(m.ended());
}

TEST(RouteMetrics, ASlowTickRateDoesNotLeaveTheEgoBehind) {
  // 15 m per tick, more than the 10 m window: the window grows with the distance moved.
  RouteMonitor m({{0.0, 0.0}, {300.0, 0.0}});
  for (int tick = 0; tick <= 20; ++tick) m.tick(at(tick, 15.0 * tick, 0.0, 15.0));
  EXPECT_EQ(m.end_reason(), RouteEnd::kCompleted);
  EXPECT_DOUBLE_EQ(m.result().route_completion, 100.0);
}

TEST(RouteMetrics, OffRouteLanesScalesThePenaltyByTheShareOfTheCompletedRoute) {
  // Leaderboard code: penalty *= 1 - off / completed (both along the route).
  RouteMonitor m = straight100();
  for (int tick = 0; tick <= 100; ++tick) m.tick(at(tick, tick, 0.0, 8.0, tick > 40 && tick <= 60));
  RouteResult r = m.result();
  EXPECT_EQ(r.end, RouteEnd::kCompleted);
  EXPECT_EQ(r.off_route_lanes_m, 20.0);
  EXPECT_EQ(r.infractions.off_road, 1U);
  EXPECT_DOUBLE_EQ(r.route_completion, 100.0);
  EXPECT_DOUBLE_EQ(r.infraction_penalty, 0.8);
  EXPECT_DOUBLE_EQ(r.driving_score, 80.0);
  EXPECT_DOUBLE_EQ(r.route_completion_in_lanes, 80.0);  // the web page's reading, same DS

  // Half the route, 10 m of it (x in (20, 30]) off the lanes, one vehicle collision.
  RouteMonitor flagged = straight100(RouteRules::v2xverse());
  int tick = 0;
  for (; !flagged.ended(); ++tick) {
    const int x = std::min(tick, 50);
    flagged.tick(at(tick, x, 0.0, tick < 50 ? 8.0 : 0.0, tick > 20 && tick <= 30));
    if (tick == 5) flagged.report_collision(CollisionKind::kVehicle, 1);
  }
  r = flagged.result();
  EXPECT_DOUBLE_EQ(r.route_completion, 50.0);
  EXPECT_DOUBLE_EQ(r.infraction_penalty, 0.6 * (1.0 - 10.0 / 50.0));
  EXPECT_DOUBLE_EQ(r.driving_score, 50.0 * 0.6 * 0.8);
  EXPECT_DOUBLE_EQ(r.route_completion_in_lanes, 40.0);  // (50 - 10) / 100
}

TEST(RouteMetrics, SuiteAveragesTheProductsNotTheProductOfAverages) {
  RouteResult a;  // completed, clean
  a.route_completion = 100.0;
  a.infraction_penalty = 1.0;
  a.driving_score = 100.0;
  a.route_length_m = 500.0;
  a.completed_m = 500.0;
  a.odometer_m = 510.0;
  a.duration_s = 60.0;
  RouteResult b;  // half, one vehicle collision
  b.route_completion = 50.0;
  b.infraction_penalty = 0.6;
  b.driving_score = 30.0;
  b.infractions.collisions_vehicle = 1;
  b.route_length_m = 1000.0;
  b.completed_m = 500.0;
  b.odometer_m = 490.0;
  b.duration_s = 140.0;
  const std::vector<RouteResult> routes{a, b};
  const SuiteResult s = aggregate(routes);
  EXPECT_EQ(s.routes, 2U);
  EXPECT_DOUBLE_EQ(s.driving_score, 65.0);  // (100 + 30) / 2 ...
  EXPECT_DOUBLE_EQ(s.route_completion, 75.0);
  EXPECT_DOUBLE_EQ(s.infraction_penalty, 0.8);
  EXPECT_NE(s.driving_score, s.route_completion * s.infraction_penalty);  // ... not 75 * 0.8 = 60
  EXPECT_EQ(s.infractions.collisions_vehicle, 1U);
  EXPECT_DOUBLE_EQ(s.collisions_per_km, 1.0);  // 1 collision over 1 km of route completed
  EXPECT_DOUBLE_EQ(s.collisions_vehicle_per_km, 1.0);
  EXPECT_DOUBLE_EQ(s.mean_speed_m_s, 1000.0 / 200.0);
  // The leaderboard's printed value: 1 / (50 [%] * 1000 m / 1000) = 0.02.
  EXPECT_DOUBLE_EQ(s.leaderboard_printed.collisions_vehicle, 0.02);
  EXPECT_EQ(aggregate({}).routes, 0U);
}

TEST(RouteMetrics, BadSamplesAreCountedAndIgnored) {
  RouteMonitor m = straight100();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  m.report_collision(CollisionKind::kVehicle, 1);  // before the first tick: ignored
  m.tick(at(0, 0.0, 0.0, 1.0));
  m.tick(at(1, nan, 0.0, 1.0));
  m.tick(at(2, 5.0, 0.0, std::numeric_limits<double>::infinity()));
  m.tick(at(10, 10.0, 0.0, 1.0));
  m.tick(at(5, 20.0, 0.0, 1.0));  // time going back
  const RouteResult r = m.result();
  EXPECT_EQ(r.rejected_samples, 3U);
  EXPECT_DOUBLE_EQ(r.route_completion, 10.0);
  EXPECT_EQ(r.infractions.collisions(), 0U);
}

TEST(RouteMetrics, NothingCountsAfterTheEnd) {
  RouteMonitor m = straight100();
  for (int tick = 0; tick <= 100; ++tick) m.tick(at(tick, tick, 0.0, 8.0));
  ASSERT_EQ(m.end_reason(), RouteEnd::kCompleted);
  m.report_collision(CollisionKind::kPedestrian, 4);
  m.tick(at(200, 100.0, 50.0, 8.0));
  m.finish();
  EXPECT_EQ(m.end_reason(), RouteEnd::kCompleted);
  EXPECT_DOUBLE_EQ(m.result().driving_score, 100.0);

  RouteMonitor stopped = straight100();
  stopped.tick(at(0, 0.0, 0.0, 0.0));
  stopped.tick(at(1, 7.0, 0.0, 0.0));
  stopped.finish();
  EXPECT_EQ(stopped.end_reason(), RouteEnd::kStopped);
  EXPECT_DOUBLE_EQ(stopped.result().route_completion, 7.0);
}

TEST(RouteMetrics, RejectsRoutesAndRulesThatMakeNoSense) {
  EXPECT_THROW(RouteMonitor({{0.0, 0.0}}), std::invalid_argument);
  EXPECT_THROW(RouteMonitor({{1.0, 1.0}, {1.0, 1.0}}), std::invalid_argument);
  EXPECT_THROW(RouteMonitor({{0.0, 0.0}, {std::numeric_limits<double>::quiet_NaN(), 1.0}}),
               std::invalid_argument);
  RouteRules bad;
  bad.penalty_vehicle = 1.5;
  EXPECT_THROW(RouteMonitor({{0.0, 0.0}, {1.0, 0.0}}, bad), std::invalid_argument);
}

TEST(RouteMetrics, JsonCarriesTheScoresAndSaysTrafficControlIsNotModelled) {
  RouteMonitor m = straight100();
  for (int tick = 0; tick <= 100; ++tick) m.tick(at(tick, tick, 0.0, 8.0));
  const RouteResult r = m.result();
  const auto route = nlohmann::json::parse(route_json(r));
  EXPECT_EQ(route["driving_score"], 100.0);
  EXPECT_EQ(route["route_completion"], 100.0);
  EXPECT_EQ(route["infraction_penalty"], 1.0);
  EXPECT_EQ(route["end_reason"], "completed");
  EXPECT_TRUE(route["infractions"]["red_light"].is_null());
  EXPECT_TRUE(route["infractions"]["stop_sign"].is_null());
  EXPECT_NE(route["notes"][0].get<std::string>().find("not modelled"), std::string::npos);

  const std::vector<RouteResult> routes{r, r};
  const auto suite = nlohmann::json::parse(suite_json(aggregate(routes), routes));
  EXPECT_EQ(suite["routes"].size(), 2U);
  EXPECT_EQ(suite["driving_score"], 100.0);
  EXPECT_TRUE(suite["infractions"]["red_light"].is_null());
  EXPECT_NE(suite["notes"][0].get<std::string>().find("no traffic lights or stop signs"), std::string::npos);
  EXPECT_EQ(suite_json(aggregate(routes), routes), suite_json(aggregate(routes), routes));
}

}  // namespace
}  // namespace s2d::sim
