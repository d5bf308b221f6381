#include "s2d/sim_harness/suite.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>

#include <nlohmann/json.hpp>

namespace s2d::sim {

namespace {

using json = nlohmann::ordered_json;


// How far ahead along the route the object is, when it projects onto
// (progress, progress + ahead) within `lateral` metres of the route; nothing otherwise.
std::optional<double> ahead_along_route(const RouteTrack& t, Vec2 p, const OcclusionRule& rule) {
  const auto& line = t.route.polyline;
  const double from = t.progress, to = t.progress + rule.ahead_m;
  double best = std::numeric_limits<double>::infinity();
  double best_s = from;
  for (std::size_t i = t.segment; i + 1 < line.size() && t.cumulative[i] <= to; ++i) {
    const double len = t.cumulative[i + 1] - t.cumulative[i];
    if (len <= 0.0) continue;
    const Vec2 a = line[i], ab = line[i + 1] - line[i];
    const double lo = std::clamp((from - t.cumulative[i]) / len, 0.0, 1.0);
    const double hi = std::clamp((to - t.cumulative[i]) / len, 0.0, 1.0);
    const double u = std::clamp(dot(p - a, ab) / (len * len), lo, hi);
    const double d = norm(p - (a + u * ab));
    if (d < best) {
      best = d;
      best_s = t.cumulative[i] + u * len;
    }
  }
  // At the ends of the window the clamped projection is not "beside the route".
  if (best <= rule.lateral_m && best_s > from + 1e-6 && best_s < to - 1e-6) return best_s - from;
  return std::nullopt;
}

OcclusionRole role_of(const ObjectState& o) noexcept {
  if (o.agent) return OcclusionRole::kSupporter;
  return o.event ? OcclusionRole::kEvent : OcclusionRole::kBackground;
}

std::size_t distance_band(double ahead, const OcclusionRule& rule) noexcept {
  const auto band = static_cast<std::size_t>(ahead / rule.ahead_m * static_cast<double>(kOcclusionDistanceBands));
  return std::min(band, kOcclusionDistanceBands - 1);
}

json tally_json(const OcclusionTally& t) {
  return {{"samples", t.samples}, {"ego_blind", t.ego_blind}, {"covered", t.covered}, {"occluded_share", t.share()}};
}

json occlusion_json(const OcclusionStats& o, const OcclusionRule& rule) {
  json by_class = json::object();
  for (std::size_t c = 0; c < kActorClassCount; ++c)
    by_class[std::string(to_string(static_cast<ActorClass>(c)))] = tally_json(o.by_class[c]);
  json by_role = json::object();
  for (std::size_t r = 0; r < kOcclusionRoleCount; ++r)
    by_role[std::string(to_string(static_cast<OcclusionRole>(r)))] = tally_json(o.by_role[r]);
  json by_distance = json::array();
  const double band = rule.band_width_m();
  for (std::size_t b = 0; b < kOcclusionDistanceBands; ++b) {
    json t = tally_json(o.by_distance[b]);
    t["from_m"] = band * static_cast<double>(b);
    t["to_m"] = band * static_cast<double>(b + 1);
    by_distance.push_back(std::move(t));
  }
  return {{"frames", o.frames},
          {"samples", o.all.samples},
          {"ego_blind", o.all.ego_blind},
          {"covered", o.all.covered},
          {"occluded_share", o.occluded_share()},
          {"by_class", by_class},
          {"by_role", by_role},
          {"by_distance", by_distance}};
}

json rule_json(const OcclusionRule& r) {
  return {{"ahead_m", r.ahead_m},
          {"lateral_m", r.lateral_m},
          {"ego_fewer_than_points", r.ego_max_points},
          {"supporter_at_least_points", r.supporter_min_points}};
}

json reasons_json(const RouteOutcome& o) {
  json j = json::object();
  for (std::size_t k = 0; k < o.expert_reasons.size(); ++k)
    j[std::string(to_string(static_cast<ExpertReason>(k)))] = o.expert_reasons[k];
  return j;
}

void describe_route(json& j, const RouteOutcome& o, const OcclusionRule& rule) {
  j["name"] = o.spec.name;
  j["scenario"] = std::string(to_string(o.spec.kind));
  j["seed"] = o.spec.seed;
  j["site"] = o.spec.site;
  j["description"] = o.description;
  j["occluded_share"] = o.occlusion.occluded_share();
  j["occlusion"] = occlusion_json(o.occlusion, rule);
  j["sim_s"] = o.sim_s;
  j["expert_decisions"] = reasons_json(o);
  j["gridlocks_cleared"] = o.gridlocks_cleared;
  j["driver"] = std::string(to_string(o.driver));
  if (o.driver == EgoDriver::kExpertThroughCan) {
    const CanActuationStats& a = o.actuation;
    j["actuation"] = {{"decisions", a.decisions},
                      {"plans_refused", a.plans_refused},
                      {"frames_sent", a.sender.frames_sent},
                      {"frames_applied", a.frames_applied},
                      {"frames_rejected", a.frames_rejected},
                      {"send_failures", a.sender.send_failures},
                      {"missed_ticks", a.sender.missed_ticks},
                      {"gate_interventions", a.gate_interventions}};
    json reasons = json::object();
    for (std::size_t k = 0; k < a.by_reason.size(); ++k)
      if (a.by_reason[k] > 0) reasons[drivers::can::intervention_name(static_cast<drivers::can::Intervention>(k))] = a.by_reason[k];
    j["actuation"]["gate_interventions_by_reason"] = reasons;
  }
}

}  // namespace

std::string_view to_string(EgoDriver driver) noexcept {
  return driver == EgoDriver::kExpertThroughCan ? "expert-can" : "expert";
}

std::string_view to_string(RulesPreset preset) noexcept {
  return preset == RulesPreset::kLeaderboard ? "leaderboard" : "v2xverse";
}

RouteRules rules_of(RulesPreset preset) noexcept {
  return preset == RulesPreset::kLeaderboard ? RouteRules::leaderboard() : RouteRules::v2xverse();
}

std::string_view to_string(OcclusionRole role) noexcept {
  switch (role) {
    case OcclusionRole::kSupporter: return "supporter";
    case OcclusionRole::kEvent: return "event";
    case OcclusionRole::kBackground: return "background";
  }
  return "?";
}

OcclusionTally& OcclusionTally::operator+=(const OcclusionTally& o) noexcept {
  samples += o.samples;
  ego_blind += o.ego_blind;
  covered += o.covered;
  return *this;
}

OcclusionStats& OcclusionStats::operator+=(const OcclusionStats& o) noexcept {
  frames += o.frames;
  all += o.all;
  for (std::size_t c = 0; c < kActorClassCount; ++c) by_class[c] += o.by_class[c];
  for (std::size_t r = 0; r < kOcclusionRoleCount; ++r) by_role[r] += o.by_role[r];
  for (std::size_t b = 0; b < kOcclusionDistanceBands; ++b) by_distance[b] += o.by_distance[b];
  return *this;
}

void count_occlusion(const SensedFrame& frame, int ego, const RouteTrack& track, const OcclusionRule& rule,
                     OcclusionStats& stats) {
  const AgentSweep* mine = frame.sweep_of(ego);
  if (!mine) return;
  ++stats.frames;
  for (std::size_t j = 0; j < frame.objects.size(); ++j) {
    const ObjectState& o = frame.objects[j];
    if (o.agent && o.agent_index == ego) continue;
    // The share is of the actors, as the SIL issue names them (vehicles, bicycles and
    // pedestrians of the traffic and the scenarios): parked vehicles are scenery, and the
    // supporter vehicles are the other viewpoints, tallied apart (by_role) and left out.
    if (o.parked) continue;
    const std::optional<double> ahead = ahead_along_route(track, o.box.pose.position(), rule);
    if (!ahead) continue;
    const bool blind = rule.ego_blind(mine->object_hits[j]);
    const bool seen = blind && rule.supporter_sees(frame.most_hits_but(ego, j));
    const OcclusionRole role = role_of(o);
    stats.by_role[static_cast<std::size_t>(role)].count(blind, seen);
    if (role == OcclusionRole::kSupporter) continue;
    stats.all.count(blind, seen);
    stats.by_class[static_cast<std::size_t>(o.cls)].count(blind, seen);
    stats.by_distance[distance_band(*ahead, rule)].count(blind, seen);
  }
}

platform::Expected<RouteOutcome, InitError> run_route(std::shared_ptr<const Town> town, const RouteSpec& spec,
                                                      const RunOptions& options, const FrameObserver& observer) {
  const auto wall_start = std::chrono::steady_clock::now();
  auto built = build_scenario(town, spec, options.world, options.density);
  if (!built) return platform::unexpected(built.error());
  Scenario& sc = *built;
  World& w = sc.world;
  RouteOutcome out;
  out.spec = spec;
  out.description = sc.description;

  RouteMonitor monitor(sc.route.polyline, rules_of(options.rules));
  const Rng expert_rng = Rng(spec.seed).stream("experts");
  Expert ego(w, sc.ego, options.expert, expert_rng.stream(0));
  std::vector<Expert> supporters;
  ExpertConfig supporter_config = options.expert;
  supporter_config.noise.enabled = false;  // the noise widens the ego's states only
  for (int a : sc.supporters)
    supporters.emplace_back(w, a, supporter_config, expert_rng.stream(static_cast<std::uint64_t>(a)));

  std::unique_ptr<CanActuatedEgo> can_ego;
  out.driver = options.driver;
  if (options.driver == EgoDriver::kExpertThroughCan) {
    auto created = CanActuatedEgo::create(options.control);
    if (!created) return platform::unexpected(created.error());
    can_ego = std::move(*created);
  }

  monitor.tick(w.ego_sample(sc.ego));
  const int per_frame = w.config().steps_per_frame;
  ExpertOutput plan;
  while (!monitor.ended()) {
    if (options.max_sim_s > 0.0 && w.time_s() >= options.max_sim_s) break;
    const bool cycle = w.steps() % static_cast<std::uint64_t>(per_frame) == 0;
    if (cycle) {
      plan = ego.drive(w);
      if (can_ego) {
        can_ego->decide(plan, w.agent(sc.ego).state.speed_m_s, w.time_s());
      } else {
        w.set_control(sc.ego, plan.control);
      }
      w.report_obstruction(sc.ego, plan.obstruction);
      w.report_held_short(sc.ego, plan.held_short);
      ++out.expert_reasons[static_cast<std::size_t>(plan.reason)];
      for (Expert& e : supporters) {
        if (!w.agent(e.agent()).active) continue;
        const ExpertOutput supporter = e.drive(w);
        w.set_control(e.agent(), supporter.control);
        w.report_obstruction(e.agent(), supporter.obstruction);
        w.report_held_short(e.agent(), supporter.held_short);
      }
    }
    if (can_ego) w.set_control(sc.ego, can_ego->step(w.time_s()));
    w.step();
    monitor.tick(w.ego_sample(sc.ego));
    for (const Contact& c : w.contacts())
      if (c.agent == sc.ego) monitor.report_collision(c.kind, c.other_id);
    if (w.sensed_last_step()) {
      count_occlusion(w.last_frame(), sc.ego, w.agent(sc.ego).track, options.occlusion, out.occlusion);
      if (observer) observer({sc, plan, &w.last_frame()});
    } else if (observer && w.steps() % static_cast<std::uint64_t>(per_frame) == 0 && !w.config().sensing.enabled) {
      observer({sc, plan, nullptr});
    }
  }
  if (!monitor.ended()) monitor.finish();
  out.result = monitor.result();
  out.sim_s = w.time_s();
  out.steps = w.steps();
  out.sweeps = w.counters().sweeps;
  out.gridlocks_cleared = w.counters().gridlocks_cleared;
  if (can_ego) out.actuation = can_ego->stats();
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return out;
}

SuiteOutcome summarise(std::uint64_t seed, std::vector<RouteOutcome> routes) {
  SuiteOutcome s;
  s.seed = seed;
  s.routes = std::move(routes);
  std::vector<RouteResult> results;
  for (const RouteOutcome& r : s.routes) {
    results.push_back(r.result);
    s.occlusion += r.occlusion;
  }
  s.suite = aggregate(results);
  return s;
}

std::string run_json(const RouteOutcome& o, const RunOptions& options) {
  json j = json::parse(route_json(o.result));
  describe_route(j, o, options.occlusion);
  j["rules"] = std::string(to_string(options.rules));
  j["occlusion_rule"] = rule_json(options.occlusion);
  return j.dump(2);
}

std::string suite_outcome_json(const SuiteOutcome& s, const RunOptions& options) {
  std::vector<RouteResult> results;
  for (const RouteOutcome& r : s.routes) results.push_back(r.result);
  json j = json::parse(suite_json(s.suite, results));
  for (std::size_t i = 0; i < s.routes.size(); ++i) describe_route(j["routes"][i], s.routes[i], options.occlusion);
  j["rules"] = std::string(to_string(options.rules));
  j["seed"] = s.seed;
  j["occluded_share"] = s.occlusion.occluded_share();
  j["occlusion"] = occlusion_json(s.occlusion, options.occlusion);
  j["occlusion_rule"] = rule_json(options.occlusion);
  std::uint64_t cleared = 0;
  for (const RouteOutcome& r : s.routes) cleared += r.gridlocks_cleared;
  j["gridlocks_cleared"] = cleared;
  j["sensing_every_n_frames"] = options.world.sensing.every_n_frames;
  return j.dump(2);
}

RouteSpec route_in_sequence(const Town& town, std::optional<ScenarioKind> kind, std::uint64_t seed,
                            const std::vector<RouteSpec>& suite, std::size_t k) {
  if (!kind) return suite[k % suite.size()];
  RouteSpec spec = scenario_route(town, *kind, seed + k);
  spec.name += "_seed" + std::to_string(seed + k);
  return spec;
}

}  // namespace s2d::sim
