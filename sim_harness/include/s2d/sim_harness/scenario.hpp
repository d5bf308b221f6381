#pragma once
// Scenarios and the route suite. A scenario is a route for the ego through one event site
// of the town, the event's road users with their triggers, the supporters placed where they
// see what the ego cannot, and background traffic around the route. The named scenarios are
// those of the paper's closed-loop figures plus two traffic situations:
//
//   pedestrian_crossing    pedestrians come round a building corner onto the zebra of the
//                          ego's exit arm as it crosses an intersection (RSU at the corner,
//                          a supporter on the cross road)
//   bicycle_overtaking     a bicycle ahead in a single-lane street, hidden behind a van (a
//                          supporter) that passes it; oncoming traffic limits the gaps
//   pedestrian_blind_spot  a pedestrian (sometimes a child) steps out from behind a truck
//                          parked at the kerb (an oncoming supporter and one ahead see behind it)
//   dense_intersection     the ego turns left across heavy traffic from all arms at a 4-way
//                          (RSU; a supporter queued opposite)
//   high_speed_road        an arterial with faster traffic; a pedestrian crosses from the far
//                          side in front of a supporter in the left lane (the multiple threat)
//
// The town is fixed like CARLA's Town05 (sil_town_spec(), seed kSilTownSeed); everything else
// comes from the route's seed. The suite is `count` routes of a few hundred metres, the
// kinds in turn, each kind's sites in an order drawn from the suite seed.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "s2d/platform/status.hpp"
#include "s2d/sim_harness/town.hpp"
#include "s2d/sim_harness/world.hpp"

namespace s2d::sim {

enum class ScenarioKind : std::uint8_t {
  kPedestrianCrossing,
  kBicycleOvertaking,
  kPedestrianBlindSpot,
  kDenseIntersection,
  kHighSpeedRoad,
};
inline constexpr std::size_t kScenarioKindCount = 5;

struct ScenarioInfo {
  ScenarioKind kind;
  std::string_view name;
  std::string_view description;
};

[[nodiscard]] std::span<const ScenarioInfo> scenario_catalogue() noexcept;
[[nodiscard]] std::string_view to_string(ScenarioKind kind) noexcept;
[[nodiscard]] std::optional<ScenarioKind> scenario_by_name(std::string_view name) noexcept;

// The harness's map: the default town with an RSU at every 4-way (and one T), more mid-block
// zebras, and a few more parked trucks.
[[nodiscard]] TownSpec sil_town_spec() noexcept;
inline constexpr std::uint64_t kSilTownSeed = 1;

struct TrafficDensity {
  int vehicles = 28;
  int bicycles = 3;
  int pedestrians = 36;
  double vehicle_radius_m = 110.0;   // spawned this close to the route
  double pedestrian_radius_m = 50.0;
  double cross_probability = 0.45;   // of a pedestrian taking a zebra it passes
};

// One route of a suite (or a named scenario's run).
struct RouteSpec {
  std::string name;
  ScenarioKind kind = ScenarioKind::kPedestrianCrossing;
  std::uint64_t seed = 0;
  int site = 0;  // which of the kind's sites (taken modulo their number)
};

struct Scenario {
  RouteSpec spec;
  std::string description;  // one line: what happens where
  World world;
  int ego = -1;
  std::vector<int> supporters;        // vehicle agents, each to be driven by its own Expert
  std::vector<std::uint32_t> events;  // track ids of the event's road users
  Route route;
};

// The candidate sites of a kind in a town, in a fixed order.
[[nodiscard]] int site_count(const Town& town, ScenarioKind kind);

[[nodiscard]] platform::Expected<Scenario, InitError> build_scenario(std::shared_ptr<const Town> town,
                                                                     const RouteSpec& spec, const WorldConfig& config,
                                                                     const TrafficDensity& density = {});

// The named scenario's route for a seed: its site drawn from the seed.
[[nodiscard]] RouteSpec scenario_route(const Town& town, ScenarioKind kind, std::uint64_t seed);
// The suite: `count` routes (at least 31 for the paper's table), kinds in turn.
inline constexpr int kDefaultSuiteRoutes = 31;
[[nodiscard]] std::vector<RouteSpec> route_suite(const Town& town, std::uint64_t seed, int count = kDefaultSuiteRoutes);

}  // namespace s2d::sim
