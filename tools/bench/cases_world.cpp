#include "bench/cases_world.hpp"

#include <cstdio>
#include <cstdlib>
#include <memory>

#include "s2d/sim_harness/scenario.hpp"

namespace s2d::tools::bench {

namespace {

std::shared_ptr<sim::World> dense_intersection_world() {
  auto town = sim::generate_town(sim::sil_town_spec(), sim::kSilTownSeed);
  if (!town) {
    std::fprintf(stderr, "bench: %s\n", town.error().message.c_str());
    std::abort();
  }
  const auto shared = std::make_shared<const sim::Town>(std::move(*town));
  sim::WorldConfig config;
  config.sensing.enabled = false;
  auto sc = sim::build_scenario(shared, sim::scenario_route(*shared, sim::ScenarioKind::kDenseIntersection, 1), config,
                                sim::TrafficDensity{});
  if (!sc) {
    std::fprintf(stderr, "bench: %s\n", sc.error().message.c_str());
    std::abort();
  }
  auto world = std::make_shared<sim::World>(std::move(sc->world));
  for (int i = 0; i < 200; ++i) world->step();  // 10 s in: queues formed, traffic flowing
  return world;
}

}  // namespace

std::vector<BenchCase> world_cases() {
  auto world = dense_intersection_world();
  char shape[64];
  std::snprintf(shape, sizeof shape, "%zu actors, %zu agents", world->actors().size(), world->agents().size());
  BenchCase bc;
  bc.name = "world_step_dense_intersection";
  bc.shape = shape;
  bc.run = [world](int part, int) {
    if (part == 0) world->step();
  };
  return {bc};
}

}  // namespace s2d::tools::bench
