#pragma once
// Running routes: a scenario's world stepped at 0.05 s, the ego and every supporter vehicle
// driven by their own Expert every 0.1 s, the ego scored by a RouteMonitor, and occlusion
// measured from the LiDAR sweeps:
//
//   occluded_share = of the (frame, object) samples near the ego's route ahead (object centre
//   projecting onto the route within `ahead_m` ahead of the ego's progress and within
//   `lateral_m` of it), the share that the ego sees with fewer than `ego_max_points` LiDAR
//   points while some other agent (supporter vehicle or RSU) sees with `supporter_min_points`
//   or more: what collaboration can add. Objects are every road user but the ego itself.
//
// Results and JSON are deterministic: the same seed gives byte-identical JSON (wall-clock
// figures are returned apart and never written into the JSON).

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "s2d/runtime/control/waypoint_controller.hpp"
#include "s2d/sim_harness/can_actuation.hpp"
#include "s2d/sim_harness/expert.hpp"
#include "s2d/sim_harness/metrics.hpp"
#include "s2d/sim_harness/scenario.hpp"
#include "s2d/sim_harness/world.hpp"

namespace s2d::sim {

enum class RulesPreset : std::uint8_t { kV2xverse, kLeaderboard };

// Who moves the ego: the expert's own controls, or its waypoints through the runtime's
// actuation chain (PID, safety gate, CAN codec, emulated bus; can_actuation.hpp).
enum class EgoDriver : std::uint8_t { kExpert, kExpertThroughCan };
[[nodiscard]] std::string_view to_string(EgoDriver driver) noexcept;
[[nodiscard]] std::string_view to_string(RulesPreset preset) noexcept;
[[nodiscard]] RouteRules rules_of(RulesPreset preset) noexcept;

// Distance along the route ahead in equal bands of OcclusionRule::ahead_m (0-10-20-30 m).
inline constexpr std::size_t kOcclusionDistanceBands = 3;

struct OcclusionRule {
  double ahead_m = 30.0;
  double lateral_m = 8.0;
  std::uint32_t ego_max_points = 5;        // the ego sees it with fewer than this
  std::uint32_t supporter_min_points = 20; // some supporter sees it with at least this

  [[nodiscard]] bool ego_blind(std::uint32_t ego_points) const noexcept { return ego_points < ego_max_points; }
  [[nodiscard]] bool supporter_sees(std::uint32_t best_other_points) const noexcept {
    return best_other_points >= supporter_min_points;
  }
  [[nodiscard]] double band_width_m() const noexcept { return ahead_m / static_cast<double>(kOcclusionDistanceBands); }
  // Hidden from the ego, and seen by another agent: what only collaboration can find.
  [[nodiscard]] bool occluded(std::uint32_t ego_points, std::uint32_t best_other_points) const noexcept {
    return ego_blind(ego_points) && supporter_sees(best_other_points);
  }
};

// One population's counts: samples, the ego blind to them, and of those, seen by a supporter.
struct OcclusionTally {
  std::uint64_t samples = 0;
  std::uint64_t ego_blind = 0;
  std::uint64_t covered = 0;

  void count(bool blind, bool seen_by_supporter) noexcept {
    ++samples;
    ego_blind += blind ? 1 : 0;
    covered += blind && seen_by_supporter ? 1 : 0;
  }
  [[nodiscard]] double share() const noexcept {
    return samples ? static_cast<double>(covered) / static_cast<double>(samples) : 0.0;
  }
  OcclusionTally& operator+=(const OcclusionTally& o) noexcept;
};

// Who a sample is: the ego's fellow agents, the scenario's event road users, or the
// background traffic. The split says which part of a scene makes (or fails to make) occlusion;
// supporters are tallied for that alone and are not in the share (they are not actors).
enum class OcclusionRole : std::uint8_t { kSupporter, kEvent, kBackground };
inline constexpr std::size_t kOcclusionRoleCount = 3;
[[nodiscard]] std::string_view to_string(OcclusionRole role) noexcept;

struct OcclusionStats {
  std::uint64_t frames = 0;            // sensed frames with the ego's sweep
  // (frame, actor) pairs near the route ahead; ego blind: fewer than ego_max_points;
  // covered: of those, some supporter sees with supporter_min_points or more.
  OcclusionTally all;
  std::array<OcclusionTally, kActorClassCount> by_class{};
  std::array<OcclusionTally, kOcclusionRoleCount> by_role{};
  std::array<OcclusionTally, kOcclusionDistanceBands> by_distance{};

  [[nodiscard]] double occluded_share() const noexcept { return all.share(); }
  OcclusionStats& operator+=(const OcclusionStats& o) noexcept;
};

struct RunOptions {
  RulesPreset rules = RulesPreset::kV2xverse;
  EgoDriver driver = EgoDriver::kExpert;
  runtime::ControlConfig control;  // for EgoDriver::kExpertThroughCan
  WorldConfig world;            // sensing.every_n_frames limits the sweeps to what statistics need
  ExpertConfig expert;
  TrafficDensity density;
  OcclusionRule occlusion;
  double max_sim_s = 0.0;       // stop after this much simulated time (0: the route's own timeout rules)
};

struct RouteOutcome {
  RouteSpec spec;
  std::string description;
  RouteResult result;
  OcclusionStats occlusion;
  double sim_s = 0.0;
  std::uint64_t steps = 0;
  std::uint64_t sweeps = 0;
  std::uint64_t gridlocks_cleared = 0;  // background rings broken (TrafficParams::gridlock_clear_s)
  std::array<std::uint64_t, kExpertReasonCount> expert_reasons{};  // decisions by ExpertReason
  EgoDriver driver = EgoDriver::kExpert;
  CanActuationStats actuation;  // EgoDriver::kExpertThroughCan only
  double wall_s = 0.0;          // not deterministic: never written to JSON
};

// What a frame observer sees (for pictures and, later, datasets): called after every step
// that sensed a frame, and on every 0.1 s frame when sensing is off (frame == nullptr then).
struct FrameView {
  const Scenario& scenario;
  const ExpertOutput& ego_plan;
  const SensedFrame* frame;
};
using FrameObserver = std::function<void(const FrameView&)>;

[[nodiscard]] platform::Expected<RouteOutcome, InitError> run_route(std::shared_ptr<const Town> town,
                                                                    const RouteSpec& spec, const RunOptions& options,
                                                                    const FrameObserver& observer = {});

// Counts one sensed frame into the statistics (exposed for tests with hand-made scenes).
void count_occlusion(const SensedFrame& frame, int ego, const RouteTrack& ego_track, const OcclusionRule& rule,
                     OcclusionStats& stats);

// The k-th route of a sequence of routes: the suite `suite` in turn, or, with `kind`, that
// scenario again and again with seeds counting up from `seed` (datasets and evaluations).
[[nodiscard]] RouteSpec route_in_sequence(const Town& town, std::optional<ScenarioKind> kind, std::uint64_t seed,
                                          const std::vector<RouteSpec>& suite, std::size_t k);

struct SuiteOutcome {
  std::uint64_t seed = 0;
  std::vector<RouteOutcome> routes;
  SuiteResult suite;
  OcclusionStats occlusion;
};

[[nodiscard]] SuiteOutcome summarise(std::uint64_t seed, std::vector<RouteOutcome> routes);

// JSON with the keys of metrics.hpp (driving_score, route_completion, infraction_penalty,
// infraction counts, the traffic-control note) and the scenario, rules and occlusion.
[[nodiscard]] std::string run_json(const RouteOutcome& outcome, const RunOptions& options);
[[nodiscard]] std::string suite_outcome_json(const SuiteOutcome& suite, const RunOptions& options);

}  // namespace s2d::sim
