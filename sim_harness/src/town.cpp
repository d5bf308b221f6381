#include "s2d/sim_harness/town.hpp"

#include "s2d/sim_harness/random.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>

namespace s2d::sim {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kInf = std::numeric_limits<double>::infinity();
// Control-point distance, as a share of the leg, of the cubic Bezier closest to a quarter
// circle (4/3 (sqrt 2 - 1)): equal-leg turns come out as arcs to within 0.03 %.
constexpr double kBezierArc = 0.5522847498307936;
constexpr double kReferenceStep = 0.25;  // sampling of reference lines before resampling
constexpr double kConflictDistance = 2.5;  // connector centre lines closer than this conflict (two car half-widths + margin)
constexpr double kCurveMargin = 3.0;     // straight run between an intersection and the start of a bow
constexpr double kMinCurveRadius = 15.0;
constexpr double kPlazaHalfWidth = 5.0;  // where a segment was left out, buildings keep this far from its line
constexpr double kParkingTaper = 8.0;    // a parking strip widens over this length, away from crossings
constexpr double kMinBuilding = 8.0;

// Grid directions, counter-clockwise from east.
constexpr std::array<Vec2, 4> kDirs = {Vec2{1, 0}, Vec2{0, 1}, Vec2{-1, 0}, Vec2{0, -1}};

std::size_t idx(int i) noexcept { return static_cast<std::size_t>(i); }
Vec2 left_of(Vec2 d) noexcept { return {-d.y, d.x}; }
Vec2 unit(Vec2 d) noexcept { return (1.0 / norm(d)) * d; }
double heading_of(Vec2 d) noexcept { return std::atan2(d.y, d.x); }
double smoothstep(double t) noexcept {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

__attribute__((format(printf, 1, 2))) InitError spec_error(const char* format, ...) {
  char buffer[256];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buffer, sizeof buffer, format, args);
  va_end(args);
  return InitError{std::string("town spec: ") + buffer};
}

template <class T>
void shuffle(std::vector<T>& v, Rng& rng) {
  // Fisher-Yates with the project's own integer draw (std::shuffle is implementation-defined).
  for (std::size_t i = v.size(); i > 1; --i) {
    const auto j = static_cast<std::size_t>(rng.integer(0, static_cast<int>(i) - 1));
    std::swap(v[i - 1], v[j]);
  }
}

double distance_to_box(Vec2 p, const Box3& box) noexcept {
  const Vec2 l = box.pose.to_local(p);
  return std::hypot(std::max(std::abs(l.x) - 0.5 * box.length, 0.0), std::max(std::abs(l.y) - 0.5 * box.width, 0.0));
}

// Points of a polyline between two arc lengths, the ends interpolated.
std::vector<Vec2> trim(const std::vector<Vec2>& line, double from, double to) {
  const std::vector<double> s = cumulative_length(line);
  auto at = [&](double u) {
    std::size_t i = 0;
    while (i + 2 < s.size() && s[i + 1] < u) ++i;
    const double span = s[i + 1] - s[i];
    return line[i] + (span > 0.0 ? std::clamp((u - s[i]) / span, 0.0, 1.0) : 0.0) * (line[i + 1] - line[i]);
  };
  std::vector<Vec2> out{at(from)};
  for (std::size_t i = 0; i < line.size(); ++i)
    if (s[i] > from + 1e-9 && s[i] < to - 1e-9) out.push_back(line[i]);
  out.push_back(at(to));
  return out;
}

// A parallel curve; the offset may vary with arc length (positive: left).
template <class Offset>
std::vector<Vec2> offset_line(const std::vector<Vec2>& line, Offset offset_at) {
  const std::vector<double> s = cumulative_length(line);
  std::vector<Vec2> out(line.size());
  for (std::size_t i = 0; i < line.size(); ++i) {
    const Vec2 d = line[std::min(i + 1, line.size() - 1)] - line[i == 0 ? 0 : i - 1];
    out[i] = line[i] + offset_at(s[i], s.back()) * left_of(unit(d));
  }
  return out;
}

std::vector<Vec2> reversed(std::vector<Vec2> v) {
  std::reverse(v.begin(), v.end());
  return v;
}

std::vector<Vec2> bezier(Vec2 p0, Vec2 c0, Vec2 c1, Vec2 p1) {
  constexpr int kSamples = 400;
  std::vector<Vec2> out;
  out.reserve(kSamples + 1);
  for (int k = 0; k <= kSamples; ++k) {
    const double t = static_cast<double>(k) / kSamples, u = 1.0 - t;
    out.push_back((u * u * u) * p0 + (3.0 * u * u * t) * c0 + (3.0 * u * t * t) * c1 + (t * t * t) * p1);
  }
  out.back() = p1;
  return out;
}

// A path from an arm's end to another arm's start that leaves and arrives tangentially.
std::vector<Vec2> connector_path(Vec2 p0, Vec2 t0, Vec2 p1, Vec2 t1) {
  const double denom = cross(t0, t1);
  if (std::abs(denom) < 1e-6) return {p0, p1};  // straight on
  const Vec2 d = p1 - p0;
  const double a = cross(d, t1) / denom;  // p0 + a t0 == p1 - b t1: where the tangents meet
  const double b = cross(t0, d) / denom;
  return bezier(p0, p0 + (kBezierArc * a) * t0, p1 - (kBezierArc * b) * t1, p1);
}

double min_distance(const std::vector<Vec2>& a, const std::vector<Vec2>& b) {
  double best = kInf;
  for (Vec2 p : a) best = std::min(best, distance_to_polyline(p, b));
  return best;
}

struct GridEdge {
  int a = -1;  // west or south node
  int b = -1;  // east or north node
  int dir = 0; // from a to b: 0 east, 1 north
  int lanes = 1;
  bool removed = false;
  bool curved = false;
  Vec2 bulge_dir;
  double bulge = 0.0;
  int road = -1;
};

struct GridNode {
  Vec2 p;
  int i = 0;
  int j = 0;
  std::array<int, 4> edges{-1, -1, -1, -1};  // by direction
  bool corner = false;
  int intersection = -1;
  [[nodiscard]] int degree() const noexcept {
    return static_cast<int>(std::count_if(edges.begin(), edges.end(), [](int e) { return e >= 0; }));
  }
};

// A chain of grid edges between two intersections, through rounded town corners.
struct RoadPlan {
  int start_node = -1;
  int end_node = -1;
  int start_dir = 0;  // outward at the start node
  int end_dir = 0;    // outward at the end node
  std::vector<int> edges;
  std::vector<Vec2> full;  // centre line from node centre to node centre
  double setback_start = 0.0;
  double setback_end = 0.0;
  int lanes = 1;
  bool straight = false;  // one straight edge: may have parking and mid-block crossings
  double park_right = 0.0;
  double park_left = 0.0;
  std::vector<double> crossing_stations;  // mid-block crossings, along the trimmed reference
};

class Generator {
 public:
  Generator(const TownSpec& spec, std::uint64_t seed) : spec_(spec), seed_(seed), rng_(seed) {}

  Expected<Town, InitError> run() {
    make_grid();
    if (auto ok = remove_segments(); !ok) return platform::unexpected(ok.error());
    mark_intersections();
    if (auto ok = choose_curves(); !ok) return platform::unexpected(ok.error());
    plan_roads();
    choose_parking();
    build_road_lanes();
    build_intersections();
    build_sidewalks();
    if (auto ok = build_crossings(); !ok) return platform::unexpected(ok.error());
    place_parked_vehicles();
    place_buildings_and_walls();
    place_rsus();
    auto net = RoadNetwork::create(std::move(parts_), spec_.raster_cell);
    if (!net) return platform::unexpected(InitError{"town: " + net.error().message});
    Town town;
    town.spec = spec_;
    town.seed = seed_;
    town.network = std::move(*net);
    town.obstacles = std::move(obstacles_);
    town.rsus = std::move(rsus_);
    return town;
  }

 private:
  // ---- the grid -------------------------------------------------------------------------

  int node_at(int i, int j) const noexcept { return j * (spec_.blocks_x + 1) + i; }
  GridNode& node(int n) noexcept { return nodes_[idx(n)]; }
  GridEdge& edge(int e) noexcept { return edges_[idx(e)]; }
  int other_end(int e, int n) const noexcept { return edges_[idx(e)].a == n ? edges_[idx(e)].b : edges_[idx(e)].a; }

  void make_grid() {
    Rng r = rng_.stream("town/grid");
    const int nx = spec_.blocks_x, ny = spec_.blocks_y;
    for (int i = 0; i <= nx; ++i) xs_.push_back(spec_.block_pitch * i + r.uniform(-spec_.pitch_jitter, spec_.pitch_jitter));
    for (int j = 0; j <= ny; ++j) ys_.push_back(spec_.block_pitch * j + r.uniform(-spec_.pitch_jitter, spec_.pitch_jitter));

    Rng a = rng_.stream("town/arterials");
    const std::vector<int> art_x = pick_interior(nx, spec_.arterials_x, a);
    const std::vector<int> art_y = pick_interior(ny, spec_.arterials_y, a);
    auto has = [](const std::vector<int>& v, int k) { return std::find(v.begin(), v.end(), k) != v.end(); };

    for (int j = 0; j <= ny; ++j)
      for (int i = 0; i <= nx; ++i) {
        GridNode n;
        n.p = {xs_[idx(i)], ys_[idx(j)]};
        n.i = i;
        n.j = j;
        n.corner = (i == 0 || i == nx) && (j == 0 || j == ny);
        nodes_.push_back(n);
      }
    auto add_edge = [&](int from, int to, int dir, int lanes) {
      const int e = static_cast<int>(edges_.size());
      GridEdge g;
      g.a = from;
      g.b = to;
      g.dir = dir;
      g.lanes = lanes;
      edges_.push_back(g);
      node(from).edges[idx(dir)] = e;
      node(to).edges[idx(dir + 2)] = e;
    };
    for (int j = 0; j <= ny; ++j)
      for (int i = 0; i < nx; ++i) add_edge(node_at(i, j), node_at(i + 1, j), 0, has(art_y, j) ? 2 : 1);
    for (int i = 0; i <= nx; ++i)
      for (int j = 0; j < ny; ++j) add_edge(node_at(i, j), node_at(i, j + 1), 1, has(art_x, i) ? 2 : 1);
  }

  static std::vector<int> pick_interior(int blocks, int count, Rng& r) {
    std::vector<int> lines;
    for (int k = 1; k < blocks; ++k) lines.push_back(k);
    shuffle(lines, r);
    lines.resize(idx(count));
    std::sort(lines.begin(), lines.end());
    return lines;
  }

  bool interior(int n) const noexcept {
    const GridNode& g = nodes_[idx(n)];
    return g.i > 0 && g.j > 0 && g.i < spec_.blocks_x && g.j < spec_.blocks_y;
  }

  Expected<void, InitError> remove_segments() {
    Rng r = rng_.stream("town/removed");
    std::vector<int> candidates;
    for (std::size_t e = 0; e < edges_.size(); ++e)
      if (edges_[e].lanes == 1 && interior(edges_[e].a) && interior(edges_[e].b)) candidates.push_back(static_cast<int>(e));
    shuffle(candidates, r);
    int removed = 0;
    for (int e : candidates) {
      if (removed == spec_.removed_segments) break;
      GridEdge& g = edge(e);
      // Never two at one node: a node must stay an intersection (3 or 4 arms).
      if (node(g.a).degree() < 4 || node(g.b).degree() < 4) continue;
      g.removed = true;
      node(g.a).edges[idx(g.dir)] = -1;
      node(g.b).edges[idx(g.dir + 2)] = -1;
      ++removed;
    }
    if (removed < spec_.removed_segments)
      return platform::unexpected(spec_error("removed_segments = %d, but only %d interior single-lane segments can be left out "
                                             "without leaving an interior node with fewer than three roads",
                                             spec_.removed_segments, removed));
    return {};
  }

  // Every node but the four town corners (which the ring road rounds) is an intersection.
  void mark_intersections() {
    for (std::size_t k = 0; k < nodes_.size(); ++k) {
      if (nodes_[k].corner) continue;
      nodes_[k].intersection = static_cast<int>(intersection_nodes_.size());
      intersection_nodes_.push_back(static_cast<int>(k));
    }
  }

  // Half width of the lanes of the road leaving node n in direction dir (0 if none).
  double arm_half_width(int n, int dir) const noexcept {
    const int e = nodes_[idx(n)].edges[idx(dir & 3)];
    return e < 0 ? 0.0 : spec_.lane_width * edges_[idx(e)].lanes;
  }
  // Where the lanes of an arm end: past the kerb corners, whose centres sit corner_radius
  // beyond the kerbs of the crossing road.
  double setback(int n, int dir) const noexcept {
    return std::max(arm_half_width(n, dir + 1), arm_half_width(n, dir + 3)) + spec_.corner_radius;
  }

  // The bow of an edge: curve_bulge, or less where the edge is too short to bend that far
  // no tighter than kMinCurveRadius (the profile bulge * sin^2 has curvature
  // bulge * 2 pi^2 / span^2 at its middle and ends).
  double feasible_bulge(const GridEdge& g) const noexcept {
    const double span = bow_span(g);
    return span > 0.0 ? std::min(spec_.curve_bulge, span * span / (2.0 * kPi * kPi * kMinCurveRadius)) : 0.0;
  }
  double bow_span(const GridEdge& g) const noexcept {
    const double len = norm(nodes_[idx(g.b)].p - nodes_[idx(g.a)].p);
    return len - setback(g.a, g.dir) - setback(g.b, g.dir + 2) - 2.0 * kCurveMargin;
  }

  Expected<void, InitError> choose_curves() {
    Rng r = rng_.stream("town/curves");
    std::vector<int> candidates;
    for (std::size_t e = 0; e < edges_.size(); ++e) {
      const GridEdge& g = edges_[e];
      const GridNode &a = nodes_[idx(g.a)], &b = nodes_[idx(g.b)];
      const bool border = g.dir == 0 ? (a.j == 0 || a.j == spec_.blocks_y) : (a.i == 0 || a.i == spec_.blocks_x);
      if (border && !a.corner && !b.corner && feasible_bulge(g) >= 0.5 * spec_.curve_bulge) candidates.push_back(static_cast<int>(e));
    }
    if (static_cast<int>(candidates.size()) < spec_.curved_segments)
      return platform::unexpected(spec_error("curved_segments = %d, but only %zu ring-road segments between two T intersections can bow out "
                                             "by at least half of curve_bulge = %.1f m with bends no tighter than %.0f m radius",
                                             spec_.curved_segments, candidates.size(), spec_.curve_bulge, kMinCurveRadius));
    shuffle(candidates, r);
    for (int k = 0; k < spec_.curved_segments; ++k) {
      GridEdge& g = edge(candidates[idx(k)]);
      g.curved = true;
      g.bulge = feasible_bulge(g);
      const GridNode& a = node(g.a);
      g.bulge_dir = g.dir == 0 ? Vec2{0, a.j == 0 ? -1.0 : 1.0} : Vec2{a.i == 0 ? -1.0 : 1.0, 0};
    }
    return {};
  }

  // ---- roads ----------------------------------------------------------------------------

  void plan_roads() {
    for (int n : intersection_nodes_)
      for (int dir = 0; dir < 4; ++dir) {
        const int first = node(n).edges[idx(dir)];
        if (first < 0 || edge(first).road >= 0) continue;
        RoadPlan plan;
        plan.start_node = n;
        plan.start_dir = dir;
        plan.lanes = edge(first).lanes;
        const int road_id = static_cast<int>(plans_.size());
        std::vector<Vec2> corners{node(n).p};
        int cur = n, d = dir;
        for (;;) {
          const int e = node(cur).edges[idx(d)];
          edge(e).road = road_id;
          plan.edges.push_back(e);
          cur = other_end(e, cur);
          corners.push_back(node(cur).p);
          if (!node(cur).corner) break;
          for (int d2 = 0; d2 < 4; ++d2)
            if (d2 != ((d + 2) & 3) && node(cur).edges[idx(d2)] >= 0) {
              d = d2;
              break;
            }
        }
        plan.end_node = cur;
        plan.end_dir = (d + 2) & 3;
        plan.setback_start = setback(plan.start_node, plan.start_dir);
        plan.setback_end = setback(plan.end_node, plan.end_dir);
        plan.straight = plan.edges.size() == 1 && !edge(plan.edges[0]).curved;
        plan.full = reference_line(plan, corners);
        plans_.push_back(std::move(plan));
      }
  }

  // Centre to centre: straight legs (bowed where the edge is curved) with a quarter-circle
  // fillet of town_corner_radius at each town corner.
  std::vector<Vec2> reference_line(const RoadPlan& plan, const std::vector<Vec2>& pts) const {
    const double radius = spec_.town_corner_radius;
    std::vector<Vec2> out;
    const std::size_t legs = pts.size() - 1;
    for (std::size_t k = 0; k < legs; ++k) {
      const Vec2 p = pts[k], q = pts[k + 1], d = unit(q - p);
      const double len = norm(q - p);
      const double u0 = k > 0 ? radius : 0.0, u1 = len - (k + 1 < legs ? radius : 0.0);
      const GridEdge& g = edges_[idx(plan.edges[k])];
      const auto steps = static_cast<int>(std::ceil((u1 - u0) / kReferenceStep));
      for (int s = k > 0 ? 1 : 0; s <= steps; ++s) {
        const double u = u0 + (u1 - u0) * s / steps;
        out.push_back(p + u * d + bow(g, u, len, plan) * g.bulge_dir);
      }
      if (k + 1 < legs) {
        const Vec2 next = unit(pts[k + 2] - q);
        const Vec2 centre = q - radius * d + radius * next;
        const double sweep = (cross(d, next) > 0.0 ? 0.5 : -0.5) * kPi;
        const double phi0 = heading_of(-1.0 * next);
        const auto arc_steps = static_cast<int>(std::ceil(radius * 0.5 * kPi / kReferenceStep));
        for (int s = 1; s <= arc_steps; ++s) {
          const double phi = phi0 + sweep * s / arc_steps;
          out.push_back(centre + radius * Vec2{std::cos(phi), std::sin(phi)});
        }
      }
    }
    return out;
  }

  double bow(const GridEdge& g, double u, double len, const RoadPlan& plan) const noexcept {
    if (!g.curved) return 0.0;
    // The road runs straight out of both intersections, so their arms stay on the grid axes.
    const bool forward = plan.start_node == g.a;
    const double sa = forward ? plan.setback_start : plan.setback_end, sb = forward ? plan.setback_end : plan.setback_start;
    const double from_a = forward ? u : len - u;
    const double a = sa + kCurveMargin, b = len - sb - kCurveMargin;
    if (from_a <= a || from_a >= b) return 0.0;
    const double t = std::sin(kPi * (from_a - a) / (b - a));
    return g.bulge * t * t;
  }

  void choose_parking() {
    Rng r = rng_.stream("town/parking");
    for (RoadPlan& plan : plans_) {
      const double len = norm(plan.full.back() - plan.full.front()) - plan.setback_start - plan.setback_end;
      if (!plan.straight || len < 2.0 * (parking_flat() + kParkingTaper) + 12.0) continue;
      plan.park_right = r.bernoulli(spec_.parking_share) ? spec_.parking_width : 0.0;
      plan.park_left = r.bernoulli(spec_.parking_share) ? spec_.parking_width : 0.0;
    }
  }
  // The kerb runs at lane width near intersections, so crossings there meet the sidewalk.
  double parking_flat() const noexcept { return spec_.crossing_width + 1.5; }
  double parking_share_at(double u, double len) const noexcept {
    return smoothstep((std::min(u, len - u) - parking_flat()) / kParkingTaper);
  }

  void build_road_lanes() {
    for (std::size_t k = 0; k < plans_.size(); ++k) {
      RoadPlan& plan = plans_[k];
      const double total = cumulative_length(plan.full).back();
      Road road;
      road.id = static_cast<int>(k);
      road.reference = trim(plan.full, plan.setback_start, total - plan.setback_end);
      road.lane_width = spec_.lane_width;
      road.parking_right = plan.park_right;
      road.parking_left = plan.park_left;
      road.sidewalk_width = spec_.sidewalk_width;
      road.arterial = plan.lanes > 1;
      road.start_intersection = node(plan.start_node).intersection;
      road.end_intersection = node(plan.end_node).intersection;
      const double speed = road.arterial ? spec_.speed_arterial : spec_.speed_local;
      for (int side = 0; side < 2; ++side) {
        const std::vector<Vec2> base = side == 0 ? road.reference : reversed(road.reference);
        std::vector<int>& ids = side == 0 ? road.forward_lanes : road.backward_lanes;
        for (int l = 0; l < plan.lanes; ++l) {
          Lane lane;
          lane.id = static_cast<int>(parts_.lanes.size());
          lane.road = road.id;
          // Numbered from the kerb (lane 0 has no right neighbour), so lane 0 lies furthest
          // right of the centre line.
          const double off = -(plan.lanes - l - 0.5) * spec_.lane_width;
          lane.points = resample(offset_line(base, [off](double, double) { return off; }), kMaxLaneSpacing);
          lane.width = spec_.lane_width;
          lane.speed_limit = speed;
          if (!ids.empty()) {
            lane.right_neighbour = ids.back();
            parts_.lanes[idx(ids.back())].left_neighbour = lane.id;
          }
          ids.push_back(lane.id);
          parts_.lanes.push_back(std::move(lane));
        }
      }
      parts_.roads.push_back(std::move(road));
    }
  }

  // ---- intersections ----------------------------------------------------------------------

  void build_intersections() {
    for (int n : intersection_nodes_) {
      Intersection x;
      x.id = node(n).intersection;
      x.centre = node(n).p;
      x.kind = node(n).degree() == 4 ? IntersectionKind::kFourWay : IntersectionKind::kT;
      for (int dir = 0; dir < 4; ++dir) {
        const int e = node(n).edges[idx(dir)];
        if (e < 0) continue;
        const RoadPlan& plan = plans_[idx(edge(e).road)];
        const Road& road = parts_.roads[idx(edge(e).road)];
        IntersectionArm arm;
        arm.road = road.id;
        arm.direction = kDirs[idx(dir)];
        arm.setback = setback(n, dir);
        const bool starts_here = plan.start_node == n && plan.start_dir == dir;
        arm.incoming = starts_here ? road.backward_lanes : road.forward_lanes;
        arm.outgoing = starts_here ? road.forward_lanes : road.backward_lanes;
        x.arms.push_back(std::move(arm));
      }
      add_connectors(x);
      parts_.intersections.push_back(std::move(x));
    }
  }

  static int quarter_turns(Vec2 from, Vec2 to) noexcept {
    const double c = cross(from, to), d = dot(from, to);
    if (d > 0.7) return 0;
    if (d < -0.7) return 2;
    return c > 0.0 ? 1 : 3;
  }

  void add_connectors(Intersection& x) {
    for (const IntersectionArm& in : x.arms)
      for (const IntersectionArm& out : x.arms) {
        if (&in == &out) continue;
        const Vec2 travel = -1.0 * in.direction;
        const int turn = quarter_turns(travel, out.direction);
        std::vector<std::pair<int, int>> pairs;  // (incoming lane, outgoing lane)
        if (turn == 0) {
          for (std::size_t k = 0; k < std::min(in.incoming.size(), out.outgoing.size()); ++k) pairs.emplace_back(in.incoming[k], out.outgoing[k]);
        } else if (turn == 1) {
          pairs.emplace_back(in.incoming.back(), out.outgoing.back());  // left turns from and into the inner lane
        } else if (turn == 3) {
          pairs.emplace_back(in.incoming.front(), out.outgoing.front());  // right turns kerb to kerb
        }
        for (const auto& [from, to] : pairs) add_connector(x, from, to, turn == 0 ? Movement::kStraight : turn == 1 ? Movement::kLeft : Movement::kRight,
                                                          travel, out.direction);
      }
    add_conflicts(x);
  }

  void add_connector(Intersection& x, int from, int to, Movement movement, Vec2 t0, Vec2 t1) {
    Lane& in = parts_.lanes[idx(from)];
    Lane& out = parts_.lanes[idx(to)];
    Lane c;
    c.id = static_cast<int>(parts_.lanes.size());
    c.intersection = x.id;
    c.movement = movement;
    c.points = resample(connector_path(in.points.back(), t0, out.points.front(), t1), kMaxLaneSpacing);
    c.width = spec_.lane_width;
    c.speed_limit = std::min(in.speed_limit, out.speed_limit);
    if (movement != Movement::kStraight) c.speed_limit = std::min(c.speed_limit, spec_.speed_turn);
    c.predecessors = {from};
    c.successors = {to};
    in.successors.push_back(c.id);
    out.predecessors.push_back(c.id);
    x.connectors.push_back(c.id);
    parts_.lanes.push_back(std::move(c));
  }

  // Paths that merge into one lane or pass closer than two half cars conflict; paths
  // from the same lane only diverge, and the car ahead is followed, not yielded to.
  void add_conflicts(Intersection& x) {
    for (std::size_t i = 0; i < x.connectors.size(); ++i)
      for (std::size_t k = i + 1; k < x.connectors.size(); ++k) {
        Lane& a = parts_.lanes[idx(x.connectors[i])];
        Lane& b = parts_.lanes[idx(x.connectors[k])];
        if (a.predecessors == b.predecessors) continue;
        if (a.successors == b.successors || min_distance(a.points, b.points) < kConflictDistance) {
          x.conflicts.emplace_back(a.id, b.id);
          a.conflicts.push_back(b.id);
          b.conflicts.push_back(a.id);
        }
      }
  }

  // ---- footways ---------------------------------------------------------------------------

  void add_sidewalk(std::vector<Vec2> points, int road, int intersection) {
    Sidewalk s;
    s.id = static_cast<int>(parts_.sidewalks.size());
    s.points = resample(points, kMaxLaneSpacing);
    s.width = spec_.sidewalk_width;
    s.road = road;
    s.intersection = intersection;
    parts_.sidewalks.push_back(std::move(s));
  }

  void build_sidewalks() {
    const double sw = spec_.sidewalk_width;
    for (const Road& road : parts_.roads) {
      const double hw = road.lanes_half_width();
      const double pr = road.parking_right, pl = road.parking_left;
      add_sidewalk(offset_line(road.reference, [&](double u, double len) { return -(hw + pr * parking_share_at(u, len) + 0.5 * sw); }), road.id, -1);
      add_sidewalk(offset_line(road.reference, [&](double u, double len) { return hw + pl * parking_share_at(u, len) + 0.5 * sw; }), road.id, -1);
    }
    // Around each kerb corner, and straight along the far side of a T.
    for (const Intersection& x : parts_.intersections)
      for (std::size_t k = 0; k < x.arms.size(); ++k) {
        const IntersectionArm& a = x.arms[k];
        const IntersectionArm& b = x.arms[(k + 1) % x.arms.size()];
        const int gap = quarter_turns(a.direction, b.direction);
        const double hw_a = parts_.roads[idx(a.road)].lanes_half_width();
        const double hw_b = parts_.roads[idx(b.road)].lanes_half_width();
        if (gap == 1) {
          const Vec2 centre = corner_centre(x, a);
          const double rho = spec_.corner_radius - 0.5 * sw;
          const double phi0 = heading_of(-1.0 * b.direction);
          std::vector<Vec2> arc;
          const auto steps = static_cast<int>(std::ceil(rho * 0.5 * kPi / kReferenceStep));
          for (int s = 0; s <= steps; ++s) {
            const double phi = phi0 - 0.5 * kPi * s / steps;
            arc.push_back(centre + rho * Vec2{std::cos(phi), std::sin(phi)});
          }
          add_sidewalk(std::move(arc), -1, x.id);
        } else if (gap == 2) {
          const Vec2 n = left_of(a.direction);
          add_sidewalk({x.centre + a.setback * a.direction + (hw_a + 0.5 * sw) * n, x.centre + b.setback * b.direction + (hw_b + 0.5 * sw) * n}, -1, x.id);
        }
      }
  }

  // The centre of the kerb arc between arm a and the arm counter-clockwise next to it.
  Vec2 corner_centre(const Intersection& x, const IntersectionArm& a) const noexcept {
    const double hw_a = parts_.roads[idx(a.road)].lanes_half_width();
    return x.centre + a.setback * a.direction + (hw_a + spec_.corner_radius) * left_of(a.direction);
  }

  Expected<void, InitError> build_crossings() {
    const double sw = spec_.sidewalk_width, cw = spec_.crossing_width;
    for (const Intersection& x : parts_.intersections)
      for (const IntersectionArm& arm : x.arms) {
        const double hw = parts_.roads[idx(arm.road)].lanes_half_width();
        const Vec2 mid = x.centre + (arm.setback + 0.5 * cw + 0.5) * arm.direction;
        const Vec2 n = left_of(arm.direction);
        add_crossing(mid + (hw + 0.5 * sw) * n, mid - (hw + 0.5 * sw) * n, arm.road, x.id);
      }
    Rng r = rng_.stream("town/crossings");
    std::vector<int> candidates;
    for (std::size_t k = 0; k < plans_.size(); ++k)
      if (plans_[k].straight && road_length(static_cast<int>(k)) >= 40.0) candidates.push_back(static_cast<int>(k));
    if (static_cast<int>(candidates.size()) < spec_.midblock_crossings)
      return platform::unexpected(spec_error("midblock_crossings = %d, but only %zu straight road segments are 40 m or longer", spec_.midblock_crossings,
                                             candidates.size()));
    shuffle(candidates, r);
    candidates.resize(idx(spec_.midblock_crossings));
    std::sort(candidates.begin(), candidates.end());
    for (int k : candidates) {
      const Road& road = parts_.roads[idx(k)];
      const double u = road_length(k) * r.uniform(0.35, 0.65);
      const Vec2 p = point_along(road.reference, u), n = left_of(unit(road.reference.back() - road.reference.front()));
      const double hw = road.lanes_half_width();
      add_crossing(p + (hw + road.parking_left + 0.5 * sw) * n, p - (hw + road.parking_right + 0.5 * sw) * n, k, -1);
      plans_[idx(k)].crossing_stations.push_back(u);
    }
    return {};
  }

  void add_crossing(Vec2 a, Vec2 b, int road, int intersection) {
    parts_.crossings.push_back(Crossing{static_cast<int>(parts_.crossings.size()), a, b, spec_.crossing_width, road, intersection});
  }

  double road_length(int road) const { return cumulative_length(parts_.roads[idx(road)].reference).back(); }
  static Vec2 point_along(const std::vector<Vec2>& line, double u) { return trim(line, u, u).front(); }

  // ---- static occluders -------------------------------------------------------------------

  void add_obstacle(ObstacleKind kind, const Box3& box) {
    obstacles_.push_back(StaticObstacle{static_cast<int>(obstacles_.size()), kind, box});
  }

  void place_parked_vehicles() {
    Rng r = rng_.stream("town/parked");
    const double cw = spec_.crossing_width;
    for (std::size_t k = 0; k < plans_.size(); ++k) {
      const RoadPlan& plan = plans_[k];
      const Road& road = parts_.roads[k];
      const Vec2 t = unit(road.reference.back() - road.reference.front()), n = left_of(t);
      const double len = road_length(static_cast<int>(k));
      for (int side = 0; side < 2; ++side) {
        const double park = side == 0 ? plan.park_right : plan.park_left;
        if (park <= 0.0) continue;
        const double lateral = (side == 0 ? -1.0 : 1.0) * (road.lanes_half_width() + 0.5 * park);
        const double yaw = heading_of(side == 0 ? t : -1.0 * t);  // parked facing the traffic of that side
        const double end = len - parking_flat() - kParkingTaper - 0.5;
        double u = parking_flat() + kParkingTaper + 0.5;
        while (u < end) {
          if (r.bernoulli(0.25)) u += r.uniform(4.0, 15.0);  // an empty stretch
          const bool truck = r.bernoulli(spec_.parked_truck_share);
          const double length = truck ? r.uniform(6.5, 9.0) : r.uniform(4.2, 4.9);
          const double width = truck ? r.uniform(2.3, 2.45) : r.uniform(1.75, 1.95);
          const double height = truck ? r.uniform(2.8, 3.6) : r.uniform(1.4, 1.6);
          double clear_of = -1.0;  // keep a crossing's zebra and a metre either side free
          for (double c : plan.crossing_stations)
            if (u + length > c - 0.5 * cw - 1.0 && u < c + 0.5 * cw + 1.0) clear_of = c + 0.5 * cw + 1.0;
          if (clear_of >= 0.0) {
            u = clear_of;
            continue;
          }
          if (u + length > end) break;
          const double jitter = truck ? 0.0 : r.uniform(-0.1, 0.1);
          const Vec2 c = point_along(road.reference, u + 0.5 * length) + (lateral + jitter) * n;
          add_obstacle(truck ? ObstacleKind::kParkedTruck : ObstacleKind::kParkedCar, Box3{{c.x, c.y, yaw}, 0.0, length, width, height});
          u += length + r.uniform(0.8, 3.0);
        }
      }
    }
  }

  // How far a road keeps things off: lanes, parking and the sidewalk.
  double road_clearance(const RoadPlan& plan) const noexcept {
    return spec_.lane_width * plan.lanes + std::max(plan.park_left, plan.park_right) + spec_.sidewalk_width;
  }

  bool clear_of_roads(const Box3& box, double margin) const {
    const double reach = 0.5 * std::hypot(box.length, box.width);
    for (const RoadPlan& plan : plans_) {
      const double need = road_clearance(plan) + margin;
      for (Vec2 p : plan.full) {
        if (norm(p - box.pose.position()) > reach + need) continue;
        if (distance_to_box(p, box) < need) return false;
      }
    }
    return true;
  }

  // Clearance of the block side on the road between two nodes (a plaza where it was left out).
  double side_clearance(int n0, int n1, Rng& r) const {
    int e = -1;
    for (int d = 0; d < 4; ++d)
      if (nodes_[idx(n0)].edges[idx(d)] >= 0 && other_end(nodes_[idx(n0)].edges[idx(d)], n0) == n1) e = nodes_[idx(n0)].edges[idx(d)];
    const double jitter = r.uniform(0.0, 3.0);
    if (e < 0) return kPlazaHalfWidth;
    return road_clearance(plans_[idx(edges_[idx(e)].road)]) + spec_.building_setback + jitter;
  }

  // A building that fits off every road, shrunk about its centre if it has to.
  void add_building(double x0, double x1, double y0, double y1, double height) {
    Box3 box{{0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0}, 0.0, x1 - x0, y1 - y0, height};
    for (int k = 0; k < 12; ++k) {
      if (box.length < kMinBuilding || box.width < kMinBuilding) return;
      if (clear_of_roads(box, spec_.building_setback)) {
        add_obstacle(ObstacleKind::kBuilding, box);
        return;
      }
      box.length -= 2.0;
      box.width -= 2.0;
    }
  }

  void add_wall(Vec2 a, Vec2 b, Rng& r) {
    const Vec2 c = 0.5 * (a + b);
    const Box3 box{{c.x, c.y, heading_of(b - a)}, 0.0, norm(b - a), 0.3, r.uniform(2.0, 3.0)};
    if (box.length >= 2.0 && clear_of_roads(box, 0.5)) add_obstacle(ObstacleKind::kWall, box);
  }

  void place_buildings_and_walls() {
    Rng r = rng_.stream("town/buildings");
    for (int j = 0; j < spec_.blocks_y; ++j)
      for (int i = 0; i < spec_.blocks_x; ++i) {
        const int sw = node_at(i, j), se = node_at(i + 1, j), nw = node_at(i, j + 1), ne = node_at(i + 1, j + 1);
        const double x0 = xs_[idx(i)] + side_clearance(sw, nw, r), x1 = xs_[idx(i + 1)] - side_clearance(se, ne, r);
        const double y0 = ys_[idx(j)] + side_clearance(sw, se, r), y1 = ys_[idx(j + 1)] - side_clearance(nw, ne, r);
        if (x1 - x0 < kMinBuilding || y1 - y0 < kMinBuilding) continue;
        if (r.bernoulli(spec_.building_share)) {
          place_block_buildings(x0, x1, y0, y1, r);
        } else {
          place_block_walls(x0, x1, y0, y1, r);
        }
      }
  }

  // One, two or four buildings with alleys between them; some alleys walled off at the
  // street, which hides what is in them.
  void place_block_buildings(double x0, double x1, double y0, double y1, Rng& r) {
    std::vector<std::pair<double, double>> cols{{x0, x1}}, rows{{y0, y1}};
    auto split = [&r](std::vector<std::pair<double, double>>& spans) {
      const auto [lo, hi] = spans[0];
      if (hi - lo < 2.0 * kMinBuilding + 12.0 || !r.bernoulli(0.6)) return;
      const double at = lo + (hi - lo) * r.uniform(0.35, 0.65), gap = r.uniform(4.0, 9.0);
      spans = {{lo, at - 0.5 * gap}, {at + 0.5 * gap, hi}};
    };
    split(cols);
    split(rows);
    for (const auto& [cx0, cx1] : cols)
      for (const auto& [ry0, ry1] : rows) {
        const double height = r.uniform(spec_.building_height_min, spec_.building_height_max);
        add_building(cx0 + r.uniform(0.0, 1.5), cx1 - r.uniform(0.0, 1.5), ry0 + r.uniform(0.0, 1.5), ry1 - r.uniform(0.0, 1.5), height);
      }
    if (cols.size() == 2) {
      const double g0 = cols[0].second, g1 = cols[1].first;
      if (r.bernoulli(0.5)) add_wall({g0, y0 + 0.15}, {g1, y0 + 0.15}, r);
      if (r.bernoulli(0.5)) add_wall({g0, y1 - 0.15}, {g1, y1 - 0.15}, r);
    }
    if (rows.size() == 2) {
      const double g0 = rows[0].second, g1 = rows[1].first;
      if (r.bernoulli(0.5)) add_wall({x0 + 0.15, g0}, {x0 + 0.15, g1}, r);
      if (r.bernoulli(0.5)) add_wall({x1 - 0.15, g0}, {x1 - 0.15, g1}, r);
    }
  }

  // An open block (a yard or a car park) behind an L of walls at one corner: the blind corner.
  void place_block_walls(double x0, double x1, double y0, double y1, Rng& r) {
    const int corner = r.integer(0, 3);
    const bool west = corner == 0 || corner == 3, south = corner < 2;
    const double cx = west ? x0 : x1, cy = south ? y0 : y1;
    const double ex = (west ? 1.0 : -1.0) * (x1 - x0) * r.uniform(0.5, 0.85);
    const double ey = (south ? 1.0 : -1.0) * (y1 - y0) * r.uniform(0.5, 0.85);
    add_wall({cx, cy}, {cx + ex, cy}, r);
    add_wall({cx, cy}, {cx, cy + ey}, r);
  }

  void place_rsus() {
    Rng r = rng_.stream("town/rsu");
    std::vector<int> order;
    for (const Intersection& x : parts_.intersections) order.push_back(x.id);
    shuffle(order, r);
    // 4-ways first: they see the most traffic.
    std::stable_partition(order.begin(), order.end(), [&](int id) { return parts_.intersections[idx(id)].kind == IntersectionKind::kFourWay; });
    order.resize(idx(std::min(spec_.rsu_count, static_cast<int>(order.size()))));
    std::sort(order.begin(), order.end());
    for (int id : order) {
      const Intersection& x = parts_.intersections[idx(id)];
      std::vector<std::size_t> corners;
      for (std::size_t k = 0; k < x.arms.size(); ++k)
        if (quarter_turns(x.arms[k].direction, x.arms[(k + 1) % x.arms.size()].direction) == 1) corners.push_back(k);
      const IntersectionArm& a = x.arms[corners[idx(r.integer(0, static_cast<int>(corners.size()) - 1))]];
      // At the back of the corner's footway, out of pedestrians' way.
      const Vec2 inward = unit(-1.0 * (a.direction + left_of(a.direction)));
      const Vec2 p = corner_centre(x, a) + (spec_.corner_radius - 0.8 * spec_.sidewalk_width) * inward;
      const double yaw = heading_of(x.centre - p);
      rsus_.push_back(RsuSite{static_cast<int>(rsus_.size()), id, {p.x, p.y, yaw}, r.uniform(spec_.rsu_height_min, spec_.rsu_height_max)});
    }
  }

  TownSpec spec_;
  std::uint64_t seed_;
  Rng rng_;
  std::vector<double> xs_, ys_;
  std::vector<GridNode> nodes_;
  std::vector<GridEdge> edges_;
  std::vector<int> intersection_nodes_;
  std::vector<RoadPlan> plans_;
  RoadNetworkParts parts_;
  std::vector<StaticObstacle> obstacles_;
  std::vector<RsuSite> rsus_;
};

}  // namespace

const char* obstacle_kind_name(ObstacleKind kind) noexcept {
  switch (kind) {
    case ObstacleKind::kBuilding: return "building";
    case ObstacleKind::kWall: return "wall";
    case ObstacleKind::kParkedCar: return "parked car";
    case ObstacleKind::kParkedTruck: return "parked truck";
  }
  return "?";
}

Expected<void, InitError> validate(const TownSpec& s) {
  auto range = [](double v, double lo, double hi) { return v >= lo && v <= hi; };
  if (s.blocks_x < 2 || s.blocks_x > 12 || s.blocks_y < 2 || s.blocks_y > 12)
    return platform::unexpected(spec_error("blocks_x = %d and blocks_y = %d must each be in [2, 12] (fewer leaves the ring road without intersections)",
                                           s.blocks_x, s.blocks_y));
  if (!range(s.lane_width, 2.5, 5.0)) return platform::unexpected(spec_error("lane_width = %.2f m must be in [2.5, 5] m", s.lane_width));
  if (!range(s.sidewalk_width, 1.0, 6.0)) return platform::unexpected(spec_error("sidewalk_width = %.2f m must be in [1, 6] m", s.sidewalk_width));
  if (!(s.corner_radius > s.sidewalk_width + 0.5) || s.corner_radius > 20.0)
    return platform::unexpected(spec_error("corner_radius = %.2f m must exceed sidewalk_width + 0.5 m (%.2f m), so the footway fits round the kerb "
                                           "corner, and be at most 20 m",
                                           s.corner_radius, s.sidewalk_width + 0.5));
  if (!range(s.block_pitch, 40.0, 400.0) || !range(s.pitch_jitter, 0.0, 0.25 * s.block_pitch))
    return platform::unexpected(spec_error("block_pitch = %.1f m must be in [40, 400] m and pitch_jitter = %.1f m in [0, block_pitch / 4]",
                                           s.block_pitch, s.pitch_jitter));
  if (s.arterials_x < 0 || s.arterials_x > s.blocks_x - 1 || s.arterials_y < 0 || s.arterials_y > s.blocks_y - 1)
    return platform::unexpected(spec_error("arterials_x = %d / arterials_y = %d: arterials are interior roads, of which there are %d / %d",
                                           s.arterials_x, s.arterials_y, s.blocks_x - 1, s.blocks_y - 1));
  const double shortest = s.block_pitch - 2.0 * s.pitch_jitter;
  const double deepest = 2.0 * s.lane_width + s.corner_radius;  // the setback where an arterial crosses
  if (shortest - 2.0 * deepest < 20.0)
    return platform::unexpected(spec_error("block_pitch - 2 pitch_jitter = %.1f m leaves less than 20 m of road between intersections "
                                           "whose lanes end %.1f m from their centres",
                                           shortest, deepest));
  const double ring = s.lane_width + s.sidewalk_width + 2.0;
  if (s.town_corner_radius < ring || s.town_corner_radius + deepest + 10.0 > shortest)
    return platform::unexpected(spec_error("town_corner_radius = %.1f m must be at least %.1f m (lane, sidewalk and 2 m inside the bend) and at most "
                                           "%.1f m (block_pitch - 2 pitch_jitter - setback - 10 m)",
                                           s.town_corner_radius, ring, shortest - deepest - 10.0));
  if (s.removed_segments < 0 || s.curved_segments < 0 || s.midblock_crossings < 0 || s.rsu_count < 0)
    return platform::unexpected(spec_error("removed_segments, curved_segments, midblock_crossings and rsu_count must not be negative"));
  if (s.curved_segments > 0 && !(s.curve_bulge > 0.0 && s.curve_bulge <= 0.25 * s.block_pitch))
    return platform::unexpected(spec_error("curve_bulge = %.1f m must be in (0, block_pitch / 4]", s.curve_bulge));
  const int intersections = (s.blocks_x + 1) * (s.blocks_y + 1) - 4;
  if (s.rsu_count > intersections)
    return platform::unexpected(spec_error("rsu_count = %d, but the town has %d intersections", s.rsu_count, intersections));
  if (!(s.speed_local > 0.0 && s.speed_arterial > 0.0 && s.speed_turn > 0.0))
    return platform::unexpected(spec_error("speed limits must be positive"));
  if (!range(s.parking_share, 0.0, 1.0) || !range(s.parked_truck_share, 0.0, 1.0) || !range(s.building_share, 0.0, 1.0))
    return platform::unexpected(spec_error("parking_share, parked_truck_share and building_share are shares in [0, 1]"));
  if (!range(s.parking_width, 2.0, 4.0)) return platform::unexpected(spec_error("parking_width = %.2f m must be in [2, 4] m", s.parking_width));
  if (!(s.building_height_min > 0.0 && s.building_height_min <= s.building_height_max))
    return platform::unexpected(spec_error("building heights need 0 < building_height_min (%.1f m) <= building_height_max (%.1f m)",
                                           s.building_height_min, s.building_height_max));
  if (!(s.rsu_height_min > 0.0 && s.rsu_height_min <= s.rsu_height_max))
    return platform::unexpected(spec_error("RSU heights need 0 < rsu_height_min (%.1f m) <= rsu_height_max (%.1f m)", s.rsu_height_min, s.rsu_height_max));
  if (!range(s.building_setback, 0.0, 20.0) || !range(s.crossing_width, 1.0, 8.0))
    return platform::unexpected(spec_error("building_setback must be in [0, 20] m and crossing_width in [1, 8] m"));
  if (!range(s.raster_cell, 0.05, 5.0)) return platform::unexpected(spec_error("raster_cell = %.3f m must be in [0.05, 5] m", s.raster_cell));
  return {};
}

Expected<Town, InitError> generate_town(const TownSpec& spec, std::uint64_t seed) {
  if (auto ok = validate(spec); !ok) return platform::unexpected(ok.error());
  Generator generator(spec, seed);
  return generator.run();
}

// ---- Town queries --------------------------------------------------------------------------

std::vector<LanePoint> Town::vehicle_spawn_points(double spacing, double end_margin) const {
  std::vector<LanePoint> out;
  if (!(spacing > 0.0)) return out;
  for (const Lane& lane : network.lanes()) {
    if (lane.is_connector()) continue;
    for (double s = end_margin; s <= lane.length() - end_margin; s += spacing) {
      const Vec2 p = network.point_at(lane.id, s);
      // A car's half length plus a metre from any zebra.
      if (!crossings_near(p, 0.5 * spec.crossing_width + 3.5).empty()) continue;
      out.push_back({lane.id, s});
    }
  }
  return out;
}

std::vector<SidewalkPoint> Town::sidewalk_points(double spacing) const {
  std::vector<SidewalkPoint> out;
  if (!(spacing > 0.0)) return out;
  for (const Sidewalk& walk : network.sidewalks()) {
    const std::vector<double> s = cumulative_length(walk.points);
    double next = 0.0;
    for (std::size_t i = 0; i + 1 < walk.points.size(); ++i) {
      const Vec2 d = walk.points[i + 1] - walk.points[i];
      while (next <= s[i + 1] && s[i + 1] > s[i]) {
        const double t = (next - s[i]) / (s[i + 1] - s[i]);
        const Vec2 p = walk.points[i] + t * d;
        out.push_back({walk.id, next, {p.x, p.y, heading_of(d)}});
        next += spacing;
      }
    }
  }
  return out;
}

std::vector<int> Town::crossings_near(Vec2 p, double radius) const {
  std::vector<std::pair<double, int>> found;
  for (const Crossing& c : network.crossings()) {
    const double d = distance_to_segment(p, c.a, c.b);
    if (d <= radius) found.emplace_back(d, c.id);
  }
  std::sort(found.begin(), found.end());
  std::vector<int> out;
  for (const auto& [d, id] : found) out.push_back(id);
  return out;
}

Bounds2 Town::bounds() const noexcept {
  Bounds2 b = network.bounds();
  auto grow = [&b](Vec2 p) {
    b.min = {std::min(b.min.x, p.x), std::min(b.min.y, p.y)};
    b.max = {std::max(b.max.x, p.x), std::max(b.max.y, p.y)};
  };
  for (const Sidewalk& s : network.sidewalks())
    for (Vec2 p : s.points) grow(p);
  for (const StaticObstacle& o : obstacles)
    for (Vec2 p : o.box.corners()) grow(p);
  return b;
}

TownSummary Town::summary() const {
  TownSummary s;
  s.roads = static_cast<int>(network.roads().size());
  for (const Lane& lane : network.lanes()) {
    (lane.is_connector() ? s.connector_lanes : s.road_lanes) += 1;
    s.lane_km += lane.length() / 1000.0;
    if (!lane.is_connector()) s.road_lane_km += lane.length() / 1000.0;
  }
  for (const Intersection& x : network.intersections()) (x.kind == IntersectionKind::kFourWay ? s.intersections_four_way : s.intersections_t) += 1;
  for (const Sidewalk& w : network.sidewalks()) s.sidewalk_km += cumulative_length(w.points).back() / 1000.0;
  for (const Crossing& c : network.crossings()) (c.intersection >= 0 ? s.crossings_at_intersections : s.crossings_mid_block) += 1;
  for (const StaticObstacle& o : obstacles) {
    switch (o.kind) {
      case ObstacleKind::kBuilding: ++s.buildings; break;
      case ObstacleKind::kWall: ++s.walls; break;
      case ObstacleKind::kParkedCar: ++s.parked_cars; break;
      case ObstacleKind::kParkedTruck: ++s.parked_trucks; break;
    }
  }
  s.rsus = static_cast<int>(rsus.size());
  s.extent = bounds();
  return s;
}

}  // namespace s2d::sim
