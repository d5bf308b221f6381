#pragma once
// The road network of the simulated town: lanes as sampled centre lines joined into a
// lane graph, unsignalised intersections whose connector lanes know which others they
// conflict with, sidewalks and pedestrian crossings, and a drivable-area raster built
// from the lanes. Right-hand traffic. Everything is plain data plus queries, so the
// network can be compared field by field and replayed bit for bit.

#include "s2d/platform/status.hpp"
#include "s2d/sim_harness/geometry.hpp"

#include <cstdint>
#include <span>
#include <utility>
#include <vector>

namespace s2d::sim {

using platform::Expected;
using platform::InitError;

// Centre-line samples are at most this far apart: fine enough that a chord of a 5 m
// radius turn strays less than a centimetre from the arc.
inline constexpr double kMaxLaneSpacing = 0.5;

struct Bounds2 {
  Vec2 min;
  Vec2 max;
  friend bool operator==(const Bounds2&, const Bounds2&) = default;
};

enum class Movement : std::uint8_t { kNone, kStraight, kLeft, kRight };

struct Lane {
  int id = -1;               // its index in RoadNetwork::lanes()
  int road = -1;             // the road it runs along; -1 for connectors
  int intersection = -1;     // >= 0: a connector lane inside that intersection
  Movement movement = Movement::kNone;  // of a connector
  std::vector<Vec2> points;  // centre line in driving order, spacing <= kMaxLaneSpacing
  double width = 3.5;
  double speed_limit = 8.3;  // m/s
  std::vector<int> successors;    // ascending ids
  std::vector<int> predecessors;  // ascending ids
  int left_neighbour = -1;   // the same-direction lane to the left (overtaking), or -1
  int right_neighbour = -1;
  std::vector<int> conflicts;  // connectors of its intersection whose paths cross or merge with it
  // Derived by RoadNetwork::create from the points:
  std::vector<double> stations;  // arc length at each point, from 0
  std::vector<double> headings;  // tangent direction at each point

  [[nodiscard]] bool is_connector() const noexcept { return intersection >= 0; }
  [[nodiscard]] double length() const noexcept { return stations.empty() ? 0.0 : stations.back(); }
  friend bool operator==(const Lane&, const Lane&) = default;
};

// A road between two intersections: two directions of lanes either side of a reference
// line, with optional parking strips between the kerb lanes and the sidewalks.
struct Road {
  int id = -1;
  std::vector<Vec2> reference;    // the line between the directions, where the lanes run
  std::vector<int> forward_lanes;   // along the reference, kerb lane first
  std::vector<int> backward_lanes;  // against it, kerb lane first
  double lane_width = 3.5;
  double parking_right = 0.0;  // width of the parking strip right of the reference (0: none)
  double parking_left = 0.0;
  double sidewalk_width = 3.0;
  bool arterial = false;       // two lanes per direction
  int start_intersection = -1;
  int end_intersection = -1;

  // From the reference to the kerb of the lanes (parking strips not included).
  [[nodiscard]] double lanes_half_width() const noexcept {
    return lane_width * static_cast<double>(forward_lanes.size());
  }
  friend bool operator==(const Road&, const Road&) = default;
};

enum class IntersectionKind : std::uint8_t { kT, kFourWay };

struct IntersectionArm {
  int road = -1;
  Vec2 direction;         // unit, outward from the centre along the road
  double setback = 0.0;   // distance from the centre where the road's lanes end
  std::vector<int> incoming;  // lanes ending here, kerb lane first
  std::vector<int> outgoing;  // lanes starting here, kerb lane first
  friend bool operator==(const IntersectionArm&, const IntersectionArm&) = default;
};

// Unsignalised: who goes first is the drivers' business; the network says who conflicts.
struct Intersection {
  int id = -1;
  Vec2 centre;
  IntersectionKind kind = IntersectionKind::kFourWay;
  std::vector<IntersectionArm> arms;          // counter-clockwise from east
  std::vector<int> connectors;                // ascending lane ids
  std::vector<std::pair<int, int>> conflicts; // connector pairs (first < second), ascending
  friend bool operator==(const Intersection&, const Intersection&) = default;
};

struct Sidewalk {
  int id = -1;
  std::vector<Vec2> points;  // centre line of the footway
  double width = 3.0;
  int road = -1;             // the road it runs along, or -1 for a piece around a corner
  int intersection = -1;     // the intersection a corner piece belongs to, or -1
  friend bool operator==(const Sidewalk&, const Sidewalk&) = default;
};

// A zebra across a road: from the centre of the sidewalk on one side to the other.
struct Crossing {
  int id = -1;
  Vec2 a;
  Vec2 b;
  double width = 3.0;
  int road = -1;
  int intersection = -1;  // the intersection it serves, or -1 for a mid-block crossing
  friend bool operator==(const Crossing&, const Crossing&) = default;
};

// A zebra's line from a to b: how far along it (0 at a) and beside it (+ left) a point is.
struct ZebraAxis {
  Vec2 origin, u;
  double length = 0.0;
  [[nodiscard]] double along(Vec2 p) const noexcept { return dot(p - origin, u); }
  [[nodiscard]] double across(Vec2 p) const noexcept { return cross(u, p - origin); }
};
[[nodiscard]] ZebraAxis axis_of(const Crossing& c) noexcept;

struct LanePoint {
  int lane = -1;
  double station = 0.0;
  friend bool operator==(const LanePoint&, const LanePoint&) = default;
};

// Where a pose is relative to a lane.
struct LanePosition {
  int lane = -1;
  double station = 0.0;        // along the lane, clamped to [0, length]
  double lateral = 0.0;        // signed distance to the centre line, + left of the driving direction
  double heading_error = 0.0;  // pose yaw minus lane heading, in (-pi, pi]
  double distance = 0.0;       // to the nearest centre-line point (>= |lateral| past the ends)
};

struct Route {
  std::vector<int> lanes;          // from the start lane to the goal lane, each a successor of the last
  LanePoint start;
  LanePoint goal;
  std::vector<Vec2> polyline;      // dense: spacing <= kMaxLaneSpacing
  std::vector<int> point_lanes;    // the lane of each polyline point
  double length = 0.0;
};

// Which lanes cover each cell. A cell is drivable when its centre lies within half a lane
// width of some lane's centre line: the drivable area is the union of lane footprints,
// intersections included through their connectors.
class DrivableRaster {
 public:
  DrivableRaster() = default;
  [[nodiscard]] static DrivableRaster build(std::span<const Lane> lanes, double cell, double margin);

  [[nodiscard]] bool is_drivable(Vec2 p) const noexcept { return !lanes_at(p).empty(); }
  [[nodiscard]] std::span<const int> lanes_at(Vec2 p) const noexcept;  // ascending ids

  [[nodiscard]] int cols() const noexcept { return cols_; }
  [[nodiscard]] int rows() const noexcept { return rows_; }
  [[nodiscard]] double cell() const noexcept { return cell_; }
  [[nodiscard]] Vec2 origin() const noexcept { return origin_; }  // corner of cell (0, 0)
  [[nodiscard]] Vec2 cell_centre(int col, int row) const noexcept;
  [[nodiscard]] std::span<const int> lanes_in_cell(int col, int row) const noexcept;
  [[nodiscard]] std::size_t drivable_cells() const noexcept;

  friend bool operator==(const DrivableRaster&, const DrivableRaster&) = default;

 private:
  Vec2 origin_;
  double cell_ = 0.5;
  int cols_ = 0;
  int rows_ = 0;
  std::vector<std::uint32_t> offsets_;  // cols * rows + 1, row-major: lanes of cell k at [offsets_[k], offsets_[k + 1])
  std::vector<int> lane_ids_;
};

struct RoadNetworkParts {
  std::vector<Road> roads;
  std::vector<Lane> lanes;
  std::vector<Intersection> intersections;
  std::vector<Sidewalk> sidewalks;
  std::vector<Crossing> crossings;
};

class RoadNetwork {
 public:
  RoadNetwork() = default;
  // Checks the parts (ids are indices, sample spacing, links symmetric and in range),
  // derives stations and headings, and builds the raster with the given cell size.
  [[nodiscard]] static Expected<RoadNetwork, InitError> create(RoadNetworkParts parts, double raster_cell = 0.5);

  [[nodiscard]] const std::vector<Road>& roads() const noexcept { return roads_; }
  [[nodiscard]] const std::vector<Lane>& lanes() const noexcept { return lanes_; }
  [[nodiscard]] const Lane& lane(int id) const noexcept { return lanes_[static_cast<std::size_t>(id)]; }
  [[nodiscard]] const std::vector<Intersection>& intersections() const noexcept { return intersections_; }
  [[nodiscard]] const std::vector<Sidewalk>& sidewalks() const noexcept { return sidewalks_; }
  [[nodiscard]] const std::vector<Crossing>& crossings() const noexcept { return crossings_; }
  [[nodiscard]] const DrivableRaster& raster() const noexcept { return raster_; }
  [[nodiscard]] Bounds2 bounds() const noexcept { return bounds_; }  // of the lane centre lines

  [[nodiscard]] bool is_drivable(Vec2 p) const noexcept { return raster_.is_drivable(p); }
  [[nodiscard]] double total_lane_length() const noexcept;  // metres, connectors included

  // The lane a vehicle at `pose` is most plausibly on: least distance plus
  // kHeadingWeight metres per radian of heading error, among lanes within max_distance,
  // so on overlapping connectors and beside an oncoming lane the aligned lane wins.
  // Ties go to the lower lane id. No lane in range: lane == -1.
  static constexpr double kHeadingWeight = 3.0;
  [[nodiscard]] LanePosition nearest_lane(const Pose2& pose, double max_distance = 5.0) const noexcept;
  // Ignoring heading.
  [[nodiscard]] LanePosition nearest_lane(Vec2 p, double max_distance = 5.0) const noexcept;
  // Relative to one given lane (a route follower knows its lane).
  [[nodiscard]] LanePosition project(int lane, const Pose2& pose) const noexcept;

  // Along a lane; the station is clamped to [0, length].
  [[nodiscard]] Vec2 point_at(int lane, double station) const noexcept;
  [[nodiscard]] double heading_at(int lane, double station) const noexcept;
  [[nodiscard]] Pose2 pose_at(int lane, double station) const noexcept;

  // Shortest route through the lane graph (A* on lane lengths with the straight-line
  // distance as heuristic; ties broken by lane id, so the result is deterministic).
  // Poses are snapped to their nearest aligned lane within 10 m.
  [[nodiscard]] Expected<Route, InitError> route(const Pose2& start, const Pose2& goal) const;
  [[nodiscard]] Expected<Route, InitError> route(LanePoint start, LanePoint goal) const;
  // A route along a chain of lanes chosen by the caller (each a successor of the one before),
  // from a station on the first to a station on the last: for scenarios that pick their way.
  [[nodiscard]] Expected<Route, InitError> route_along(std::vector<int> lanes, double start_station,
                                                       double goal_station) const;

  friend bool operator==(const RoadNetwork&, const RoadNetwork&) = default;

 private:
  LanePosition best_lane(Vec2 p, double yaw, bool use_heading, double max_distance) const noexcept;
  Route build_route(std::vector<int> lanes, LanePoint start, LanePoint goal) const;

  std::vector<Road> roads_;
  std::vector<Lane> lanes_;
  std::vector<Intersection> intersections_;
  std::vector<Sidewalk> sidewalks_;
  std::vector<Crossing> crossings_;
  std::vector<Bounds2> lane_bounds_;  // per lane, for the nearest-lane search
  Bounds2 bounds_;
  DrivableRaster raster_;
};

// Distances in the plane, for the generator and the tests.
[[nodiscard]] double distance_to_segment(Vec2 p, Vec2 a, Vec2 b) noexcept;
[[nodiscard]] double distance_to_polyline(Vec2 p, std::span<const Vec2> line) noexcept;
// Arc length at each point.
[[nodiscard]] std::vector<double> cumulative_length(std::span<const Vec2> line);
// The same curve with uniformly spaced samples at most max_spacing apart; the first and
// last points are kept exactly.
[[nodiscard]] std::vector<Vec2> resample(std::span<const Vec2> line, double max_spacing);

}  // namespace s2d::sim
