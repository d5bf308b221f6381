#include "s2d/sim_harness/path_corridor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace s2d::sim {
namespace {

constexpr std::uint32_t kSelf = 1, kBicycle = 2, kOther = 3;
constexpr double kLength = 4.5, kHalfWidth = 0.9;

// A car 3.5 m left of its home lane (y = 0), passing along +x: its path runs where it is.
std::vector<PathSample> passing_path() {
  std::vector<PathSample> path;
  for (double s = 0.0; s <= 40.0; s += 2.0) path.push_back({{s, 3.5}, {1.0, 0.0}, s});
  return path;
}

CorridorBody car_at(std::uint32_t id, double x, double y) {
  CorridorBody b;
  b.id = id;
  b.box = Box3{{x, y, 0.0}, 0.0, 4.5, 1.8, 1.5};
  return b;
}

bool home_free_with(const CorridorBody& body) {
  const std::vector<CorridorBody> bodies{car_at(kSelf, 0.0, 3.5), body};
  return home_lane_free(passing_path(), bodies, -3.5, kHalfWidth, kLength, kSelf, kBicycle);
}

TEST(HomeLaneFree, NobodyInTheHomeLaneLetsTheCarMoveBack) {
  const std::vector<CorridorBody> alone{car_at(kSelf, 0.0, 3.5)};
  EXPECT_TRUE(home_lane_free(passing_path(), alone, -3.5, kHalfWidth, kLength, kSelf, kBicycle));
}

TEST(HomeLaneFree, SomeoneLevelWithItOrJustAheadOrBehindKeepsItWhereItIs) {
  EXPECT_FALSE(home_free_with(car_at(kOther, 0.0, 0.0)));   // level with it
  EXPECT_FALSE(home_free_with(car_at(kOther, 6.0, 0.0)));   // rear 3.75 m ahead: within 3 m of its front
  EXPECT_FALSE(home_free_with(car_at(kOther, -6.0, 0.0)));  // front 3.75 m behind: within 3 m of its rear
}

TEST(HomeLaneFree, RoadUsersFartherAwayOrInOtherLanesDoNotCount) {
  EXPECT_TRUE(home_free_with(car_at(kOther, 9.0, 0.0)));    // rear 6.75 m ahead
  EXPECT_TRUE(home_free_with(car_at(kOther, -9.0, 0.0)));   // front 6.75 m behind
  EXPECT_TRUE(home_free_with(car_at(kOther, 8.0, 3.5)));    // ahead in the passing lane
  EXPECT_TRUE(home_free_with(car_at(kOther, 0.0, -3.5)));   // a lane farther right
}

TEST(HomeLaneFree, TheBicycleBeingPassedIsFallenInBehindNotWaitedFor) {
  EXPECT_TRUE(home_free_with(car_at(kBicycle, 5.0, 0.0)));
  EXPECT_FALSE(home_free_with(car_at(kOther, 5.0, 0.0)));
}

Obstruction vehicle_ahead(double gap, double speed) {
  Obstruction o;
  o.found = true;
  o.gap = gap;
  o.speed_along = speed;
  o.id = kOther;
  return o;
}

// With the default IDM (s0 2 m, T 1.5 s, a_max 1.5 m/s^2, desired 10 m/s), 12 m from rest
// take 4 s on a free road.
TEST(TimeToClear, AFreeRoadOrAFarLeaderLeavesItsOwnPace) {
  const IdmParams idm;
  EXPECT_NEAR(time_to_clear(Obstruction{}, idm, 0.0, 12.0), 4.0, 1e-12);
  // At 2 m/s it must get to 12 + 2 + 3 = 17 m ahead of the front: 30 m away it already is.
  EXPECT_NEAR(time_to_clear(vehicle_ahead(30.0, 2.0), idm, 0.0, 12.0), 4.0, 1e-12);
  // Standing 20 m away: 12 m on, 8 m remain, more than s0.
  EXPECT_NEAR(time_to_clear(vehicle_ahead(20.0, 0.0), idm, 0.0, 12.0), 4.0, 1e-12);
}

TEST(TimeToClear, ASlowLeaderSetsThePace) {
  const IdmParams idm;
  // 5 m ahead at 2 m/s: it must go 12 + 2 + 3 - 5 = 12 m first, 6 s, later than our own 4 s.
  EXPECT_NEAR(time_to_clear(vehicle_ahead(5.0, 2.0), idm, 0.0, 12.0), 6.0, 1e-12);
  // 10 m ahead: 7 m, 3.5 s, sooner than our own pace, which then counts.
  EXPECT_NEAR(time_to_clear(vehicle_ahead(10.0, 2.0), idm, 0.0, 12.0), 4.0, 1e-12);
  // Standing within reach: never clear.
  EXPECT_TRUE(std::isinf(time_to_clear(vehicle_ahead(10.0, 0.0), idm, 0.0, 12.0)));
  EXPECT_TRUE(std::isinf(time_to_clear(vehicle_ahead(10.0, -0.5), idm, 0.0, 12.0)));
}

TEST(TimeToClear, PedestriansAndPredictedEntriesAreLeftToTheCorridor) {
  const IdmParams idm;
  Obstruction walker = vehicle_ahead(3.0, 0.0);
  walker.cls = ActorClass::kPedestrian;
  EXPECT_NEAR(time_to_clear(walker, idm, 0.0, 12.0), 4.0, 1e-12);
  Obstruction crossing = vehicle_ahead(3.0, 0.0);
  crossing.predicted = true;
  EXPECT_NEAR(time_to_clear(crossing, idm, 0.0, 12.0), 4.0, 1e-12);
}

// At 10 m/s behind a road user at the same speed, the IDM's wanted gap is s0 + v T = 17 m and
// its braking term a_max (17 / gap)^2: at or under the comfortable 2 m/s^2 from a gap of
// 17 / sqrt(4 / 3) = 14.72 m on.
TEST(RoomToFollow, TheIdmBrakingTermDecides) {
  const IdmParams idm;
  EXPECT_TRUE(room_to_follow(vehicle_ahead(15.0, 10.0), idm, 10.0, kBicycle));
  EXPECT_FALSE(room_to_follow(vehicle_ahead(14.0, 10.0), idm, 10.0, kBicycle));
  // A standing car 14 m ahead at 11 m/s (the expert's swing-back of expert_test) is far too close.
  EXPECT_FALSE(room_to_follow(vehicle_ahead(14.0, 0.0), idm, 11.0, kBicycle));
  EXPECT_TRUE(room_to_follow(vehicle_ahead(200.0, 0.0), idm, 11.0, kBicycle));
}

TEST(RoomToFollow, NobodyAheadThePassedBicycleOrAPredictedEntryLeaveRoom) {
  const IdmParams idm;
  EXPECT_TRUE(room_to_follow(Obstruction{}, idm, 10.0, kBicycle));
  Obstruction bicycle = vehicle_ahead(3.0, 4.0);
  bicycle.id = kBicycle;
  EXPECT_TRUE(room_to_follow(bicycle, idm, 10.0, kBicycle));
  Obstruction crossing = vehicle_ahead(3.0, 0.0);
  crossing.predicted = true;
  EXPECT_TRUE(room_to_follow(crossing, idm, 10.0, kBicycle));
}

}  // namespace
}  // namespace s2d::sim
