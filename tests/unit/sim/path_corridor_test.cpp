#include "s2d/sim_harness/path_corridor.hpp"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace s2d::sim
