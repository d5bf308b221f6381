// s2d: the tool front end. Subcommands arrive with the issues that need them (sil, eval,
// v2x, can, ...); each parses its own options with ArgParser.

#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "app/runtime_app.hpp"
#include "bench/kernel_bench.hpp"
#include "bench/perception_bench.hpp"
#include "bench/sil_bench.hpp"
#include "cli/arg_parser.hpp"
#include "s2d/can_commands.hpp"
#include "s2d/eval_commands.hpp"
#include "s2d/sil_commands.hpp"
#include "s2d/v2x_commands.hpp"

namespace {

using namespace s2d;

int config_check(int argc, const char* const* argv) {
  std::string file;
  tools::ArgParser parser("s2d config check", "Validates a runtime configuration file and prints what it sets.");
  parser.positional("FILE", "the YAML configuration", &file);
  if (auto code = parser.parse(argc, argv)) return *code;
  auto config = runtime::load_config(file);
  if (!config) {
    std::fprintf(stderr, "%s\n", config.error().message.c_str());
    return 1;
  }
  std::printf("%s: valid\n", file.c_str());
  std::printf("  cycle: period %.1f ms, %llu warm-up cycles\n", platform::to_ms(config->cycle.period),
              static_cast<unsigned long long>(config->cycle.warmup_cycles));
  for (const auto& [name, stage] : config->stages) {
    std::printf("  stage %-10s budget %.3f ms%s\n", name.c_str(), platform::to_ms(stage.budget),
                stage.optional ? " (optional)" : "");
  }
  std::printf("  arena: %zu MiB; lidar: up to %zu points, range %.0f m\n", config->arena_bytes >> 20,
              config->lidar.max_points, static_cast<double>(config->lidar.range_m));
  std::printf("  replay: %zu path(s), loop %s\n", config->replay.paths.size(), config->replay.loop ? "on" : "off");
  return 0;
}

int bench_cycle(int argc, const char* const* argv) {
  std::string file;
  std::vector<std::string> scans;
  std::uint64_t cycles = 1000;
  std::string json_out;
  tools::ArgParser parser("s2d bench cycle",
                          "Runs the cycle in lockstep (simulated clock, no sleeping) as fast as it goes and prints\n"
                          "the per-stage and whole-cycle latency distributions (p50 / p99 / max).");
  parser.text("config", "FILE", "runtime configuration (YAML), required", &file);
  parser.text_list("scans", "PATH", "recorded KITTI .bin scan or directory; replaces replay.paths", &scans);
  parser.integer("cycles", "N", "cycles to measure after warm-up (default 1000)", &cycles, 1, 100'000'000);
  parser.text("json", "FILE", "also write the statistics as JSON", &json_out);
  if (auto code = parser.parse(argc, argv)) return *code;
  if (file.empty()) {
    std::fprintf(stderr, "s2d bench cycle: --config FILE is required (see s2d bench cycle --help)\n");
    return tools::kExitUsage;
  }
  auto config = runtime::load_config(file);
  if (!config) {
    std::fprintf(stderr, "%s\n", config.error().message.c_str());
    return 1;
  }
  if (!scans.empty()) config->replay.paths.assign(scans.begin(), scans.end());
  config->realtime = {};
  platform::Logger logger(platform::LogLevel::kWarn);
  logger.start_drain_thread();
  auto app = tools::RuntimeApp::create(*config, tools::ClockKind::kSim, logger);
  if (!app) {
    std::fprintf(stderr, "%s\n", app.error().message.c_str());
    return 1;
  }
  const std::atomic<bool> never{false};
  platform::SteadyClock wall;
  const platform::TimePoint start = wall.now();
  const runtime::LoopResult result = (*app)->run(cycles, never, nullptr);
  const double seconds = platform::to_ms(wall.now() - start) * 1e-3;
  logger.stop_drain_thread();
  const runtime::RunSummary summary = (*app)->summary(result);
  runtime::print_stats(stdout, (*app)->executor(), summary);
  std::printf("throughput: %.0f cycles/s in lockstep (%.3f s wall)\n",
              static_cast<double>(result.measured_cycles + result.warmup_cycles) / seconds, seconds);
  if (!json_out.empty()) {
    std::ofstream out(json_out);
    out << runtime::stats_json((*app)->executor(), summary) << "\n";
    if (!out) {
      std::fprintf(stderr, "cannot write %s\n", json_out.c_str());
      return 1;
    }
  }
  return 0;
}

int bench_kernels(int argc, const char* const* argv) {
  tools::bench::BenchOptions options;
  std::uint64_t threads = 1;
  tools::ArgParser parser("s2d bench kernels",
                          "Times the SIMD kernels at the issue's shapes, against the machine's measured FMA peak\n"
                          "and copy bandwidth, and with --peers against PyTorch and OpenCV in the same run.");
  parser.integer("threads", "N", "also time every case on N threads together (default 1)", &threads, 1, 64);
  parser.flag("peers", "time the same operations in PyTorch (/usr/bin/python3) and OpenCV", &options.peers);
  parser.flag("quick", "smaller shapes, for a smoke run", &options.quick);
  parser.choice("variant", {"auto", "scalar", "avx2", "avx512", "neon"}, "kernel variant (default auto)", &options.variant);
  parser.text_list("only", "NAME", "run only this case", &options.only);
  parser.text("json", "PATH", "write the records as JSON ('-' for stdout; the table then goes to stderr)",
              &options.json_path);
  if (auto code = parser.parse(argc, argv)) return *code;
  options.threads = static_cast<int>(threads);
  return tools::bench::run_kernel_bench(options);
}

int bench_sil(int argc, const char* const* argv) {
  tools::bench::SilBenchOptions options;
  std::uint64_t threads = 1;
  tools::ArgParser parser("s2d bench sil",
                          "Times the software-in-loop harness: one 64 x 1024 LiDAR sweep of a town scene with 60\n"
                          "actors and 100 static occluders (the issue's bound is 10 ms on one core).");
  parser.integer("threads", "N", "also time on N threads together (default 1)", &threads, 1, 64);
  parser.text("json", "PATH", "write the records as JSON ('-' for stdout)", &options.json_path);
  if (auto code = parser.parse(argc, argv)) return *code;
  options.threads = static_cast<int>(threads);
  return tools::bench::run_sil_bench(options);
}

int bench_perception(int argc, const char* const* argv) {
  tools::bench::PerceptionBenchOptions options;
  std::vector<std::string> profiles;
  bool no_peer = false;
  tools::ArgParser parser("s2d bench perception",
                          "Times the perception graph on one thread: encoder + decoder of one frame and the fusion of\n"
                          "4 supporters, per profile (default and paper), with random (untrained) weights, and the\n"
                          "PyTorch mirror on the same sweep and weights in the same run.");
  parser.text_list("profile", "NAME", "profile to time (default and paper when none is given)", &profiles);
  parser.flag("no-peer", "do not time the PyTorch mirror", &no_peer);
  parser.choice("variant", {"auto", "scalar", "avx2", "avx512", "neon"}, "kernel variant (default auto)", &options.variant);
  parser.text("json", "PATH", "write the records as JSON ('-' for stdout; the table then goes to stderr)",
              &options.json_path);
  if (auto code = parser.parse(argc, argv)) return *code;
  if (!profiles.empty()) options.profiles = profiles;
  options.peer = !no_peer;
  return tools::bench::run_perception_bench(options);
}

struct Command {
  const char* group;
  const char* name;
  const char* summary;
  int (*run)(int argc, const char* const* argv);
};

constexpr Command kCommands[] = {
    {"config", "check", "validate a runtime configuration file", config_check},
    {"bench", "cycle", "lockstep timing of the whole cycle over recorded scans", bench_cycle},
    {"bench", "kernels", "SIMD kernels against the machine's limits and the peers", bench_kernels},
    {"bench", "perception", "perception graph (encode, decode, fusion) against the PyTorch mirror", bench_perception},
    {"bench", "sil", "speed of the SIL harness (LiDAR sweep, world step)", bench_sil},
    {"eval", "perception", "AP of cooperative perception per communication policy on the SIL routes",
     tools::eval_perception},
    {"eval", "kitti", "the perception model on recorded KITTI scans, with BEV pictures", tools::eval_kitti},
    {"sil", "list", "scenarios and the route suite of the SIL harness", tools::sil_list},
    {"sil", "run", "run one SIL scenario with the expert (metrics, occlusion, BEV pictures)", tools::sil_run},
    {"sil", "suite", "run the SIL route suite with the expert (driving score, occluded share)", tools::sil_suite},
    {"sil", "dataset", "write training frames (points, poses, boxes, visibility, expert plan)", tools::sil_dataset},
    {"can", "encode", "encode steer/throttle/brake into frames, printed as candump -L", tools::can_encode},
    {"can", "decode", "decode a candump log with the project's DBC", tools::can_decode},
    {"can", "dbc", "print the path of the project's DBC", tools::can_dbc},
    {"v2x", "latency", "the paper's latency terms for one message (DSRC / C-V2X)", tools::v2x_latency},
    {"v2x", "loopback", "two processes over DDS on loopback: latency, loss, throughput", tools::v2x_loopback},
    {"v2x", "echo", "(started by loopback) publishes back every V2X message it takes", tools::v2x_echo},
};

void print_help() {
  std::printf(
      "usage: s2d COMMAND SUBCOMMAND [options]\n\n"
      "The Select2Drive tool front end.\n\ncommands:\n");
  for (const Command& c : kCommands) std::printf("  %-8s %-8s %s\n", c.group, c.name, c.summary);
  std::printf(
      "\noptions:\n  --help     show this help (or a subcommand's, after it)\n  --version  show the version\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "s2d: missing command (see s2d --help)\n");
    return tools::kExitUsage;
  }
  const std::string group = argv[1];
  if (group == "--help" || group == "-h" || group == "help") {
    print_help();
    return 0;
  }
  if (group == "--version") {
    std::printf("%s\n", tools::version_line("s2d").c_str());
    return 0;
  }
  bool group_known = false;
  for (const Command& c : kCommands) {
    if (group != c.group) continue;
    group_known = true;
    if (argc >= 3 && std::strcmp(argv[2], c.name) == 0) return c.run(argc - 2, argv + 2);
  }
  if (!group_known) {
    std::fprintf(stderr, "s2d: unknown command '%s' (see s2d --help)\n", group.c_str());
  } else if (argc < 3) {
    std::fprintf(stderr, "s2d %s: missing subcommand (see s2d --help)\n", group.c_str());
  } else {
    std::fprintf(stderr, "s2d %s: unknown subcommand '%s' (see s2d --help)\n", group.c_str(), argv[2]);
  }
  return tools::kExitUsage;
}
