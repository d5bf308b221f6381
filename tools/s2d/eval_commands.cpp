#include "s2d/eval_commands.hpp"

#include <cmath>
#include <cstdio>
#include <string>

#include "cli/arg_parser.hpp"
#include "s2d/command_support.hpp"
#include "s2d/sim_harness/perception_eval.hpp"

namespace s2d::tools {
namespace {

constexpr const char* kProgram = "s2d eval perception";

// "0.2,0.2" -> sigma_p 0.2 m, sigma_r 0.2 deg.
bool parse_pose_noise(const std::string& text, sim::LocalisationNoise& out) {
  const auto comma = text.find(',');
  if (comma == std::string::npos) return false;
  double p = 0.0, r = 0.0;
  if (!parse_number(text.substr(0, comma), p) || !parse_number(text.substr(comma + 1), r)) return false;
  if (p < 0.0 || p > 10.0 || r < 0.0 || r > 30.0) return false;
  out = {p, r};
  return true;
}

void print_ap_row(std::FILE* out, const char* name, const std::array<double, 3>& ap, double composite, bool present,
                  std::uint64_t gt) {
  if (!present) {
    std::fprintf(out, "  %-12s %7s %7s %7s %9s   (no ground truth)\n", name, "-", "-", "-", "-");
    return;
  }
  std::fprintf(out, "  %-12s %7.3f %7.3f %7.3f %9.3f   %llu boxes\n", name, ap[0], ap[1], ap[2], composite,
               static_cast<unsigned long long>(gt));
}

void print_table(std::FILE* out, const sim::PerceptionEvalResult& r, const sim::PerceptionEvalConfig& config) {
  std::fprintf(out, "policy %s: %llu frames (%s)\n", std::string(sim::to_string(config.policy)).c_str(),
               static_cast<unsigned long long>(r.frames), r.routes.c_str());
  std::fprintf(out, "  %-12s %7s %7s %7s %9s\n", "AP", "@0.3", "@0.5", "@0.7", "composite");
  for (std::size_t c = 0; c < sim::kDetectionClassCount; ++c) {
    const sim::ClassAp& a = r.all.classes[c];
    print_ap_row(out, std::string(sim::detection_class_name(static_cast<std::int32_t>(c))).c_str(), a.ap, a.composite,
                 a.present, r.all.counts[c].ground_truths);
  }
  std::uint64_t boxes = 0;
  for (const sim::ClassCounts& c : r.all.counts) boxes += c.ground_truths;
  print_ap_row(out, "class merge", r.all.merged.ap, r.all.merged.composite, r.all.merged.present, boxes);
  const sim::ClassAp& ego_vehicle = r.ego_visible.classes[0];
  if (ego_vehicle.present) {
    std::fprintf(out, "  vehicles the ego sees with >= 20 points: AP@0.5 %.3f (%llu boxes)\n", ego_vehicle.ap[1],
                 static_cast<unsigned long long>(r.ego_visible.counts[0].ground_truths));
  }
  const double bytes = r.bytes_per_frame();
  std::fprintf(
      out, "  sent: %.0f bytes/frame (log2 %.2f), %.2f %% of cells, %llu messages (%llu late), %.1f ms mean latency\n",
      bytes, bytes > 0.0 ? std::log2(bytes) : 0.0, 100.0 * r.cells_share(), static_cast<unsigned long long>(r.messages),
      static_cast<unsigned long long>(r.late_messages),
      r.messages + r.late_messages ? r.latency_ms_sum / static_cast<double>(r.messages + r.late_messages) : 0.0);
  std::fprintf(out, "  %.1f s wall, %.2f frames/s\n", r.wall_s,
               r.wall_s > 0.0 ? static_cast<double>(r.frames) / r.wall_s : 0.0);
}

}  // namespace

int eval_perception(int argc, const char* const* argv) {
  sim::PerceptionEvalConfig config;
  config.weights_path = S2D_DEFAULT_PERCEPTION_WEIGHTS;
  std::string policy = "none", scenario, json_path, latency, bandwidth, pose_noise, threshold;
  std::uint64_t every = static_cast<std::uint64_t>(config.every), town_seed = sim::kSilTownSeed;
  ArgParser parser(kProgram,
                   "Scores cooperative perception on the SIL routes: AP at IoU 0.3/0.5/0.7 per class on BEV boxes,\n"
                   "composite AP, class merge and the bytes each policy sends (docs/architecture.md, \"Perception\n"
                   "evaluation\").");
  parser.choice("policy", {"none", "max", "where2comm", "full"},
                "none (ego only), max (every cell, max fusion), where2comm (selected cells, attention), full\n"
                "(every cell, attention: the ideal-communication upper bound); default none",
                &policy);
  parser.integer("frames", "N", "frames to evaluate (default 100)", &config.frames, 1, 1000000);
  parser.integer("seed", "S", "seed of the routes (default 3; training uses 1 and 2)", &config.seed, 0, UINT64_MAX);
  parser.integer("town-seed", "N", "seed of the map (default 1)", &town_seed, 0, UINT64_MAX);
  parser.text("scenario", "NAME", "routes of this scenario only, seeds counting up (see s2d sil list)", &scenario);
  parser.integer("every", "N", "evaluate every N-th 0.1 s frame (default 5)", &every, 1, 1000);
  parser.text("latency-ms", "L", "fixed latency of every message instead of the DSRC channel model", &latency);
  parser.text("bandwidth-mhz", "B", "bandwidth b of the channel model and the byte budget (default 20)", &bandwidth);
  parser.text("pose-noise", "P,R", "localisation noise: position sigma in m, yaw sigma in degrees (default 0,0)",
              &pose_noise);
  parser.text("threshold", "T", "Where2Comm's p_thre (default 0.01)", &threshold);
  parser.text("weights", "FILE", "perception weights (default: the committed runtime/models/perception_default)",
              &config.weights_path);
  parser.text("dump-detections", "FILE",
              "write detections and ground truth per frame (format in detection_metrics.hpp)", &config.dump_path);
  parser.text("json", "PATH", "write the result as JSON ('-' for stdout)", &json_path);
  if (auto code = parser.parse(argc, argv)) return *code;

  config.policy = *sim::fusion_policy_by_name(policy);
  config.every = static_cast<int>(every);
  double latency_ms = 0.0, threshold_value = config.threshold;
  const NumberOption numbers[] = {{"latency-ms", &latency, &latency_ms, 0.0, 1000.0},
                                  {"bandwidth-mhz", &bandwidth, &config.bandwidth_mhz, 0.1, 100.0},
                                  {"threshold", &threshold, &threshold_value, 0.0, 1.0}};
  if (int code = check_numbers(kProgram, numbers, std::size(numbers))) return code;
  if (!latency.empty()) config.latency_ms = latency_ms;
  config.threshold = static_cast<float>(threshold_value);
  if (!pose_noise.empty() && !parse_pose_noise(pose_noise, config.pose_noise)) {
    return usage_error(kProgram,
                       "--pose-noise: '" + pose_noise + "' is not P,R with P in [0, 10] m and R in [0, 30] deg");
  }
  if (!scenario.empty()) {
    config.scenario = sim::scenario_by_name(scenario);
    if (!config.scenario) return usage_error(kProgram, "unknown scenario '" + scenario + "' (see s2d sil list)");
  }
  JsonSink sink;
  std::string problem;
  if (!sink.open(json_path, problem)) return usage_error(kProgram, problem);
  const auto town = make_town(town_seed);
  if (!town) return 1;

  progress(0, static_cast<int>(config.frames), "");
  const auto on_progress = [](std::uint64_t done, std::uint64_t total, const std::string& route) {
    if (done % 10 == 0 || done == total) progress(static_cast<int>(done), static_cast<int>(total), route);
  };
  auto result = sim::evaluate_perception(town, config, on_progress);
  if (!result) {
    std::fprintf(stderr, "\n%s: %s\n", kProgram, result.error().message.c_str());
    return 1;
  }
  print_table(json_path == "-" ? stderr : stdout, *result, config);
  if (!sink.write(sim::perception_eval_json(*result, config))) {
    std::fprintf(stderr, "%s: cannot write %s\n", kProgram, json_path.c_str());
    return 1;
  }
  return 0;
}

}  // namespace s2d::tools
