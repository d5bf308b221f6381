#include "s2d/sim_harness/road_network.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace s2d::sim {
namespace {

constexpr double kPi = std::numbers::pi;

Lane straight_lane(int id, Vec2 from, Vec2 to) {
  Lane lane;
  lane.id = id;
  lane.points = resample(std::vector<Vec2>{from, to}, kMaxLaneSpacing);
  lane.width = 3.5;
  return lane;
}

void link(std::vector<Lane>& lanes, int from, int to) {
  lanes[static_cast<std::size_t>(from)].successors.push_back(to);
  lanes[static_cast<std::size_t>(to)].predecessors.push_back(from);
}

// Lane 0 runs east along y = 0, lane 1 west along y = 3.5: a two-lane road by hand.
RoadNetwork two_way_road() {
  RoadNetworkParts parts;
  parts.lanes.push_back(straight_lane(0, {0, 0}, {100, 0}));
  parts.lanes.push_back(straight_lane(1, {100, 3.5}, {0, 3.5}));
  auto net = RoadNetwork::create(std::move(parts));
  EXPECT_TRUE(net.has_value()) << net.error().message;
  return std::move(*net);
}

TEST(RoadNetwork, NearestLaneOnAStraightLaneByHand) {
  const RoadNetwork net = two_way_road();
  const LanePosition on = net.nearest_lane(Pose2{30.0, 0.5, 0.0});
  EXPECT_EQ(on.lane, 0);
  EXPECT_NEAR(on.station, 30.0, 1e-9);
  EXPECT_NEAR(on.lateral, 0.5, 1e-9);  // left of an eastbound lane is north
  EXPECT_NEAR(on.heading_error, 0.0, 1e-12);

  const LanePosition right = net.nearest_lane(Pose2{42.0, -1.0, 0.2});
  EXPECT_EQ(right.lane, 0);
  EXPECT_NEAR(right.lateral, -1.0, 1e-9);
  EXPECT_NEAR(right.heading_error, 0.2, 1e-12);

  // Westbound lane: its left is south, and a pose facing east is pi off.
  const LanePosition west = net.nearest_lane(Pose2{70.0, 3.0, kPi});
  EXPECT_EQ(west.lane, 1);
  EXPECT_NEAR(west.station, 30.0, 1e-9);
  EXPECT_NEAR(west.lateral, 0.5, 1e-9);
  EXPECT_NEAR(std::abs(net.project(1, Pose2{70.0, 3.0, 0.1}).heading_error), kPi - 0.1, 1e-9);
}

TEST(RoadNetwork, NearestLanePrefersTheAlignedLane) {
  const RoadNetwork net = two_way_road();
  // 1.5 m from lane 0 and 2 m from lane 1, but driving west: it is on lane 1, overtaking.
  EXPECT_EQ(net.nearest_lane(Pose2{30.0, 1.5, kPi}).lane, 1);
  EXPECT_EQ(net.nearest_lane(Pose2{30.0, 1.5, 0.0}).lane, 0);
  // Without a heading the nearer one wins.
  EXPECT_EQ(net.nearest_lane(Vec2{30.0, 1.5}).lane, 0);
  EXPECT_EQ(net.nearest_lane(Vec2{30.0, 2.0}).lane, 1);
}

TEST(RoadNetwork, NearestLaneRangeAndEnds) {
  const RoadNetwork net = two_way_road();
  EXPECT_EQ(net.nearest_lane(Vec2{30.0, 20.0}).lane, -1);
  EXPECT_EQ(net.nearest_lane(Vec2{30.0, 20.0}, 30.0).lane, 1);
  const LanePosition past = net.nearest_lane(Pose2{104.0, 0.0, 0.0});
  EXPECT_EQ(past.lane, 0);
  EXPECT_NEAR(past.station, 100.0, 1e-9);  // clamped to the end
  EXPECT_NEAR(past.distance, 4.0, 1e-9);
}

TEST(RoadNetwork, PointAndHeadingAtAStation) {
  const RoadNetwork net = two_way_road();
  EXPECT_NEAR(net.lane(0).length(), 100.0, 1e-9);
  const Pose2 p = net.pose_at(0, 42.25);
  EXPECT_NEAR(p.x, 42.25, 1e-9);
  EXPECT_NEAR(p.y, 0.0, 1e-12);
  EXPECT_NEAR(p.yaw, 0.0, 1e-12);
  EXPECT_NEAR(net.point_at(0, -5.0).x, 0.0, 1e-12);  // clamped
  EXPECT_NEAR(net.point_at(1, 10.0).x, 90.0, 1e-9);
  EXPECT_NEAR(std::abs(net.heading_at(1, 10.0)), kPi, 1e-12);
}

TEST(RoadNetwork, HeadingFollowsACurve) {
  // A quarter circle of radius 10 m, counter-clockwise from (10, 0) to (0, 10).
  RoadNetworkParts parts;
  Lane arc;
  arc.id = 0;
  std::vector<Vec2> dense;
  for (int k = 0; k <= 200; ++k) {
    const double a = 0.5 * kPi * k / 200.0;
    dense.push_back({10.0 * std::cos(a), 10.0 * std::sin(a)});
  }
  arc.points = resample(dense, kMaxLaneSpacing);
  parts.lanes.push_back(arc);
  auto net = RoadNetwork::create(std::move(parts));
  ASSERT_TRUE(net.has_value()) << net.error().message;
  const double len = net->lane(0).length();
  EXPECT_NEAR(len, 5.0 * kPi, 0.01);
  const Pose2 mid = net->pose_at(0, 0.5 * len);
  EXPECT_NEAR(mid.x, 10.0 * std::cos(kPi / 4), 0.01);
  EXPECT_NEAR(mid.yaw, kPi / 4 + kPi / 2, 0.01);
  // Inside the curve is left of the driving direction.
  EXPECT_GT(net->nearest_lane(Vec2{6.0, 6.0}).lateral, 0.0);
}

TEST(RoadNetwork, RasterMarksLaneFootprints) {
  const RoadNetwork net = two_way_road();
  const DrivableRaster& r = net.raster();
  EXPECT_DOUBLE_EQ(r.cell(), 0.5);
  EXPECT_TRUE(net.is_drivable({30.2, 1.2}));
  EXPECT_TRUE(net.is_drivable({30.2, -1.4}));
  EXPECT_FALSE(net.is_drivable({30.2, -2.4}));
  EXPECT_FALSE(net.is_drivable({30.2, 5.9}));
  EXPECT_FALSE(net.is_drivable({130.0, 0.0}));  // outside the raster
  ASSERT_EQ(r.lanes_at({30.2, 0.1}).size(), 1u);
  EXPECT_EQ(r.lanes_at({30.2, 0.1})[0], 0);
  // The cell centred on the line between the lanes is in both footprints.
  const auto both = r.lanes_at({30.2, 1.75});
  ASSERT_EQ(both.size(), 2u);
  EXPECT_EQ(both[0], 0);
  EXPECT_EQ(both[1], 1);
}

// A -> (B | C) -> D, where B bows out and C runs straight: the route takes C.
RoadNetwork diamond() {
  RoadNetworkParts parts;
  parts.lanes.push_back(straight_lane(0, {0, 0}, {10, 0}));
  Lane b;
  b.id = 1;
  b.points = resample(std::vector<Vec2>{{10, 0}, {20, 10}, {30, 0}}, kMaxLaneSpacing);
  parts.lanes.push_back(b);
  parts.lanes.push_back(straight_lane(2, {10, 0}, {30, 0}));
  parts.lanes.push_back(straight_lane(3, {30, 0}, {40, 0}));
  link(parts.lanes, 0, 1);
  link(parts.lanes, 0, 2);
  link(parts.lanes, 1, 3);
  link(parts.lanes, 2, 3);
  auto net = RoadNetwork::create(std::move(parts));
  EXPECT_TRUE(net.has_value()) << net.error().message;
  return std::move(*net);
}

TEST(RoadNetwork, RouteTakesTheShortestBranch) {
  const RoadNetwork net = diamond();
  auto route = net.route(LanePoint{0, 2.0}, LanePoint{3, 5.0});
  ASSERT_TRUE(route.has_value()) << route.error().message;
  EXPECT_EQ(route->lanes, (std::vector<int>{0, 2, 3}));
  EXPECT_NEAR(route->length, 8.0 + 20.0 + 5.0, 1e-9);
  ASSERT_EQ(route->polyline.size(), route->point_lanes.size());
  EXPECT_NEAR(route->polyline.front().x, 2.0, 1e-9);
  EXPECT_NEAR(route->polyline.back().x, 35.0, 1e-9);
  for (std::size_t i = 1; i < route->polyline.size(); ++i) {
    const double step = norm(route->polyline[i] - route->polyline[i - 1]);
    EXPECT_GT(step, 1e-9);
    EXPECT_LE(step, kMaxLaneSpacing + 1e-9);
  }
  // From poses: snapped to the lanes.
  auto from_poses = net.route(Pose2{2.0, 0.3, 0.0}, Pose2{35.0, -0.2, 0.0});
  ASSERT_TRUE(from_poses.has_value());
  EXPECT_EQ(from_poses->lanes, route->lanes);
}

TEST(RoadNetwork, RouteAlongOneLaneAndImpossibleRoutes) {
  const RoadNetwork net = diamond();
  auto along = net.route(LanePoint{2, 3.0}, LanePoint{2, 9.0});
  ASSERT_TRUE(along.has_value());
  EXPECT_EQ(along->lanes, std::vector<int>{2});
  EXPECT_NEAR(along->length, 6.0, 1e-9);
  // Behind the start on a graph without loops: no way back.
  auto back = net.route(LanePoint{2, 9.0}, LanePoint{2, 3.0});
  ASSERT_FALSE(back.has_value());
  EXPECT_NE(back.error().message.find("no route"), std::string::npos) << back.error().message;
  auto off_road = net.route(Pose2{2.0, 40.0, 0.0}, Pose2{35.0, 0.0, 0.0});
  ASSERT_FALSE(off_road.has_value());
  EXPECT_NE(off_road.error().message.find("route start"), std::string::npos) << off_road.error().message;
}

TEST(RoadNetwork, CreateRejectsBadParts) {
  {
    RoadNetworkParts parts;
    Lane coarse;
    coarse.id = 0;
    coarse.points = {{0, 0}, {2, 0}};
    parts.lanes.push_back(coarse);
    auto net = RoadNetwork::create(std::move(parts));
    ASSERT_FALSE(net.has_value());
    EXPECT_NE(net.error().message.find("apart"), std::string::npos) << net.error().message;
  }
  {
    RoadNetworkParts parts;
    parts.lanes.push_back(straight_lane(0, {0, 0}, {10, 0}));
    parts.lanes.push_back(straight_lane(1, {10, 0}, {20, 0}));
    parts.lanes[0].successors = {1};  // lane 1 does not list 0 as its predecessor
    auto net = RoadNetwork::create(std::move(parts));
    ASSERT_FALSE(net.has_value());
    EXPECT_NE(net.error().message.find("predecessor"), std::string::npos) << net.error().message;
  }
  {
    RoadNetworkParts parts;
    parts.lanes.push_back(straight_lane(3, {0, 0}, {10, 0}));
    EXPECT_FALSE(RoadNetwork::create(std::move(parts)).has_value());
  }
}

TEST(Polyline, ResampleKeepsEndsAndSpacing) {
  const std::vector<Vec2> line{{0, 0}, {3, 0}, {3, 4.1}};
  const std::vector<Vec2> r = resample(line, 0.5);
  EXPECT_EQ(r.front(), line.front());
  EXPECT_EQ(r.back(), line.back());
  const std::vector<double> s = cumulative_length(r);
  EXPECT_NEAR(s.back(), 7.1, 0.15);  // chords cut the corner by less than a sample
  for (std::size_t i = 1; i < r.size(); ++i) EXPECT_LE(s[i] - s[i - 1], 0.5 + 1e-12);
  EXPECT_NEAR(distance_to_polyline({1.0, 1.0}, line), 1.0, 1e-12);
  EXPECT_NEAR(distance_to_segment({5.0, 0.0}, {0, 0}, {3, 0}), 2.0, 1e-12);
}

}  // namespace
}  // namespace s2d::sim
