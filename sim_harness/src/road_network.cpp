#include "s2d/sim_harness/road_network.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>
#include <queue>
#include <string>

namespace s2d::sim {

ZebraAxis axis_of(const Crossing& c) noexcept {
  const double len = norm(c.b - c.a);
  return {c.a, len > 0.0 ? (1.0 / len) * (c.b - c.a) : Vec2{1.0, 0.0}, len};
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kSnapDistance = 10.0;  // how far a route's start or goal pose may be from a lane

__attribute__((format(printf, 1, 2))) std::string fmt(const char* format, ...) {
  char buffer[160];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buffer, sizeof buffer, format, args);
  va_end(args);
  return buffer;
}

InitError error(std::string message) { return InitError{"road network: " + std::move(message)}; }

std::size_t idx(int i) noexcept { return static_cast<std::size_t>(i); }

bool in_range(int id, std::size_t count) noexcept { return id >= 0 && idx(id) < count; }

// Tangent at each point: the central difference inside, the end segments at the ends.
std::vector<double> point_headings(const std::vector<Vec2>& p) {
  std::vector<double> h(p.size(), 0.0);
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec2 d = p[std::min(i + 1, p.size() - 1)] - p[i == 0 ? 0 : i - 1];
    h[i] = std::atan2(d.y, d.x);
  }
  return h;
}

Bounds2 bounds_of(std::span<const Vec2> points) noexcept {
  Bounds2 b{{kInf, kInf}, {-kInf, -kInf}};
  for (Vec2 p : points) {
    b.min = {std::min(b.min.x, p.x), std::min(b.min.y, p.y)};
    b.max = {std::max(b.max.x, p.x), std::max(b.max.y, p.y)};
  }
  return b;
}

bool near_bounds(const Bounds2& b, Vec2 p, double margin) noexcept {
  return p.x >= b.min.x - margin && p.x <= b.max.x + margin && p.y >= b.min.y - margin && p.y <= b.max.y + margin;
}

// The closest point of a lane's centre line to p.
LanePosition project_onto(const Lane& lane, Vec2 p) noexcept {
  LanePosition best;
  best.lane = lane.id;
  best.distance = kInf;
  for (std::size_t i = 0; i + 1 < lane.points.size(); ++i) {
    const Vec2 a = lane.points[i], d = lane.points[i + 1] - a;
    const double len2 = dot(d, d);
    const double t = len2 > 0.0 ? std::clamp(dot(p - a, d) / len2, 0.0, 1.0) : 0.0;
    const Vec2 q = a + t * d;
    const double dist = norm(p - q);
    if (dist < best.distance) {
      best.distance = dist;
      best.station = lane.stations[i] + t * (lane.stations[i + 1] - lane.stations[i]);
      const double side = cross(d, p - q);
      best.lateral = side >= 0.0 ? dist : -dist;
    }
  }
  return best;
}

Expected<void, InitError> check_links(const std::vector<Lane>& lanes) {
  for (const Lane& lane : lanes) {
    for (int s : lane.successors) {
      if (!in_range(s, lanes.size())) return platform::unexpected(error("lane " + std::to_string(lane.id) + " has an unknown successor " + std::to_string(s)));
      const auto& back = lanes[idx(s)].predecessors;
      if (std::find(back.begin(), back.end(), lane.id) == back.end())
        return platform::unexpected(error("lane " + std::to_string(s) + " does not list its predecessor " + std::to_string(lane.id)));
    }
    for (int p : lane.predecessors) {
      if (!in_range(p, lanes.size())) return platform::unexpected(error("lane " + std::to_string(lane.id) + " has an unknown predecessor " + std::to_string(p)));
      const auto& fwd = lanes[idx(p)].successors;
      if (std::find(fwd.begin(), fwd.end(), lane.id) == fwd.end())
        return platform::unexpected(error("lane " + std::to_string(p) + " does not list its successor " + std::to_string(lane.id)));
    }
    if (lane.left_neighbour >= 0 && !in_range(lane.left_neighbour, lanes.size()))
      return platform::unexpected(error("lane " + std::to_string(lane.id) + " has an unknown left neighbour"));
    if (lane.right_neighbour >= 0 && !in_range(lane.right_neighbour, lanes.size()))
      return platform::unexpected(error("lane " + std::to_string(lane.id) + " has an unknown right neighbour"));
  }
  return {};
}

Expected<void, InitError> check_lane(const Lane& lane, std::size_t index) {
  const std::string name = "lane " + std::to_string(index);
  if (lane.id != static_cast<int>(index)) return platform::unexpected(error(name + " has id " + std::to_string(lane.id) + "; ids must be indices"));
  if (lane.points.size() < 2) return platform::unexpected(error(name + " has fewer than two centre-line points"));
  if (!(lane.width > 0.0) || !(lane.speed_limit > 0.0)) return platform::unexpected(error(name + " needs a positive width and speed limit"));
  double station = 0.0;
  for (std::size_t i = 0; i + 1 < lane.points.size(); ++i) {
    const double step = norm(lane.points[i + 1] - lane.points[i]);
    // A small tolerance: uniform resampling of a curve lands a hair above its nominal spacing.
    if (!(step <= kMaxLaneSpacing + 1e-9) || !(step > 1e-9))
      return platform::unexpected(
          error(name + fmt(" has centre-line points %.3f m apart at station %.1f m; they must be (0, %.1f] m apart", step, station, kMaxLaneSpacing)));
    station += step;
  }
  return {};
}

}  // namespace

// ---- geometry helpers ----------------------------------------------------------------

double distance_to_segment(Vec2 p, Vec2 a, Vec2 b) noexcept {
  const Vec2 d = b - a;
  const double len2 = dot(d, d);
  const double t = len2 > 0.0 ? std::clamp(dot(p - a, d) / len2, 0.0, 1.0) : 0.0;
  return norm(p - (a + t * d));
}

double distance_to_polyline(Vec2 p, std::span<const Vec2> line) noexcept {
  if (line.size() == 1) return norm(p - line[0]);
  double best = kInf;
  for (std::size_t i = 0; i + 1 < line.size(); ++i) best = std::min(best, distance_to_segment(p, line[i], line[i + 1]));
  return best;
}

std::vector<double> cumulative_length(std::span<const Vec2> line) {
  std::vector<double> s(line.size(), 0.0);
  for (std::size_t i = 1; i < line.size(); ++i) s[i] = s[i - 1] + norm(line[i] - line[i - 1]);
  return s;
}

std::vector<Vec2> resample(std::span<const Vec2> line, double max_spacing) {
  if (line.size() < 2) return {line.begin(), line.end()};
  const std::vector<double> s = cumulative_length(line);
  const double total = s.back();
  const auto steps = static_cast<std::size_t>(std::max(1.0, std::ceil(total / max_spacing)));
  std::vector<Vec2> out;
  out.reserve(steps + 1);
  std::size_t seg = 0;
  for (std::size_t k = 0; k < steps; ++k) {
    const double target = total * static_cast<double>(k) / static_cast<double>(steps);
    while (seg + 2 < s.size() && s[seg + 1] < target) ++seg;
    const double span = s[seg + 1] - s[seg];
    const double t = span > 0.0 ? std::clamp((target - s[seg]) / span, 0.0, 1.0) : 0.0;
    out.push_back(line[seg] + t * (line[seg + 1] - line[seg]));
  }
  out.push_back(line.back());
  return out;
}

// ---- raster ----------------------------------------------------------------------------

DrivableRaster DrivableRaster::build(std::span<const Lane> lanes, double cell, double margin) {
  DrivableRaster r;
  r.cell_ = cell;
  Bounds2 b{{kInf, kInf}, {-kInf, -kInf}};
  for (const Lane& lane : lanes) {
    const Bounds2 lb = bounds_of(lane.points);
    b.min = {std::min(b.min.x, lb.min.x), std::min(b.min.y, lb.min.y)};
    b.max = {std::max(b.max.x, lb.max.x), std::max(b.max.y, lb.max.y)};
  }
  if (lanes.empty()) b = {{0, 0}, {0, 0}};
  // The origin sits on a whole multiple of the cell, so towns that differ only in extent
  // share cell boundaries.
  r.origin_ = {std::floor((b.min.x - margin) / cell) * cell, std::floor((b.min.y - margin) / cell) * cell};
  r.cols_ = static_cast<int>(std::ceil((b.max.x + margin - r.origin_.x) / cell));
  r.rows_ = static_cast<int>(std::ceil((b.max.y + margin - r.origin_.y) / cell));

  // (cell, lane) pairs: each lane marks the cells whose centres lie inside its footprint.
  std::vector<std::pair<std::uint32_t, int>> pairs;
  std::vector<std::uint32_t> mine;
  for (const Lane& lane : lanes) {
    mine.clear();
    const double half = 0.5 * lane.width;
    for (std::size_t i = 0; i + 1 < lane.points.size(); ++i) {
      const Vec2 a = lane.points[i], e = lane.points[i + 1];
      const int c0 = std::max(0, static_cast<int>(std::floor((std::min(a.x, e.x) - half - r.origin_.x) / cell)));
      const int c1 = std::min(r.cols_ - 1, static_cast<int>(std::floor((std::max(a.x, e.x) + half - r.origin_.x) / cell)));
      const int r0 = std::max(0, static_cast<int>(std::floor((std::min(a.y, e.y) - half - r.origin_.y) / cell)));
      const int r1 = std::min(r.rows_ - 1, static_cast<int>(std::floor((std::max(a.y, e.y) + half - r.origin_.y) / cell)));
      for (int row = r0; row <= r1; ++row)
        for (int col = c0; col <= c1; ++col)
          if (distance_to_segment(r.cell_centre(col, row), a, e) <= half)
            mine.push_back(static_cast<std::uint32_t>(row * r.cols_ + col));
    }
    std::sort(mine.begin(), mine.end());
    mine.erase(std::unique(mine.begin(), mine.end()), mine.end());
    for (std::uint32_t k : mine) pairs.emplace_back(k, lane.id);
  }
  std::sort(pairs.begin(), pairs.end());
  const std::size_t cells = static_cast<std::size_t>(r.cols_) * static_cast<std::size_t>(r.rows_);
  r.offsets_.assign(cells + 1, 0);
  for (const auto& [k, lane] : pairs) r.offsets_[k + 1] += 1;
  for (std::size_t k = 0; k < cells; ++k) r.offsets_[k + 1] += r.offsets_[k];
  r.lane_ids_.reserve(pairs.size());
  for (const auto& [k, lane] : pairs) r.lane_ids_.push_back(lane);
  return r;
}

Vec2 DrivableRaster::cell_centre(int col, int row) const noexcept {
  return {origin_.x + (static_cast<double>(col) + 0.5) * cell_, origin_.y + (static_cast<double>(row) + 0.5) * cell_};
}

std::span<const int> DrivableRaster::lanes_in_cell(int col, int row) const noexcept {
  if (col < 0 || row < 0 || col >= cols_ || row >= rows_) return {};
  const std::size_t k = static_cast<std::size_t>(row) * static_cast<std::size_t>(cols_) + static_cast<std::size_t>(col);
  return {lane_ids_.data() + offsets_[k], lane_ids_.data() + offsets_[k + 1]};
}

std::span<const int> DrivableRaster::lanes_at(Vec2 p) const noexcept {
  const double fc = std::floor((p.x - origin_.x) / cell_), fr = std::floor((p.y - origin_.y) / cell_);
  if (!(fc >= 0.0 && fr >= 0.0 && fc < cols_ && fr < rows_)) return {};
  return lanes_in_cell(static_cast<int>(fc), static_cast<int>(fr));
}

std::size_t DrivableRaster::drivable_cells() const noexcept {
  std::size_t n = 0;
  for (std::size_t k = 0; k + 1 < offsets_.size(); ++k) n += offsets_[k + 1] != offsets_[k] ? 1u : 0u;
  return n;
}

// ---- network ---------------------------------------------------------------------------

Expected<RoadNetwork, InitError> RoadNetwork::create(RoadNetworkParts parts, double raster_cell) {
  if (!(raster_cell >= 0.05 && raster_cell <= 5.0))
    return platform::unexpected(error(fmt("raster cell %.3f m is outside [0.05, 5] m", raster_cell)));
  if (parts.lanes.empty()) return platform::unexpected(error("no lanes"));
  for (std::size_t i = 0; i < parts.lanes.size(); ++i) {
    auto ok = check_lane(parts.lanes[i], i);
    if (!ok) return platform::unexpected(ok.error());
  }
  if (auto ok = check_links(parts.lanes); !ok) return platform::unexpected(ok.error());
  for (std::size_t i = 0; i < parts.roads.size(); ++i)
    if (parts.roads[i].id != static_cast<int>(i)) return platform::unexpected(error("road ids must be indices"));
  for (std::size_t i = 0; i < parts.intersections.size(); ++i) {
    const Intersection& x = parts.intersections[i];
    if (x.id != static_cast<int>(i)) return platform::unexpected(error("intersection ids must be indices"));
    for (int c : x.connectors)
      if (!in_range(c, parts.lanes.size()) || parts.lanes[idx(c)].intersection != x.id)
        return platform::unexpected(error("intersection " + std::to_string(i) + " lists lane " + std::to_string(c) + ", which is not its connector"));
  }
  for (const Lane& lane : parts.lanes) {
    if (lane.road >= 0 && !in_range(lane.road, parts.roads.size()))
      return platform::unexpected(error("lane " + std::to_string(lane.id) + " names an unknown road"));
    if (lane.intersection >= 0 && !in_range(lane.intersection, parts.intersections.size()))
      return platform::unexpected(error("lane " + std::to_string(lane.id) + " names an unknown intersection"));
  }
  for (std::size_t i = 0; i < parts.sidewalks.size(); ++i)
    if (parts.sidewalks[i].id != static_cast<int>(i) || parts.sidewalks[i].points.size() < 2)
      return platform::unexpected(error("sidewalk " + std::to_string(i) + " needs id == index and two points or more"));
  for (std::size_t i = 0; i < parts.crossings.size(); ++i)
    if (parts.crossings[i].id != static_cast<int>(i)) return platform::unexpected(error("crossing ids must be indices"));

  RoadNetwork net;
  net.roads_ = std::move(parts.roads);
  net.lanes_ = std::move(parts.lanes);
  net.intersections_ = std::move(parts.intersections);
  net.sidewalks_ = std::move(parts.sidewalks);
  net.crossings_ = std::move(parts.crossings);
  net.bounds_ = {{kInf, kInf}, {-kInf, -kInf}};
  for (Lane& lane : net.lanes_) {
    lane.stations = cumulative_length(lane.points);
    lane.headings = point_headings(lane.points);
    const Bounds2 b = bounds_of(lane.points);
    net.lane_bounds_.push_back(b);
    net.bounds_.min = {std::min(net.bounds_.min.x, b.min.x), std::min(net.bounds_.min.y, b.min.y)};
    net.bounds_.max = {std::max(net.bounds_.max.x, b.max.x), std::max(net.bounds_.max.y, b.max.y)};
  }
  net.raster_ = DrivableRaster::build(net.lanes_, raster_cell, 4.0);
  return net;
}

double RoadNetwork::total_lane_length() const noexcept {
  double sum = 0.0;
  for (const Lane& lane : lanes_) sum += lane.length();
  return sum;
}

LanePosition RoadNetwork::best_lane(Vec2 p, double yaw, bool use_heading, double max_distance) const noexcept {
  LanePosition best;
  double best_cost = kInf;
  for (const Lane& lane : lanes_) {
    if (!near_bounds(lane_bounds_[idx(lane.id)], p, max_distance)) continue;
    LanePosition pos = project_onto(lane, p);
    if (pos.distance > max_distance) continue;
    pos.heading_error = wrap_angle(yaw - heading_at(lane.id, pos.station));
    const double cost = pos.distance + (use_heading ? kHeadingWeight * std::abs(pos.heading_error) : 0.0);
    // Lanes are visited in id order and only a strictly better cost wins: ties keep the lower id.
    if (cost < best_cost) {
      best_cost = cost;
      best = pos;
    }
  }
  if (!use_heading) best.heading_error = 0.0;
  return best;
}

LanePosition RoadNetwork::nearest_lane(const Pose2& pose, double max_distance) const noexcept {
  return best_lane(pose.position(), pose.yaw, true, max_distance);
}

LanePosition RoadNetwork::nearest_lane(Vec2 p, double max_distance) const noexcept {
  return best_lane(p, 0.0, false, max_distance);
}

LanePosition RoadNetwork::project(int lane, const Pose2& pose) const noexcept {
  LanePosition pos = project_onto(this->lane(lane), pose.position());
  pos.heading_error = wrap_angle(pose.yaw - heading_at(lane, pos.station));
  return pos;
}

namespace {

// The segment containing a station, and the fraction along it.
std::pair<std::size_t, double> locate(const Lane& lane, double station) noexcept {
  const auto& s = lane.stations;
  station = std::clamp(station, 0.0, s.back());
  auto it = std::upper_bound(s.begin(), s.end(), station);
  std::size_t i = it == s.begin() ? 0 : static_cast<std::size_t>(it - s.begin()) - 1;
  i = std::min(i, s.size() - 2);
  const double span = s[i + 1] - s[i];
  return {i, span > 0.0 ? std::clamp((station - s[i]) / span, 0.0, 1.0) : 0.0};
}

}  // namespace

Vec2 RoadNetwork::point_at(int lane_id, double station) const noexcept {
  const Lane& l = lane(lane_id);
  const auto [i, t] = locate(l, station);
  return l.points[i] + t * (l.points[i + 1] - l.points[i]);
}

double RoadNetwork::heading_at(int lane_id, double station) const noexcept {
  const Lane& l = lane(lane_id);
  const auto [i, t] = locate(l, station);
  return wrap_angle(l.headings[i] + t * wrap_angle(l.headings[i + 1] - l.headings[i]));
}

Pose2 RoadNetwork::pose_at(int lane_id, double station) const noexcept {
  const Vec2 p = point_at(lane_id, station);
  return {p.x, p.y, heading_at(lane_id, station)};
}

// ---- routing ---------------------------------------------------------------------------

Expected<Route, InitError> RoadNetwork::route(const Pose2& start, const Pose2& goal) const {
  const LanePosition s = nearest_lane(start, kSnapDistance);
  const LanePosition g = nearest_lane(goal, kSnapDistance);
  if (s.lane < 0) return platform::unexpected(error(fmt("no lane within 10 m of the route start (%.1f, %.1f)", start.x, start.y)));
  if (g.lane < 0) return platform::unexpected(error(fmt("no lane within 10 m of the route goal (%.1f, %.1f)", goal.x, goal.y)));
  return route(LanePoint{s.lane, s.station}, LanePoint{g.lane, g.station});
}

Expected<Route, InitError> RoadNetwork::route(LanePoint start, LanePoint goal) const {
  if (!in_range(start.lane, lanes_.size()) || !in_range(goal.lane, lanes_.size()))
    return platform::unexpected(error("route between unknown lanes"));
  start.station = std::clamp(start.station, 0.0, lane(start.lane).length());
  goal.station = std::clamp(goal.station, 0.0, lane(goal.lane).length());
  if (start.lane == goal.lane && goal.station >= start.station) return build_route({start.lane}, start, goal);

  // Nodes are lanes, reached at their start; g is the distance driven to get there. The
  // start lane is entered part-way, so it is not a node until reached again through the
  // graph (a route that must loop back to a point behind it). A virtual goal node sits
  // goal.station into the goal lane. Straight-line distance to the goal point is
  // consistent here: a lane is never shorter than its chord.
  const std::size_t n = lanes_.size();
  const int terminal = static_cast<int>(n);
  const Vec2 goal_point = point_at(goal.lane, goal.station);
  std::vector<double> g_cost(n + 1, kInf);
  std::vector<int> parent(n + 1, -1);  // -1: entered from the start lane
  std::vector<char> closed(n + 1, 0);
  using Entry = std::pair<double, int>;  // (f, node): ties go to the lower node id
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> open;
  auto relax = [&](int node, double g, int from) {
    if (closed[idx(node)] || g >= g_cost[idx(node)]) return;
    g_cost[idx(node)] = g;
    parent[idx(node)] = from;
    const double h = node == terminal ? 0.0 : norm(lane(node).points.front() - goal_point);
    open.emplace(g + h, node);
  };
  const double rest_of_start = lane(start.lane).length() - start.station;
  for (int s : lane(start.lane).successors) relax(s, rest_of_start, -1);
  while (!open.empty()) {
    const auto [f, node] = open.top();
    open.pop();
    if (closed[idx(node)]) continue;
    closed[idx(node)] = 1;
    if (node == terminal) break;
    const double g = g_cost[idx(node)];
    if (node == goal.lane) relax(terminal, g + goal.station, node);
    for (int s : lane(node).successors) relax(s, g + lane(node).length(), node);
  }
  if (!closed[idx(terminal)])
    return platform::unexpected(error("no route from lane " + std::to_string(start.lane) + " to lane " + std::to_string(goal.lane)));
  std::vector<int> chain;
  for (int node = parent[idx(terminal)]; node != -1; node = parent[idx(node)]) chain.push_back(node);
  chain.push_back(start.lane);
  std::reverse(chain.begin(), chain.end());
  return build_route(std::move(chain), start, goal);
}

Expected<Route, InitError> RoadNetwork::route_along(std::vector<int> chain, double start_station,
                                                   double goal_station) const {
  if (chain.empty()) return platform::unexpected(error("route along no lanes"));
  for (std::size_t k = 0; k < chain.size(); ++k) {
    if (!in_range(chain[k], lanes_.size())) return platform::unexpected(error("route along an unknown lane"));
    if (k == 0) continue;
    const auto& next = lane(chain[k - 1]).successors;
    if (std::find(next.begin(), next.end(), chain[k]) == next.end())
      return platform::unexpected(error("route along lanes " + std::to_string(chain[k - 1]) + " -> " + std::to_string(chain[k]) +
                                        ", which are not successors"));
  }
  const LanePoint start{chain.front(), std::clamp(start_station, 0.0, lane(chain.front()).length())};
  const LanePoint goal{chain.back(), std::clamp(goal_station, 0.0, lane(chain.back()).length())};
  if (chain.size() == 1 && goal.station <= start.station) return platform::unexpected(error("route along one lane backwards"));
  return build_route(std::move(chain), start, goal);
}

Route RoadNetwork::build_route(std::vector<int> chain, LanePoint start, LanePoint goal) const {
  Route r;
  r.lanes = std::move(chain);
  r.start = start;
  r.goal = goal;
  // A successor starts where its predecessor ends: repeated points are skipped.
  auto add = [&r](Vec2 p, int lane_id) {
    if (!r.polyline.empty() && norm(p - r.polyline.back()) <= 1e-9) return;
    r.polyline.push_back(p);
    r.point_lanes.push_back(lane_id);
  };
  for (std::size_t k = 0; k < r.lanes.size(); ++k) {
    const Lane& l = lane(r.lanes[k]);
    const double from = k == 0 ? start.station : 0.0;
    const double to = k + 1 == r.lanes.size() ? goal.station : l.length();
    add(point_at(l.id, from), l.id);
    for (std::size_t i = 0; i < l.points.size(); ++i)
      if (l.stations[i] > from && l.stations[i] < to) add(l.points[i], l.id);
    add(point_at(l.id, to), l.id);
    r.length += to - from;
  }
  return r;
}

}  // namespace s2d::sim
