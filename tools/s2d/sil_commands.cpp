#include "s2d/sil_commands.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <span>
#include <optional>
#include <string>
#include <vector>

#include "cli/arg_parser.hpp"
#include "s2d/command_support.hpp"
#include "s2d/sim_harness/dataset_recorder.hpp"
#include "s2d/sim_harness/frame_render.hpp"
#include "s2d/sim_harness/scenario.hpp"
#include "s2d/sim_harness/suite.hpp"

namespace s2d::tools {

namespace {

using sim::RouteOutcome;
using sim::RunOptions;

// Options every running subcommand shares.
struct Common {
  std::uint64_t seed = 1;
  std::uint64_t town_seed = sim::kSilTownSeed;
  std::string driver = "expert";
  std::string rules = "v2xverse";
  std::string json_path;
  std::uint64_t sense_every = 1;
  bool no_lidar = false;
  bool noise = false;
  std::uint64_t occlusion_ahead_m = 30;
  std::uint64_t occlusion_lateral_m = 8;

  void add_to(ArgParser& p, std::uint64_t default_sense_every) {
    sense_every = default_sense_every;
    p.integer("seed", "N", "seed of everything but the map (default 1)", &seed, 0, UINT64_MAX);
    p.integer("town-seed", "N", "seed of the map (default 1, the fixed Town05-like town)", &town_seed, 0, UINT64_MAX);
    p.choice("driver", {"expert", "expert-can"},
             "who drives the ego: the expert's own controls (default), or its waypoints through PID, safety\n"
             "gate, CAN codec and the emulated bus (expert-can)", &driver);
    p.choice("rules", {"v2xverse", "leaderboard"},
             "route rules: V2Xverse's evaluator (blocked 30 s, default) or CARLA leaderboard 1.0", &rules);
    p.integer("sense-every", "N", "LiDAR sweeps every N-th 0.1 s frame (occlusion statistics)", &sense_every, 1, 1000);
    p.flag("no-lidar", "no LiDAR at all (no occlusion statistics; the world's own speed)", &no_lidar);
    p.flag("noise", "perturb the expert's controls (Ornstein-Uhlenbeck, as for imitation-learning data)", &noise);
    p.integer("occlusion-ahead-m", "M", "occlusion statistics: objects up to M metres ahead along the route (default 30)",
              &occlusion_ahead_m, 1, 200);
    p.integer("occlusion-lateral-m", "M", "occlusion statistics: objects up to M metres beside the route (default 8)",
              &occlusion_lateral_m, 1, 100);
  }

  [[nodiscard]] RunOptions run_options() const {
    RunOptions o;
    o.rules = rules == "leaderboard" ? sim::RulesPreset::kLeaderboard : sim::RulesPreset::kV2xverse;
    o.driver = driver == "expert-can" ? sim::EgoDriver::kExpertThroughCan : sim::EgoDriver::kExpert;
    o.world.sensing.enabled = !no_lidar;
    o.world.sensing.every_n_frames = static_cast<int>(sense_every);
    o.expert.noise.enabled = noise;
    o.occlusion.ahead_m = static_cast<double>(occlusion_ahead_m);
    o.occlusion.lateral_m = static_cast<double>(occlusion_lateral_m);
    return o;
  }
};

void print_speed(std::FILE* out, double sim_s, double wall_s, std::uint64_t sweeps) {
  std::fprintf(out, "simulated %.1f s in %.2f s wall: %.0fx real time (%llu LiDAR sweeps)\n", sim_s, wall_s,
               wall_s > 0.0 ? sim_s / wall_s : 0.0, static_cast<unsigned long long>(sweeps));
}

void print_route_row(std::FILE* out, const RouteOutcome& r) {
  const auto& res = r.result;
  std::fprintf(out, "%-9s %-22s %6.1f %6.3f %6.1f  %-16s %3u %3u %3u %6.1f %5.2f\n", r.spec.name.c_str(),
               std::string(sim::to_string(r.spec.kind)).c_str(), res.route_completion, res.infraction_penalty,
               res.driving_score, std::string(sim::to_string(res.end)).c_str(), res.infractions.collisions_pedestrian,
               res.infractions.collisions_vehicle, res.infractions.collisions_layout, res.route_length_m,
               r.occlusion.occluded_share());
}

void print_occlusion_row(std::FILE* out, std::string_view who, const sim::OcclusionTally& t, std::uint64_t all) {
  std::fprintf(out, "  %-20s %6.1f %% of samples  ego blind %5.1f %%  covered %5.1f %%\n", std::string(who).c_str(),
               all ? 100.0 * static_cast<double>(t.samples) / static_cast<double>(all) : 0.0,
               t.samples ? 100.0 * static_cast<double>(t.ego_blind) / static_cast<double>(t.samples) : 0.0,
               100.0 * t.share());
}

// The share and what makes it: by role, by class and by distance ahead.
void print_occlusion(std::FILE* out, const sim::OcclusionStats& o, const sim::OcclusionRule& rule) {
  std::fprintf(out, "occluded share: %.3f (%llu of %llu actor samples near the route ahead; ego blind %llu)\n",
               o.occluded_share(), static_cast<unsigned long long>(o.all.covered),
               static_cast<unsigned long long>(o.all.samples), static_cast<unsigned long long>(o.all.ego_blind));
  for (std::size_t r = 0; r < sim::kOcclusionRoleCount; ++r) {
    const auto role = static_cast<sim::OcclusionRole>(r);
    const std::string who = role == sim::OcclusionRole::kSupporter ? "supporters (left out)" : std::string(sim::to_string(role));
    print_occlusion_row(out, who, o.by_role[r], o.all.samples);
  }
  for (std::size_t c = 0; c < sim::kActorClassCount; ++c)
    print_occlusion_row(out, sim::to_string(static_cast<sim::ActorClass>(c)), o.by_class[c], o.all.samples);
  for (std::size_t b = 0; b < sim::kOcclusionDistanceBands; ++b) {
    const double width = rule.band_width_m();
    char band[48];
    std::snprintf(band, sizeof band, "%.0f-%.0f m ahead", width * static_cast<double>(b), width * static_cast<double>(b + 1));
    print_occlusion_row(out, band, o.by_distance[b], o.all.samples);
  }
}

// Said whenever it happened: the world removed background road users to undo a gridlock.
void print_gridlocks(std::FILE* out, std::span<const RouteOutcome> routes) {
  std::uint64_t cleared = 0;
  for (const RouteOutcome& r : routes) cleared += r.gridlocks_cleared;
  if (cleared == 0) return;
  std::fprintf(out, "gridlocks cleared: %llu (a ring of background road users holding each other up; the newest left the world)\n",
               static_cast<unsigned long long>(cleared));
}

void print_table_head(std::FILE* out) {
  std::fprintf(out, "%-9s %-22s %6s %6s %6s  %-16s %3s %3s %3s %6s %5s\n", "route", "scenario", "RC", "IP", "DS", "end",
               "ped", "veh", "lay", "length", "occl");
}

// "route_07" -> 7: a route of the suite.
std::optional<int> suite_route_index(const std::string& name) {
  if (name.size() < 7 || name.compare(0, 6, "route_") != 0) return std::nullopt;
  int n = 0;
  for (std::size_t i = 6; i < name.size(); ++i) {
    if (name[i] < '0' || name[i] > '9' || n > 100000) return std::nullopt;
    n = 10 * n + (name[i] - '0');
  }
  return n;
}

}  // namespace

int sil_list(int argc, const char* const* argv) {
  std::uint64_t seed = 1, routes = sim::kDefaultSuiteRoutes, town_seed = sim::kSilTownSeed;
  ArgParser parser("s2d sil list", "Lists the scenarios and the routes of the suite for a seed, one line each.");
  parser.integer("seed", "N", "seed of the suite (default 1)", &seed, 0, UINT64_MAX);
  parser.integer("routes", "N", "routes in the suite (default 31)", &routes, 1, 1000);
  parser.integer("town-seed", "N", "seed of the map (default 1)", &town_seed, 0, UINT64_MAX);
  if (auto code = parser.parse(argc, argv)) return *code;
  const auto town = make_town(town_seed);
  if (!town) return 1;
  std::printf("scenarios:\n");
  for (const sim::ScenarioInfo& s : sim::scenario_catalogue())
    std::printf("  %-22s %s (%d sites)\n", std::string(s.name).c_str(), std::string(s.description).c_str(),
                sim::site_count(*town, s.kind));
  std::printf("\nroutes (suite seed %llu):\n", static_cast<unsigned long long>(seed));
  sim::WorldConfig quiet;
  quiet.sensing.enabled = false;
  for (const sim::RouteSpec& spec : sim::route_suite(*town, seed, static_cast<int>(routes))) {
    auto sc = sim::build_scenario(town, spec, quiet);
    if (!sc) {
      std::printf("  %-9s %-22s (cannot be built: %s)\n", spec.name.c_str(), std::string(sim::to_string(spec.kind)).c_str(),
                  sc.error().message.c_str());
      continue;
    }
    std::printf("  %-9s %5.0f m  %s\n", spec.name.c_str(), sc->route.length, sc->description.c_str());
  }
  return 0;
}

int sil_run(int argc, const char* const* argv) {
  Common common;
  std::string scenario, render_dir;
  std::uint64_t render_every = 5;
  ArgParser parser("s2d sil run",
                   "Runs one scenario with the expert and prints its driving metrics and occlusion statistics.");
  parser.text("scenario", "NAME", "the scenario, or a route of the suite for --seed, e.g. route_07 (see s2d sil list)",
              &scenario);
  common.add_to(parser, 1);
  parser.text("json", "PATH", "write the result as JSON ('-' for stdout)", &common.json_path);
  parser.text("render", "DIR", "write BEV pictures of the frames as PNG into DIR", &render_dir);
  parser.integer("render-every", "N", "a picture every N-th 0.1 s frame (default 5)", &render_every, 1, 100000);
  if (auto code = parser.parse(argc, argv)) return *code;
  if (scenario.empty()) return usage_error("s2d sil run", "--scenario NAME is required (see s2d sil list)");
  const auto kind = sim::scenario_by_name(scenario);
  const std::optional<int> route_index = suite_route_index(scenario);
  if (!kind && !route_index) return usage_error("s2d sil run", "unknown scenario '" + scenario + "' (see s2d sil list)");
  JsonSink sink;
  std::string problem;
  if (!sink.open(common.json_path, problem)) return usage_error("s2d sil run", problem);
  if (!render_dir.empty() && !ensure_directory(render_dir, problem)) return usage_error("s2d sil run", problem);

  const auto town = make_town(common.town_seed);
  if (!town) return 1;
  RunOptions options = common.run_options();
  const sim::RouteSpec spec = kind ? sim::scenario_route(*town, *kind, common.seed)
                                   : sim::route_suite(*town, common.seed, *route_index + 1).back();
  int pictures = 0;
  std::string render_problem;
  sim::FrameObserver observer;
  if (!render_dir.empty()) {
    observer = [&](const sim::FrameView& view) {
      const std::uint64_t frame = view.scenario.world.frame();
      if (frame % render_every != 0 || !render_problem.empty()) return;
      char name[64];
      std::snprintf(name, sizeof name, "/frame_%05llu.png", static_cast<unsigned long long>(frame));
      sim::FrameRenderOptions picture;
      picture.occlusion = options.occlusion;
      auto ok = sim::render_frame_png(view, render_dir + name, picture);
      if (!ok) render_problem = ok.error().message;
      ++pictures;
    };
  }
  auto outcome = sim::run_route(town, spec, options, observer);
  if (!outcome) {
    std::fprintf(stderr, "s2d sil run: %s\n", outcome.error().message.c_str());
    return 1;
  }
  std::FILE* table = common.json_path == "-" ? stderr : stdout;
  std::fprintf(table, "%s\n", outcome->description.c_str());
  print_table_head(table);
  print_route_row(table, *outcome);
  if (options.world.sensing.enabled) print_occlusion(table, outcome->occlusion, options.occlusion);
  print_gridlocks(table, {&*outcome, 1});
  print_speed(stderr, outcome->sim_s, outcome->wall_s, outcome->sweeps);
  if (!render_dir.empty()) std::fprintf(stderr, "%d pictures in %s\n", pictures, render_dir.c_str());
  if (!render_problem.empty()) {
    std::fprintf(stderr, "s2d sil run: %s\n", render_problem.c_str());
    return 1;
  }
  if (!sink.write(sim::run_json(*outcome, options))) {
    std::fprintf(stderr, "s2d sil run: cannot write %s\n", common.json_path.c_str());
    return 1;
  }
  return 0;
}

int sil_suite(int argc, const char* const* argv) {
  Common common;
  std::uint64_t routes = sim::kDefaultSuiteRoutes;
  ArgParser parser("s2d sil suite",
                   "Runs the route suite with the expert: per-route results, the suite's driving score, route\n"
                   "completion and infraction penalty, and the occluded share (LiDAR every --sense-every frames).");
  common.add_to(parser, 5);
  parser.integer("routes", "N", "routes to run (default 31)", &routes, 1, 1000);
  parser.text("json", "PATH", "write the results as JSON ('-' for stdout), required", &common.json_path);
  if (auto code = parser.parse(argc, argv)) return *code;
  if (common.json_path.empty()) return usage_error("s2d sil suite", "--json PATH|- is required");
  JsonSink sink;
  std::string problem;
  if (!sink.open(common.json_path, problem)) return usage_error("s2d sil suite", problem);

  const auto town = make_town(common.town_seed);
  if (!town) return 1;
  const RunOptions options = common.run_options();
  const std::vector<sim::RouteSpec> specs = sim::route_suite(*town, common.seed, static_cast<int>(routes));
  std::vector<RouteOutcome> outcomes;
  double sim_s = 0.0, wall_s = 0.0;
  std::uint64_t sweeps = 0;
  progress(0, static_cast<int>(specs.size()), "");
  for (const sim::RouteSpec& spec : specs) {
    auto outcome = sim::run_route(town, spec, options);
    if (!outcome) {
      std::fprintf(stderr, "\ns2d sil suite: %s\n", outcome.error().message.c_str());
      return 1;
    }
    sim_s += outcome->sim_s;
    wall_s += outcome->wall_s;
    sweeps += outcome->sweeps;
    char what[128];
    std::snprintf(what, sizeof what, "%s %s DS %.1f", spec.name.c_str(), std::string(sim::to_string(spec.kind)).c_str(),
                  outcome->result.driving_score);
    outcomes.push_back(std::move(*outcome));
    progress(static_cast<int>(outcomes.size()), static_cast<int>(specs.size()), what);
  }
  const sim::SuiteOutcome suite = sim::summarise(common.seed, std::move(outcomes));
  std::FILE* table = common.json_path == "-" ? stderr : stdout;
  print_table_head(table);
  for (const RouteOutcome& r : suite.routes) print_route_row(table, r);
  const auto& s = suite.suite;
  std::fprintf(table, "suite (%zu routes, %s rules): RC %.2f  IP %.3f  DS %.2f  collisions/km %.3f  mean speed %.2f m/s\n",
               s.routes, std::string(sim::to_string(options.rules)).c_str(), s.route_completion, s.infraction_penalty,
               s.driving_score, s.collisions_per_km, s.mean_speed_m_s);
  print_occlusion(table, suite.occlusion, options.occlusion);
  print_gridlocks(table, suite.routes);
  std::fprintf(table, "%s\n", std::string(sim::kTrafficControlNote).c_str());
  print_speed(stderr, sim_s, wall_s, sweeps);
  if (!sink.write(sim::suite_outcome_json(suite, options))) {
    std::fprintf(stderr, "s2d sil suite: cannot write %s\n", common.json_path.c_str());
    return 1;
  }
  return 0;
}

int sil_dataset(int argc, const char* const* argv) {
  Common common;
  std::string out_dir, scenario;
  std::uint64_t frames = 0;
  ArgParser parser("s2d sil dataset",
                   "Writes training frames (docs/sil_dataset.md): every agent's points and poses, the ground-truth\n"
                   "boxes, per-agent visibility and the expert's plan, from the route suite of --seed (or one\n"
                   "scenario with seeds counting up), a frame every --sense-every 0.1 s frames.");
  common.add_to(parser, 1);
  parser.text("out", "DIR", "the dataset directory (created; one that holds a dataset is refused), required", &out_dir);
  parser.integer("frames", "N", "frames to write, required", &frames, 1, 10000000);
  parser.text("scenario", "NAME", "draw every route from this scenario instead of the suite", &scenario);
  if (auto code = parser.parse(argc, argv)) return *code;
  if (out_dir.empty()) return usage_error("s2d sil dataset", "--out DIR is required");
  if (frames == 0) return usage_error("s2d sil dataset", "--frames N is required");
  if (common.no_lidar) return usage_error("s2d sil dataset", "--no-lidar leaves nothing to write");
  std::optional<sim::ScenarioKind> kind;
  if (!scenario.empty()) {
    kind = sim::scenario_by_name(scenario);
    if (!kind) return usage_error("s2d sil dataset", "unknown scenario '" + scenario + "' (see s2d sil list)");
  }
  const auto town = make_town(common.town_seed);
  if (!town) return 1;
  RunOptions options = common.run_options();
  const double interval_s = 0.1 * static_cast<double>(common.sense_every);
  const std::string source = kind ? scenario + " from seed " + std::to_string(common.seed)
                                  : "route suite of seed " + std::to_string(common.seed);
  auto writer = sim::DatasetWriter::create(out_dir, {common.seed, source, sim::lidar_spec_json(options.world.lidar), interval_s});
  if (!writer) return usage_error("s2d sil dataset", writer.error().message);
  sim::DatasetRecorder recorder(*writer);
  const std::vector<sim::RouteSpec> suite = sim::route_suite(*town, common.seed);

  std::uint64_t written = 0;
  std::string problem;
  const auto start = std::chrono::steady_clock::now();
  progress(0, static_cast<int>(frames), "");
  for (std::size_t k = 0; written < frames && problem.empty(); ++k) {
    const sim::RouteSpec spec = sim::route_in_sequence(*town, kind, common.seed, suite, k);
    // Stop the last route once it has given what is still missing.
    options.max_sim_s = static_cast<double>(frames - written + 1) * interval_s;
    const auto observer = [&](const sim::FrameView& view) {
      if (written >= frames || !problem.empty() || !view.frame) return;
      if (auto ok = recorder.record(view, written); !ok) {
        problem = ok.error().message;
        return;
      }
      ++written;
      if (written % 10 == 0 || written == frames) progress(static_cast<int>(written), static_cast<int>(frames), spec.name);
    };
    const std::uint64_t before = written;
    auto outcome = sim::run_route(town, spec, options, observer);
    if (!outcome) problem = outcome.error().message;
    else if (written == before && problem.empty()) problem = spec.name + " gave no frame with the ego's sweep";
  }
  if (!problem.empty()) {
    std::fprintf(stderr, "\ns2d sil dataset: %s\n", problem.c_str());
    return 1;
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double fps = wall_s > 0.0 ? static_cast<double>(written) / wall_s : 0.0;
  if (auto ok = writer->finish(fps); !ok) {
    std::fprintf(stderr, "s2d sil dataset: %s\n", ok.error().message.c_str());
    return 1;
  }
  std::fprintf(stderr, "%llu frames in %s: %.1f frames/s generated\n", static_cast<unsigned long long>(written),
               out_dir.c_str(), fps);
  return 0;
}

}  // namespace s2d::tools
