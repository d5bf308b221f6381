#include "s2d/sim_harness/random.hpp"
#include "s2d/sim_harness/town.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <queue>

namespace s2d::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

std::size_t idx(int i) { return static_cast<std::size_t>(i); }

double distance_to_box(Vec2 p, const Box3& box) {
  const Vec2 l = box.pose.to_local(p);
  return std::hypot(std::max(std::abs(l.x) - 0.5 * box.length, 0.0), std::max(std::abs(l.y) - 0.5 * box.width, 0.0));
}

double distance_to_sidewalks(const RoadNetwork& net, Vec2 p) {
  double best = 1e300;
  for (const Sidewalk& s : net.sidewalks()) best = std::min(best, distance_to_polyline(p, s.points));
  return best;
}

const Town& default_town() {
  static const Town town = [] {
    const auto t0 = std::chrono::steady_clock::now();
    auto t = generate_town(TownSpec{}, 1);
    const auto t1 = std::chrono::steady_clock::now();
    if (!t) {
      ADD_FAILURE() << t.error().message;
      return Town{};
    }
    std::printf("[ town     ] default town, seed 1, generated in %.0f ms\n", std::chrono::duration<double, std::milli>(t1 - t0).count());
    return std::move(*t);
  }();
  return town;
}

// Invariants every generated town must hold, for any spec and seed.
void expect_lanes_continuous(const RoadNetwork& net) {
  int checked = 0;
  for (const Lane& lane : net.lanes()) {
    for (int s : lane.successors) {
      const Lane& next = net.lane(s);
      EXPECT_LE(norm(next.points.front() - lane.points.back()), 0.1) << "lane " << lane.id << " -> " << s;
      EXPECT_LE(std::abs(wrap_angle(next.headings.front() - lane.headings.back())), 5.0 * kDeg) << "lane " << lane.id << " -> " << s;
      ++checked;
    }
    // Inside a lane too: no kinks.
    for (std::size_t i = 1; i < lane.headings.size(); ++i)
      ASSERT_LE(std::abs(wrap_angle(lane.headings[i] - lane.headings[i - 1])), 10.0 * kDeg) << "lane " << lane.id << " at point " << i;
    EXPECT_FALSE(lane.successors.empty()) << "lane " << lane.id << " is a dead end";
    EXPECT_FALSE(lane.predecessors.empty()) << "lane " << lane.id << " cannot be entered";
  }
  EXPECT_GT(checked, 0);
}

void expect_clear_of_obstacles(const Town& town) {
  const RoadNetwork& net = town.network;
  for (const StaticObstacle& o : town.obstacles) {
    for (const Lane& lane : net.lanes())
      for (Vec2 p : lane.points)
        ASSERT_GT(distance_to_box(p, o.box), 0.5 * lane.width - 1e-9)
            << obstacle_kind_name(o.kind) << " " << o.id << " covers lane " << lane.id << " at (" << p.x << ", " << p.y << ")";
    for (const Sidewalk& s : net.sidewalks())
      for (Vec2 p : s.points)
        ASSERT_GT(distance_to_box(p, o.box), 0.5 * s.width - 0.05) << obstacle_kind_name(o.kind) << " " << o.id << " is on sidewalk " << s.id;
  }
}

void expect_sidewalks_off_road(const RoadNetwork& net) {
  for (const Sidewalk& s : net.sidewalks())
    for (Vec2 p : s.points) {
      ASSERT_FALSE(net.is_drivable(p)) << "sidewalk " << s.id << " at (" << p.x << ", " << p.y << ")";
      // The inner edge of the footway, too, keeps off the lanes.
      const LanePosition near = net.nearest_lane(p, 10.0);
      ASSERT_GE(near.lane, 0) << "sidewalk " << s.id << " is far from every lane";
      ASSERT_GE(near.distance, 0.5 * net.lane(near.lane).width + 0.5 * s.width - 0.05) << "sidewalk " << s.id;
    }
}

// Every lane reaches every other: routes between any two points exist.
void expect_strongly_connected(const RoadNetwork& net) {
  for (bool forward : {true, false}) {
    std::vector<char> seen(net.lanes().size(), 0);
    std::queue<int> open;
    open.push(0);
    seen[0] = 1;
    while (!open.empty()) {
      const Lane& l = net.lane(open.front());
      open.pop();
      for (int n : forward ? l.successors : l.predecessors)
        if (!seen[idx(n)]) {
          seen[idx(n)] = 1;
          open.push(n);
        }
    }
    EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), static_cast<long>(seen.size())) << (forward ? "forward" : "backward");
  }
}

TEST(Town, DefaultTownSize) {
  const Town& town = default_town();
  const TownSummary s = town.summary();
  std::printf("[ town     ] %d roads, %d road lanes + %d connectors, %.2f km of lanes (%.2f km without connectors)\n", s.roads, s.road_lanes,
              s.connector_lanes, s.lane_km, s.road_lane_km);
  std::printf("[ town     ] %d intersections (%d 4-way, %d T), %d crossings at intersections + %d mid-block, %.2f km of sidewalk\n",
              s.intersections_four_way + s.intersections_t, s.intersections_four_way, s.intersections_t, s.crossings_at_intersections,
              s.crossings_mid_block, s.sidewalk_km);
  std::printf("[ town     ] %d buildings, %d walls, %d parked cars, %d parked trucks, %d RSUs; extent %.0f x %.0f m\n", s.buildings, s.walls,
              s.parked_cars, s.parked_trucks, s.rsus, s.extent.max.x - s.extent.min.x, s.extent.max.y - s.extent.min.y);
  // 5 x 5 grid nodes less the four rounded corners; one interior segment left out.
  EXPECT_EQ(s.intersections_four_way + s.intersections_t, 21);
  EXPECT_EQ(s.intersections_four_way, 7);
  EXPECT_EQ(s.intersections_t, 14);
  EXPECT_GT(s.road_lane_km, 4.0);
  EXPECT_GE(s.buildings, 20);
  EXPECT_GT(s.parked_cars + s.parked_trucks, 10);
  EXPECT_GT(s.parked_trucks, 0);
  EXPECT_EQ(s.rsus, 4);
  EXPECT_EQ(s.crossings_mid_block, 4);
}

TEST(Town, LanesAreContinuous) {
  expect_lanes_continuous(default_town().network);
  expect_strongly_connected(default_town().network);
}

TEST(Town, ConnectorsForEveryMovementAtEveryIntersection) {
  const RoadNetwork& net = default_town().network;
  int straight = 0, left = 0, right = 0;
  for (const Intersection& x : net.intersections()) {
    EXPECT_EQ(x.arms.size(), x.kind == IntersectionKind::kFourWay ? 4u : 3u);
    for (const IntersectionArm& in : x.arms)
      for (const IntersectionArm& out : x.arms) {
        if (&in == &out) continue;
        const Vec2 travel = -1.0 * in.direction;
        const double c = cross(travel, out.direction), d = dot(travel, out.direction);
        const Movement expected = d > 0.7 ? Movement::kStraight : c > 0.0 ? Movement::kLeft : Movement::kRight;
        int found = 0;
        for (int id : x.connectors) {
          const Lane& con = net.lane(id);
          const bool from_in = std::find(in.incoming.begin(), in.incoming.end(), con.predecessors[0]) != in.incoming.end();
          const bool to_out = std::find(out.outgoing.begin(), out.outgoing.end(), con.successors[0]) != out.outgoing.end();
          if (from_in && to_out) {
            EXPECT_EQ(con.movement, expected) << "intersection " << x.id;
            ++found;
          }
        }
        EXPECT_GE(found, 1) << "intersection " << x.id << ": no connector from road " << in.road << " to road " << out.road;
        // Every lane of a multi-lane approach goes straight on.
        if (expected == Movement::kStraight) {
          EXPECT_EQ(found, static_cast<int>(std::min(in.incoming.size(), out.outgoing.size())));
        }
        (expected == Movement::kStraight ? straight : expected == Movement::kLeft ? left : right) += found;
      }
    for (int id : x.connectors) {
      const Lane& con = net.lane(id);
      EXPECT_EQ(con.intersection, x.id);
      ASSERT_EQ(con.predecessors.size(), 1u);
      ASSERT_EQ(con.successors.size(), 1u);
    }
  }
  EXPECT_GT(straight, 0);
  EXPECT_GT(left, 0);
  EXPECT_GT(right, 0);
}

TEST(Town, ConflictsAreSymmetricAndCrossingPathsConflict) {
  const RoadNetwork& net = default_town().network;
  for (const Intersection& x : net.intersections()) {
    for (const auto& [a, b] : x.conflicts) {
      EXPECT_LT(a, b);
      EXPECT_EQ(net.lane(a).intersection, x.id);
      EXPECT_EQ(net.lane(b).intersection, x.id);
      const auto& ca = net.lane(a).conflicts;
      const auto& cb = net.lane(b).conflicts;
      EXPECT_NE(std::find(ca.begin(), ca.end(), b), ca.end());
      EXPECT_NE(std::find(cb.begin(), cb.end(), a), cb.end());
    }
    // Straight on from two perpendicular arms always crosses.
    for (int a : x.connectors)
      for (int b : x.connectors) {
        const Lane &la = net.lane(a), &lb = net.lane(b);
        if (la.movement != Movement::kStraight || lb.movement != Movement::kStraight) continue;
        if (std::abs(std::cos(la.headings.front() - lb.headings.front())) > 0.1) continue;
        EXPECT_NE(std::find(la.conflicts.begin(), la.conflicts.end(), b), la.conflicts.end()) << "intersection " << x.id;
      }
    // A right turn and the straight from the same lane only diverge.
    for (int a : x.connectors)
      for (int b : x.connectors)
        if (a != b && net.lane(a).predecessors == net.lane(b).predecessors) {
          const auto& ca = net.lane(a).conflicts;
          EXPECT_EQ(std::find(ca.begin(), ca.end(), b), ca.end());
        }
  }
}

TEST(Town, MultiLaneArterialsAndCurves) {
  const Town& town = default_town();
  const RoadNetwork& net = town.network;
  int arterials = 0, bends = 0, bows = 0;
  for (const Road& road : net.roads()) {
    if (road.arterial) {
      ++arterials;
      ASSERT_EQ(road.forward_lanes.size(), 2u);
      const Lane& kerb = net.lane(road.forward_lanes[0]);
      EXPECT_EQ(kerb.left_neighbour, road.forward_lanes[1]);
      EXPECT_EQ(net.lane(road.forward_lanes[1]).right_neighbour, kerb.id);
      // Numbered from the kerb in both directions: lane 0 runs 1.5 lane widths from the
      // centre line, lane 1 half a width (mirrored, passes went into the oncoming lane).
      for (const std::vector<int>* lanes : {&road.forward_lanes, &road.backward_lanes})
        for (std::size_t l = 0; l < 2; ++l) {
          const Lane& lane = net.lane((*lanes)[l]);
          const double expected = (l == 0 ? 1.5 : 0.5) * lane.width;
          EXPECT_NEAR(distance_to_polyline(lane.points[lane.points.size() / 2], road.reference), expected, 0.05)
              << "road " << road.id << " lane " << lane.id;
        }
    }
    const Lane& lane = net.lane(road.forward_lanes[0]);
    const double turn = std::abs(wrap_angle(lane.headings.back() - lane.headings.front()));
    if (turn > 80.0 * kDeg) ++bends;  // the ring road's rounded corners
    double off_chord = 0.0;
    for (Vec2 p : road.reference) off_chord = std::max(off_chord, distance_to_segment(p, road.reference.front(), road.reference.back()));
    if (turn < 1.0 * kDeg && off_chord > 0.45 * town.spec.curve_bulge) ++bows;  // bowed ring-road segments
  }
  EXPECT_EQ(arterials, 8);  // one north-south and one east-west interior line, four segments each
  EXPECT_EQ(bends, 4);
  EXPECT_EQ(bows, town.spec.curved_segments);
}

TEST(Town, NoLaneCentreLineInsideAnObstacle) {
  const Town& town = default_town();
  for (const StaticObstacle& o : town.obstacles)
    for (const Lane& lane : town.network.lanes())
      for (Vec2 p : lane.points) ASSERT_FALSE(o.box.contains(p)) << obstacle_kind_name(o.kind) << " " << o.id << " on lane " << lane.id;
  expect_clear_of_obstacles(town);
}

TEST(Town, SidewalksOutsideTheDrivableArea) { expect_sidewalks_off_road(default_town().network); }

TEST(Town, OccludersAreWhereTheyShouldBe) {
  const Town& town = default_town();
  const RoadNetwork& net = town.network;
  for (const StaticObstacle& o : town.obstacles) {
    // Corners pulled in by more than half a raster cell's diagonal, so the raster's
    // resolution does not decide (the exact footprint test is expect_clear_of_obstacles).
    const double hl = std::max(0.5 * o.box.length - 0.4, 0.0), hw = std::max(0.5 * o.box.width - 0.4, 0.0);
    for (Vec2 local : {Vec2{hl, hw}, Vec2{-hl, hw}, Vec2{-hl, -hw}, Vec2{hl, -hw}})
      ASSERT_FALSE(net.is_drivable(o.box.pose.to_parent(local))) << obstacle_kind_name(o.kind) << " " << o.id;
    ASSERT_FALSE(net.is_drivable(o.box.pose.position()));
    switch (o.kind) {
      case ObstacleKind::kBuilding:
        EXPECT_GE(o.box.height, town.spec.building_height_min);
        EXPECT_LE(o.box.height, town.spec.building_height_max);
        // Set back from the back of the sidewalk (a little less where the footway rounds a kerb corner).
        for (const Sidewalk& w : net.sidewalks())
          for (Vec2 p : w.points) ASSERT_GE(distance_to_box(p, o.box), 0.5 * w.width + 1.0) << "building " << o.id << ", sidewalk " << w.id;
        break;
      case ObstacleKind::kParkedCar:
      case ObstacleKind::kParkedTruck: {
        // Along a kerb: beside a lane, parallel to it.
        const LanePosition at = net.nearest_lane(o.box.pose, 4.0);
        ASSERT_GE(at.lane, 0) << "parked vehicle " << o.id << " is not beside a lane";
        EXPECT_LT(std::abs(at.heading_error), 1.0 * kDeg);
        EXPECT_NEAR(std::abs(at.lateral), 0.5 * town.spec.lane_width + 0.5 * town.spec.parking_width, 0.15);
        break;
      }
      case ObstacleKind::kWall: EXPECT_LE(o.box.width, 0.5); break;
    }
  }
  for (std::size_t i = 0; i < town.obstacles.size(); ++i)
    for (std::size_t k = i + 1; k < town.obstacles.size(); ++k)
      if (town.obstacles[i].kind != ObstacleKind::kWall && town.obstacles[k].kind != ObstacleKind::kWall) {
        EXPECT_FALSE(footprints_overlap(town.obstacles[i].box, town.obstacles[k].box)) << i << " and " << k;
      }
}

TEST(Town, CrossingsJoinSidewalksAcrossLanes) {
  const Town& town = default_town();
  const RoadNetwork& net = town.network;
  int at_intersections = 0;
  for (const Intersection& x : net.intersections()) at_intersections += static_cast<int>(x.arms.size());
  EXPECT_EQ(town.summary().crossings_at_intersections, at_intersections);
  for (const Crossing& c : net.crossings()) {
    EXPECT_LE(distance_to_sidewalks(net, c.a), 0.5 * town.spec.sidewalk_width) << "crossing " << c.id;
    EXPECT_LE(distance_to_sidewalks(net, c.b), 0.5 * town.spec.sidewalk_width) << "crossing " << c.id;
    EXPECT_TRUE(net.is_drivable(0.5 * (c.a + c.b))) << "crossing " << c.id;
    const LanePosition mid = net.nearest_lane(0.5 * (c.a + c.b));
    EXPECT_FALSE(net.lane(mid.lane).is_connector()) << "crossing " << c.id << " lies inside an intersection";
  }
}

TEST(Town, RsusStandOnPolesAtIntersectionCorners) {
  const Town& town = default_town();
  for (const RsuSite& rsu : town.rsus) {
    const Intersection& x = town.network.intersections()[idx(rsu.intersection)];
    EXPECT_LT(norm(rsu.pose.position() - x.centre), 25.0);
    EXPECT_GE(rsu.height, town.spec.rsu_height_min);
    EXPECT_LE(rsu.height, town.spec.rsu_height_max);
    EXPECT_FALSE(town.network.is_drivable(rsu.pose.position()));
    EXPECT_LE(distance_to_sidewalks(town.network, rsu.pose.position()), 0.5 * town.spec.sidewalk_width);
    const Vec2 ahead = rsu.pose.to_local(x.centre);
    EXPECT_GT(ahead.x, 0.0);
    EXPECT_NEAR(ahead.y, 0.0, 1e-9);
  }
}

TEST(Town, RasterAgreesWithLanes) {
  const RoadNetwork& net = default_town().network;
  const DrivableRaster& r = net.raster();
  for (const Lane& lane : net.lanes())
    for (Vec2 p : lane.points) {
      const auto here = r.lanes_at(p);
      ASSERT_TRUE(std::binary_search(here.begin(), here.end(), lane.id)) << "lane " << lane.id;
    }
  // Every 7th cell against a brute-force look at the lanes (near their bounding boxes).
  std::vector<Bounds2> boxes;
  for (const Lane& lane : net.lanes()) {
    Bounds2 b{lane.points[0], lane.points[0]};
    for (Vec2 p : lane.points) {
      b.min = {std::min(b.min.x, p.x), std::min(b.min.y, p.y)};
      b.max = {std::max(b.max.x, p.x), std::max(b.max.y, p.y)};
    }
    boxes.push_back(b);
  }
  std::size_t checked = 0, drivable = 0;
  for (int row = 0; row < r.rows(); row += 7)
    for (int col = 0; col < r.cols(); col += 7) {
      const Vec2 c = r.cell_centre(col, row);
      std::vector<int> expected;
      for (const Lane& lane : net.lanes()) {
        const Bounds2& b = boxes[idx(lane.id)];
        const double h = 0.5 * lane.width;
        if (c.x < b.min.x - h || c.x > b.max.x + h || c.y < b.min.y - h || c.y > b.max.y + h) continue;
        if (distance_to_polyline(c, lane.points) <= h) expected.push_back(lane.id);
      }
      const auto got = r.lanes_in_cell(col, row);
      ASSERT_EQ(std::vector<int>(got.begin(), got.end()), expected) << "cell " << col << ", " << row;
      ++checked;
      drivable += expected.empty() ? 0u : 1u;
    }
  EXPECT_GT(drivable, 100u);
  EXPECT_LT(drivable, checked);
  // The raster's drivable area is about the lanes' area.
  double area = 0.0;
  for (const Lane& lane : net.lanes()) area += lane.length() * lane.width;
  const double cells = static_cast<double>(r.drivable_cells()) * r.cell() * r.cell();
  EXPECT_LT(cells, area);  // lanes overlap inside intersections
  EXPECT_GT(cells, 0.7 * area);
}

TEST(Town, RoutesBetweenFarPointsAreContinuousAndDrivable) {
  const Town& town = default_town();
  const RoadNetwork& net = town.network;
  const std::vector<LanePoint> spawns = town.vehicle_spawn_points();
  ASSERT_GT(spawns.size(), 100u);
  Rng rng(11);
  for (int k = 0; k < 20; ++k) {
    const LanePoint a = spawns[idx(rng.integer(0, static_cast<int>(spawns.size()) - 1))];
    // The spawn point farthest from a: the other side of town.
    LanePoint b = a;
    double far = 0.0;
    for (const LanePoint& s : spawns) {
      const double d = norm(net.point_at(s.lane, s.station) - net.point_at(a.lane, a.station));
      if (d > far) {
        far = d;
        b = s;
      }
    }
    const auto route = net.route(net.pose_at(a.lane, a.station), net.pose_at(b.lane, b.station));
    ASSERT_TRUE(route.has_value()) << route.error().message;
    EXPECT_GT(far, 200.0);
    EXPECT_GE(route->length, far);
    EXPECT_EQ(route->lanes.front(), a.lane);
    EXPECT_EQ(route->lanes.back(), b.lane);
    for (std::size_t i = 1; i < route->lanes.size(); ++i) {
      const auto& succ = net.lane(route->lanes[i - 1]).successors;
      ASSERT_NE(std::find(succ.begin(), succ.end(), route->lanes[i]), succ.end());
    }
    EXPECT_LE(norm(route->polyline.front() - net.point_at(a.lane, a.station)), 1e-6);
    EXPECT_LE(norm(route->polyline.back() - net.point_at(b.lane, b.station)), 1e-6);
    double length = 0.0;
    for (std::size_t i = 0; i < route->polyline.size(); ++i) {
      ASSERT_TRUE(net.is_drivable(route->polyline[i]));
      if (i == 0) continue;
      const double step = norm(route->polyline[i] - route->polyline[i - 1]);
      ASSERT_LE(step, kMaxLaneSpacing + 1e-6);
      length += step;
    }
    EXPECT_NEAR(length, route->length, 0.01 * route->length);
    // Deterministic: the same query gives the same route.
    const auto again = net.route(net.pose_at(a.lane, a.station), net.pose_at(b.lane, b.station));
    EXPECT_EQ(again->lanes, route->lanes);
    EXPECT_EQ(again->polyline, route->polyline);
  }
}

TEST(Town, SpawnHelpers) {
  const Town& town = default_town();
  const RoadNetwork& net = town.network;
  for (const LanePoint& p : town.vehicle_spawn_points()) {
    ASSERT_FALSE(net.lane(p.lane).is_connector());
    ASSERT_TRUE(net.is_drivable(net.point_at(p.lane, p.station)));
    ASSERT_TRUE(town.crossings_near(net.point_at(p.lane, p.station), 4.0).empty());
  }
  const auto walks = town.sidewalk_points(5.0);
  EXPECT_GT(walks.size(), 500u);
  for (const SidewalkPoint& w : walks) ASSERT_FALSE(net.is_drivable(w.pose.position()));
  const Intersection& x = net.intersections()[0];
  const auto near = town.crossings_near(x.centre, 20.0);
  ASSERT_EQ(near.size(), x.arms.size());
  for (std::size_t i = 1; i < near.size(); ++i) {
    const Crossing &a = net.crossings()[idx(near[i - 1])], &b = net.crossings()[idx(near[i])];
    EXPECT_LE(distance_to_segment(x.centre, a.a, a.b), distance_to_segment(x.centre, b.a, b.b));
  }
  EXPECT_TRUE(town.crossings_near({-500.0, -500.0}, 20.0).empty());
}

TEST(Town, SameSpecAndSeedGiveTheSameTown) {
  auto a = generate_town(TownSpec{}, 7);
  auto b = generate_town(TownSpec{}, 7);
  ASSERT_TRUE(a.has_value() && b.has_value());
  // Field by field, every double compared exactly: lanes, links, conflicts, raster, occluders.
  EXPECT_TRUE(*a == *b);
  EXPECT_TRUE(a->network.raster() == b->network.raster());
  EXPECT_EQ(a->obstacles, b->obstacles);
  EXPECT_EQ(a->rsus, b->rsus);
}

TEST(Town, DifferentSeedsGiveDifferentTowns) {
  auto a = generate_town(TownSpec{}, 7);
  auto b = generate_town(TownSpec{}, 8);
  ASSERT_TRUE(a.has_value() && b.has_value());
  EXPECT_FALSE(*a == *b);
  EXPECT_NE(a->network.lanes()[0].points, b->network.lanes()[0].points);  // the grid moves
  EXPECT_NE(a->obstacles, b->obstacles);
}

TEST(Town, OtherSpecsAndSeedsHoldTheInvariants) {
  TownSpec small;
  small.blocks_x = 3;
  small.blocks_y = 2;
  small.arterials_y = 0;
  small.removed_segments = 0;
  small.curved_segments = 1;
  small.midblock_crossings = 2;
  small.rsu_count = 2;
  TownSpec wide;
  wide.blocks_x = 6;
  wide.blocks_y = 3;
  wide.arterials_x = 2;
  wide.block_pitch = 70.0;
  wide.removed_segments = 2;
  for (const auto& [spec, seed] : {std::pair{small, 3ULL}, std::pair{wide, 4ULL}, std::pair{TownSpec{}, 5ULL}}) {
    auto town = generate_town(spec, seed);
    ASSERT_TRUE(town.has_value()) << town.error().message;
    expect_lanes_continuous(town->network);
    expect_strongly_connected(town->network);
    expect_clear_of_obstacles(*town);
    expect_sidewalks_off_road(town->network);
    EXPECT_EQ(static_cast<int>(town->rsus.size()), spec.rsu_count);
  }
}

TEST(Town, ImpossibleSpecsAreRefusedWithReasons) {
  auto refused = [](TownSpec spec, const char* words) {
    auto town = generate_town(spec, 1);
    ASSERT_FALSE(town.has_value());
    EXPECT_NE(town.error().message.find(words), std::string::npos) << town.error().message;
    EXPECT_EQ(town.error().message.rfind("town spec: ", 0), 0u) << town.error().message;
  };
  TownSpec s;
  s.blocks_x = 1;
  refused(s, "blocks_x = 1");
  s = {};
  s.arterials_x = 4;
  refused(s, "arterials_x = 4");
  s = {};
  s.corner_radius = 2.0;
  refused(s, "corner_radius");
  s = {};
  s.block_pitch = 40.0;
  refused(s, "between intersections");
  s = {};
  s.rsu_count = 30;
  refused(s, "rsu_count = 30");
  s = {};
  s.removed_segments = 9;
  refused(s, "removed_segments = 9");
  s = {};
  s.curved_segments = 13;
  refused(s, "curved_segments = 13");
  s = {};
  s.building_height_min = 25.0;
  refused(s, "building_height_min");
  s = {};
  s.midblock_crossings = 60;
  refused(s, "midblock_crossings = 60");
}

}  // namespace
}  // namespace s2d::sim
