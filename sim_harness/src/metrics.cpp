#include "s2d/sim_harness/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include <nlohmann/json.hpp>

namespace s2d::sim {

namespace {

// [LB compute_global_statistics]: max(km, 0.001), so a route that ended at its start does
// not divide by zero.
constexpr double kMinKm = 0.001;

bool finite(Vec2 p) noexcept { return std::isfinite(p.x) && std::isfinite(p.y); }

double factor(double penalty, std::uint32_t count) noexcept {
  return std::pow(penalty, static_cast<double>(count));
}

double per_km(std::uint32_t count, double metres) noexcept {
  return static_cast<double>(count) / std::max(metres / 1000.0, kMinKm);
}

void require(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("RouteMonitor: ") + what);
}

bool positive(double v) noexcept { return std::isfinite(v) && v > 0.0; }
bool is_factor(double v) noexcept { return std::isfinite(v) && v > 0.0 && v <= 1.0; }

void validate(const RouteRules& r) {
  require(is_factor(r.penalty_pedestrian) && is_factor(r.penalty_vehicle) && is_factor(r.penalty_static),
          "penalty factors must be in (0, 1]");
  require(is_factor(r.completion_share) && is_factor(r.deviation_max_share), "shares must be in (0, 1]");
  require(positive(r.arrival_distance_m) && positive(r.progress_window_m) && positive(r.deviation_max_m) &&
              positive(r.deviation_safe_m) && positive(r.collision_min_area_m) &&
              positive(r.collision_forget_area_m),
          "distances must be positive");
  require(std::isfinite(r.blocked_speed_m_s) && r.blocked_speed_m_s >= 0.0 && positive(r.blocked_time_s) &&
              positive(r.timeout_s_per_m) && std::isfinite(r.timeout_delay_s) && r.timeout_delay_s >= 0.0 &&
              std::isfinite(r.collision_same_object_s) && r.collision_same_object_s >= 0.0,
          "times and speeds must be finite and not negative");
}

std::vector<double> arc_lengths(const std::vector<Vec2>& route) {
  require(route.size() >= 2, "a route needs at least two points");
  std::vector<double> s(route.size(), 0.0);
  for (std::size_t i = 0; i < route.size(); ++i) {
    require(finite(route[i]), "route points must be finite");
    if (i > 0) s[i] = s[i - 1] + norm(route[i] - route[i - 1]);
  }
  require(s.back() > 0.0, "a route must have a length");
  return s;
}

}  // namespace

std::string_view to_string(RouteEnd end) noexcept {
  switch (end) {
    case RouteEnd::kRunning: return "running";
    case RouteEnd::kCompleted: return "completed";
    case RouteEnd::kRouteDeviation: return "route_deviation";
    case RouteEnd::kAgentBlocked: return "agent_blocked";
    case RouteEnd::kTimeout: return "route_timeout";
    case RouteEnd::kStopped: return "stopped";
  }
  return "unknown";
}

std::string_view to_string(CollisionKind kind) noexcept {
  switch (kind) {
    case CollisionKind::kPedestrian: return "pedestrian";
    case CollisionKind::kVehicle: return "vehicle";
    case CollisionKind::kStatic: return "static";
  }
  return "unknown";
}

RouteRules RouteRules::v2xverse() noexcept {
  RouteRules r;
  // [V2X] route_scenario.py: ActorSpeedAboveThresholdTest(speed_threshold=0.5,
  // below_threshold_max_time=30.0), INITIAL_SECONDS_DELAY = 8.0.
  r.blocked_speed_m_s = 0.5;
  r.blocked_time_s = 30.0;
  r.timeout_delay_s = 8.0;
  return r;
}

InfractionCounts& InfractionCounts::operator+=(const InfractionCounts& o) noexcept {
  collisions_pedestrian += o.collisions_pedestrian;
  collisions_vehicle += o.collisions_vehicle;
  collisions_layout += o.collisions_layout;
  off_road += o.off_road;
  route_deviation += o.route_deviation;
  route_timeout += o.route_timeout;
  agent_blocked += o.agent_blocked;
  return *this;
}

// ---------------------------------------------------------------------------------------
// RouteMonitor

RouteMonitor::RouteMonitor(std::vector<Vec2> route, RouteRules rules)
    : route_(std::move(route)), cumulative_(arc_lengths(route_)), rules_(rules) {
  validate(rules_);
  timeout_s_ = std::floor(rules_.timeout_s_per_m * cumulative_.back() + rules_.timeout_delay_s);
}

bool RouteMonitor::valid(const EgoSample& ego) const noexcept {
  if (!std::isfinite(ego.time_s) || !finite(ego.footprint.pose.position()) || !std::isfinite(ego.speed_m_s)) {
    return false;
  }
  return !started_ || ego.time_s >= time_s_;
}

RouteMonitor::Projection RouteMonitor::project(Vec2 p, double window_m) const noexcept {
  const double window_end = progress_m_ + window_m;
  Projection best{segment_, progress_m_, std::numeric_limits<double>::infinity()};
  for (std::size_t i = segment_; i + 1 < route_.size() && cumulative_[i] <= window_end; ++i) {
    const Vec2 a = route_[i], ab = route_[i + 1] - route_[i];
    const double len = cumulative_[i + 1] - cumulative_[i];
    // Only the part of the segment between the current progress and the window's end.
    const double t_lo = std::clamp((progress_m_ - cumulative_[i]) / std::max(len, 1e-12), 0.0, 1.0);
    const double t_hi = std::clamp((window_end - cumulative_[i]) / std::max(len, 1e-12), 0.0, 1.0);
    const double t = len > 0.0 ? std::clamp(dot(p - a, ab) / (len * len), t_lo, t_hi) : 0.0;
    const double d = norm(p - (a + t * ab));
    if (d < best.distance) best = {i, cumulative_[i] + t * len, d};  // ties: the earlier point
  }
  return best;
}

void RouteMonitor::advance(const EgoSample& ego, const Projection& proj) noexcept {
  if (proj.s <= progress_m_) return;  // progress is monotone
  const double gained = proj.s - progress_m_;
  progress_m_ = proj.s;
  segment_ = proj.segment;
  // [SR OutsideRouteLanesTest]: route distance gained while outside the lanes is "wrong".
  if (ego.outside_route_lanes) off_lanes_m_ += gained;
  // [SR InRouteTest]: route distance gained while not within offroad_min of the route.
  if (proj.distance >= rules_.deviation_safe_m) far_from_route_m_ += gained;
}

void RouteMonitor::check_completion(Vec2 location) noexcept {
  if (progress_m_ > rules_.completion_share * route_length_m() &&
      norm(location - route_.back()) < rules_.arrival_distance_m) {
    completed_ = true;
    end(RouteEnd::kCompleted);
  }
}

void RouteMonitor::check_deviation(double distance) noexcept {
  if (distance >= rules_.deviation_max_m || far_from_route_m_ > rules_.deviation_max_share * route_length_m()) {
    end(RouteEnd::kRouteDeviation);
  }
}

void RouteMonitor::check_blocked(const EgoSample& ego) noexcept {
  if (std::abs(ego.speed_m_s) >= rules_.blocked_speed_m_s) {
    last_fast_time_s_ = ego.time_s;
  } else if (ego.time_s - last_fast_time_s_ > rules_.blocked_time_s) {
    end(RouteEnd::kAgentBlocked);
  }
}

void RouteMonitor::check_timeout(double time_s) noexcept {
  // scenario_runner's TimeOut behaviour (srunner/scenariomanager/timer.py) fires once
  // elapsed >= timeout.
  if (time_s - start_time_s_ >= timeout_s_) end(RouteEnd::kTimeout);
}

void RouteMonitor::forget_far_collisions(Vec2 location) noexcept {
  std::erase_if(collision_spots_,
                [&](Vec2 spot) { return norm(location - spot) > rules_.collision_forget_area_m; });
  if (has_last_collision_ && time_s_ - last_collision_time_s_ > rules_.collision_same_object_s) {
    has_last_collision_ = false;
  }
}

void RouteMonitor::end(RouteEnd reason) noexcept {
  if (ended()) return;
  end_ = reason;
  if (reason == RouteEnd::kRouteDeviation) ++counts_.route_deviation;
  if (reason == RouteEnd::kTimeout) ++counts_.route_timeout;
  if (reason == RouteEnd::kAgentBlocked) ++counts_.agent_blocked;
}

void RouteMonitor::tick(const EgoSample& ego) noexcept {
  if (ended()) return;
  if (!valid(ego)) {
    ++rejected_;
    return;
  }
  const Vec2 location = ego.footprint.pose.position();
  double moved = 0.0;
  if (!started_) {
    started_ = true;
    start_time_s_ = last_fast_time_s_ = ego.time_s;
  } else {
    moved = norm(location - location_);
    odometer_m_ += moved;
  }
  time_s_ = ego.time_s;
  location_ = location;
  forget_far_collisions(location);

  const Projection proj = project(location, std::max(rules_.progress_window_m, 2.0 * moved));
  advance(ego, proj);
  check_completion(location);
  if (ended()) return;
  check_deviation(proj.distance);
  check_blocked(ego);
  check_timeout(ego.time_s);
}

void RouteMonitor::report_collision(CollisionKind kind, std::uint64_t other_id) {
  if (!started_ || ended()) return;
  if (has_last_collision_ && other_id == last_collision_id_) return;
  for (Vec2 spot : collision_spots_) {
    if (norm(location_ - spot) <= rules_.collision_min_area_m) return;
  }
  switch (kind) {
    case CollisionKind::kPedestrian: ++counts_.collisions_pedestrian; break;
    case CollisionKind::kVehicle: ++counts_.collisions_vehicle; break;
    case CollisionKind::kStatic: ++counts_.collisions_layout; break;
    default: return;  // not a kind the rules know: nothing to penalise
  }
  has_last_collision_ = true;
  last_collision_id_ = other_id;
  last_collision_time_s_ = time_s_;
  collision_spots_.push_back(location_);
}

void RouteMonitor::finish() noexcept { end(RouteEnd::kStopped); }

RouteResult RouteMonitor::result() const noexcept {
  RouteResult r;
  r.end = end_;
  r.infractions = counts_;
  r.route_length_m = route_length_m();
  r.route_completion = completed_ ? 100.0 : 100.0 * progress_m_ / r.route_length_m;
  // [LB] counts one outside-lanes event per route and multiplies the penalty by
  // (1 - wrong / travelled), both distances along the route.
  const double off_share = progress_m_ > 0.0 ? std::clamp(off_lanes_m_ / progress_m_, 0.0, 1.0) : 0.0;
  r.infractions.off_road = off_lanes_m_ > 0.0 ? 1U : 0U;
  r.infraction_penalty = factor(rules_.penalty_pedestrian, counts_.collisions_pedestrian) *
                         factor(rules_.penalty_vehicle, counts_.collisions_vehicle) *
                         factor(rules_.penalty_static, counts_.collisions_layout) * (1.0 - off_share);
  r.driving_score = std::max(r.route_completion * r.infraction_penalty, 0.0);
  r.route_completion_in_lanes = r.route_completion * (1.0 - off_share);

  r.completed_m = r.route_completion / 100.0 * r.route_length_m;
  r.off_route_lanes_m = off_lanes_m_;
  r.odometer_m = odometer_m_;
  r.duration_s = started_ ? time_s_ - start_time_s_ : 0.0;
  r.timeout_s = timeout_s_;
  r.collisions_per_km = per_km(counts_.collisions(), r.completed_m);
  r.mean_speed_m_s = r.duration_s > 0.0 ? odometer_m_ / r.duration_s : 0.0;
  r.rejected_samples = rejected_;
  return r;
}

// ---------------------------------------------------------------------------------------
// Suite

SuiteResult aggregate(std::span<const RouteResult> routes) noexcept {
  SuiteResult s;
  s.routes = routes.size();
  if (routes.empty()) return s;
  auto& lb = s.leaderboard_printed;
  for (const RouteResult& r : routes) {
    s.driving_score += r.driving_score;
    s.route_completion += r.route_completion;
    s.infraction_penalty += r.infraction_penalty;
    s.infractions += r.infractions;
    s.route_length_m += r.route_length_m;
    s.completed_m += r.completed_m;
    s.odometer_m += r.odometer_m;
    s.duration_s += r.duration_s;
    // [LB]: route_length_kms = max(score_route * route_length / 1000, 0.001), score in %.
    const double lb_km = std::max(r.route_completion * r.route_length_m / 1000.0, kMinKm);
    lb.collisions_pedestrian += static_cast<double>(r.infractions.collisions_pedestrian) / lb_km;
    lb.collisions_vehicle += static_cast<double>(r.infractions.collisions_vehicle) / lb_km;
    lb.collisions_layout += static_cast<double>(r.infractions.collisions_layout) / lb_km;
    lb.off_road += static_cast<double>(r.infractions.off_road) / lb_km;
  }
  const auto n = static_cast<double>(routes.size());
  s.driving_score /= n;
  s.route_completion /= n;
  s.infraction_penalty /= n;
  s.collisions_per_km = per_km(s.infractions.collisions(), s.completed_m);
  s.collisions_pedestrian_per_km = per_km(s.infractions.collisions_pedestrian, s.completed_m);
  s.collisions_vehicle_per_km = per_km(s.infractions.collisions_vehicle, s.completed_m);
  s.collisions_layout_per_km = per_km(s.infractions.collisions_layout, s.completed_m);
  s.off_road_per_km = per_km(s.infractions.off_road, s.completed_m);
  s.mean_speed_m_s = s.duration_s > 0.0 ? s.odometer_m / s.duration_s : 0.0;
  return s;
}

// ---------------------------------------------------------------------------------------
// JSON

namespace {

// ordered_json keeps the keys in the order written, which is the order a reader wants.
using json = nlohmann::ordered_json;

json infractions_json(const InfractionCounts& c) {
  return {{"collisions_pedestrian", c.collisions_pedestrian},
          {"collisions_vehicle", c.collisions_vehicle},
          {"collisions_layout", c.collisions_layout},
          {"off_road", c.off_road},
          {"route_deviation", c.route_deviation},
          {"route_timeout", c.route_timeout},
          {"agent_blocked", c.agent_blocked},
          // null, not 0: "never happened" and "cannot happen here" are different facts.
          {"red_light", nullptr},
          {"stop_sign", nullptr}};
}

json route_object(const RouteResult& r) {
  return {{"end_reason", std::string(to_string(r.end))},
          {"driving_score", r.driving_score},
          {"route_completion", r.route_completion},
          {"infraction_penalty", r.infraction_penalty},
          {"route_completion_in_lanes", r.route_completion_in_lanes},
          {"infractions", infractions_json(r.infractions)},
          {"route_length_m", r.route_length_m},
          {"completed_m", r.completed_m},
          {"off_route_lanes_m", r.off_route_lanes_m},
          {"odometer_m", r.odometer_m},
          {"duration_s", r.duration_s},
          {"timeout_s", r.timeout_s},
          {"collisions_per_km", r.collisions_per_km},
          {"mean_speed_m_s", r.mean_speed_m_s},
          {"rejected_samples", r.rejected_samples}};
}

}  // namespace

std::string route_json(const RouteResult& result) {
  json j = route_object(result);
  j["notes"] = json::array({std::string(kTrafficControlNote)});
  return j.dump(2);
}

std::string suite_json(const SuiteResult& s, std::span<const RouteResult> routes) {
  json list = json::array();
  for (const RouteResult& r : routes) list.push_back(route_object(r));
  const auto& lb = s.leaderboard_printed;
  json j = {{"driving_score", s.driving_score},
            {"route_completion", s.route_completion},
            {"infraction_penalty", s.infraction_penalty},
            {"route_count", s.routes},
            {"infractions", infractions_json(s.infractions)},
            {"per_km",
             {{"collisions", s.collisions_per_km},
              {"collisions_pedestrian", s.collisions_pedestrian_per_km},
              {"collisions_vehicle", s.collisions_vehicle_per_km},
              {"collisions_layout", s.collisions_layout_per_km},
              {"off_road", s.off_road_per_km}}},
            {"leaderboard_printed",
             {{"collisions_pedestrian", lb.collisions_pedestrian},
              {"collisions_vehicle", lb.collisions_vehicle},
              {"collisions_layout", lb.collisions_layout},
              {"off_road", lb.off_road}}},
            {"route_length_m", s.route_length_m},
            {"completed_m", s.completed_m},
            {"odometer_m", s.odometer_m},
            {"duration_s", s.duration_s},
            {"mean_speed_m_s", s.mean_speed_m_s},
            {"notes",
             json::array({std::string(kTrafficControlNote),
                          "per_km: events over kilometres of route completed, pooled over the suite; "
                          "leaderboard_printed: the leaderboard 1.0 formula (sum over routes of count / "
                          "(score_route[%] * length_km)), for comparing with published tables only"})},
            {"routes", list}};
  return j.dump(2);
}

}  // namespace s2d::sim
