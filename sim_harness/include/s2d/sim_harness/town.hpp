#pragma once
// The synthetic town, in the spirit of CARLA's Town05: a grid of blocks inside a ring road
// with rounded corners, two-way roads (some arterials with two lanes per direction),
// unsignalised 4-way and T intersections, curved ring-road segments, sidewalks and
// crossings, and the static things that block a sensor's view: buildings on the blocks,
// walls, and cars and trucks parked along kerbs. RSUs stand on poles at some
// intersections. All randomness comes from the seed: the same spec and seed give the
// same town, field for field.

#include "s2d/platform/status.hpp"
#include "s2d/sim_harness/geometry.hpp"
#include "s2d/sim_harness/road_network.hpp"

#include <cstdint>
#include <vector>

namespace s2d::sim {

struct TownSpec {
  int blocks_x = 4;                 // blocks west to east (the grid has blocks_x + 1 north-south roads)
  int blocks_y = 4;
  double block_pitch = 80.0;        // metres between neighbouring road centre lines
  double pitch_jitter = 6.0;        // each grid line moves by up to this much, from the seed
  double lane_width = 3.5;
  double sidewalk_width = 3.0;
  double corner_radius = 6.0;       // kerb radius at intersection corners
  double town_corner_radius = 30.0; // the ring road's rounded corners
  int arterials_x = 1;              // interior north-south roads with two lanes per direction
  int arterials_y = 1;              // interior east-west ones
  int removed_segments = 1;         // interior segments left out: their 4-ways become T's, two blocks merge
  int curved_segments = 2;          // ring-road segments bowed outward
  double curve_bulge = 6.0;         // how far the middle of a curved segment bows out
  double speed_local = 30.0 / 3.6;  // m/s
  double speed_arterial = 50.0 / 3.6;
  double speed_turn = 20.0 / 3.6;   // limit on turning connectors
  double parking_share = 0.4;       // share of eligible road sides that get a parking strip
  double parking_width = 2.6;
  double parked_truck_share = 0.3;  // of parked vehicles
  double building_share = 0.85;     // share of blocks with buildings; the others get walls
  double building_height_min = 6.0;
  double building_height_max = 20.0;
  double building_setback = 2.0;    // from the back of the sidewalk (plus up to 3 m from the seed)
  int midblock_crossings = 4;
  double crossing_width = 3.0;
  int rsu_count = 4;
  double rsu_height_min = 5.0;      // LiDAR mount height on the pole
  double rsu_height_max = 6.0;
  double raster_cell = 0.5;         // drivable-area raster
  friend bool operator==(const TownSpec&, const TownSpec&) = default;
};

enum class ObstacleKind : std::uint8_t { kBuilding, kWall, kParkedCar, kParkedTruck };

[[nodiscard]] const char* obstacle_kind_name(ObstacleKind kind) noexcept;

struct StaticObstacle {
  int id = -1;
  ObstacleKind kind = ObstacleKind::kBuilding;
  Box3 box;
  [[nodiscard]] bool parked_vehicle() const noexcept {
    return kind == ObstacleKind::kParkedCar || kind == ObstacleKind::kParkedTruck;
  }
  friend bool operator==(const StaticObstacle&, const StaticObstacle&) = default;
};

// A pole-mounted roadside LiDAR at an intersection corner, facing the intersection.
struct RsuSite {
  int id = -1;
  int intersection = -1;
  Pose2 pose;            // foot of the pole; yaw towards the intersection centre
  double height = 5.5;   // sensor height above the ground
  friend bool operator==(const RsuSite&, const RsuSite&) = default;
};

struct SidewalkPoint {
  int sidewalk = -1;
  double station = 0.0;
  Pose2 pose;  // on the footway's centre line, facing along it
};

struct TownSummary {
  int roads = 0;
  int road_lanes = 0;
  int connector_lanes = 0;
  int intersections_four_way = 0;
  int intersections_t = 0;
  double lane_km = 0.0;       // all lanes, connectors included
  double road_lane_km = 0.0;  // without connectors
  double sidewalk_km = 0.0;
  int crossings_at_intersections = 0;
  int crossings_mid_block = 0;
  int buildings = 0;
  int walls = 0;
  int parked_cars = 0;
  int parked_trucks = 0;
  int rsus = 0;
  Bounds2 extent;
};

struct Town {
  TownSpec spec;
  std::uint64_t seed = 0;
  RoadNetwork network;
  std::vector<StaticObstacle> obstacles;  // buildings, walls, parked vehicles
  std::vector<RsuSite> rsus;

  // Where vehicles may be placed: (lane, station) every `spacing` metres along road lanes,
  // at least end_margin from either end and clear of crossings. Deterministic order.
  [[nodiscard]] std::vector<LanePoint> vehicle_spawn_points(double spacing = 10.0, double end_margin = 6.0) const;
  // Points on sidewalk centre lines every `spacing` metres.
  [[nodiscard]] std::vector<SidewalkPoint> sidewalk_points(double spacing = 5.0) const;
  // Crossings whose centre line passes within `radius` of p, nearest first (ties by id).
  [[nodiscard]] std::vector<int> crossings_near(Vec2 p, double radius) const;
  // Everything: lanes, sidewalks, obstacles.
  [[nodiscard]] Bounds2 bounds() const noexcept;
  [[nodiscard]] TownSummary summary() const;

  friend bool operator==(const Town&, const Town&) = default;
};

// Checks a spec for what no town can satisfy, with a message that says which field and why.
[[nodiscard]] Expected<void, InitError> validate(const TownSpec& spec);
[[nodiscard]] Expected<Town, InitError> generate_town(const TownSpec& spec, std::uint64_t seed);

}  // namespace s2d::sim
