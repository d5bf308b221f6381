// s2d-runtime: the lean ECU process. Runtime and drivers only; no simulator is linked in.
// Runs the Select2Drive cycle at its fixed period over the configured point source and
// prints (and optionally exports) the cycle statistics when it stops. With --can it drives
// a SocketCAN interface instead, from a scripted plan (app/can_drive.hpp).

#include <csignal>
#include <cstdio>
#include <fstream>
#include <thread>

#include "app/can_drive.hpp"
#include "app/runtime_app.hpp"
#include "cli/arg_parser.hpp"

namespace {

using namespace s2d;

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

struct Options {
  std::string config;
  std::vector<std::string> scans;
  std::uint64_t cycles = 50;
  std::string clock = "steady";
  std::string stats_json;
  std::string log_level;
  bool no_realtime = false;
  bool quiet = false;
  std::string can;
  std::string plan_file;
  std::uint64_t after_plan_cycles = 20;
  std::string plan_end = "stale";
};

int usage_error(const std::string& message) {
  std::fprintf(stderr, "s2d-runtime: %s\n", message.c_str());
  return tools::kExitUsage;
}

// Prints one progress line a second from a non-real-time thread, fed through a mailbox.
class ProgressPrinter {
 public:
  ProgressPrinter(platform::Mailbox<runtime::LoopProgress>& box, platform::Logger& logger) : box_(box), logger_(logger) {
    thread_ = std::thread([this] { loop(); });
  }
  ~ProgressPrinter() {
    done_.store(true);
    thread_.join();
  }

 private:
  void loop() {
    platform::SteadyClock clock;
    while (!done_.load()) {
      clock.sleep_until(clock.now() + std::chrono::seconds(1));
      if (done_.load() || !box_.refresh()) continue;
      const runtime::LoopProgress& p = box_.value();
      if (p.warming_up) {
        logger_.log(platform::LogLevel::kInfo, "progress", "warming up");
      } else {
        logger_.log(platform::LogLevel::kInfo, "progress",
                    "%llu cycles: last %.3f ms, max %.3f ms, %llu deadline misses, %llu overruns, %llu failures",
                    static_cast<unsigned long long>(p.measured_cycles), p.last_compute_ms, p.max_compute_ms,
                    static_cast<unsigned long long>(p.deadline_misses),
                    static_cast<unsigned long long>(p.stage_overruns),
                    static_cast<unsigned long long>(p.stage_failures));
      }
    }
  }

  platform::Mailbox<runtime::LoopProgress>& box_;
  platform::Logger& logger_;
  std::atomic<bool> done_{false};
  std::thread thread_;
};

platform::Expected<runtime::RuntimeConfig, platform::InitError> configuration(const Options& options) {
  auto config = runtime::load_config(options.config);
  if (!config) return config;
  if (!options.scans.empty()) config->replay.paths.assign(options.scans.begin(), options.scans.end());
  if (options.no_realtime) config->realtime = {};
  if (!options.log_level.empty()) config->log_level = *platform::parse_log_level(options.log_level.c_str());
  return config;
}

// CAN mode: the plan script is the user's input (exit 2 when bad), read before the bus opens.
int run_can(const Options& options, const runtime::RuntimeConfig& config) {
  auto script = tools::load_plan_script(options.plan_file);
  if (!script) return usage_error(script.error().message);
  tools::CanDriveOptions drive_options;
  drive_options.interface = options.can;
  drive_options.script = std::move(script).value();
  drive_options.after_plan_cycles = options.after_plan_cycles;
  drive_options.plan_end = options.plan_end == "silent" ? tools::PlanEnd::kSilent : tools::PlanEnd::kStale;

  platform::Logger logger(config.log_level);
  logger.start_drain_thread();
  auto drive = tools::CanDrive::create(config, std::move(drive_options), logger);
  if (!drive) {
    logger.stop_drain_thread();
    std::fprintf(stderr, "s2d-runtime: --can %s: %s\n", options.can.c_str(), drive.error().message.c_str());
    return drive.error().exit_code;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  const tools::DriveReport report = (*drive)->run(g_stop);
  logger.stop_drain_thread();
  (*drive)->print_report(stdout, report);
  return 0;
}

int run(const Options& options) {
  auto config = configuration(options);
  if (!config) {
    std::fprintf(stderr, "s2d-runtime: %s\n", config.error().message.c_str());
    return 1;
  }
  if (!options.can.empty()) return run_can(options, *config);

  platform::Logger logger(config->log_level);
  logger.start_drain_thread();
  const tools::ClockKind clock = options.clock == "sim" ? tools::ClockKind::kSim : tools::ClockKind::kSteady;
  auto app = tools::RuntimeApp::create(*config, clock, logger);
  if (!app) {
    logger.stop_drain_thread();
    std::fprintf(stderr, "s2d-runtime: %s\n", app.error().message.c_str());
    return 1;
  }

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  auto progress = std::make_unique<platform::Mailbox<runtime::LoopProgress>>();
  runtime::LoopResult result;
  {
    std::unique_ptr<ProgressPrinter> printer;
    if (!options.quiet) printer = std::make_unique<ProgressPrinter>(*progress, logger);
    result = (*app)->run(options.cycles, g_stop, progress.get());
  }
  logger.stop_drain_thread();

  const runtime::RunSummary summary = (*app)->summary(result);
  runtime::print_stats(stdout, (*app)->executor(), summary);
  if (!options.stats_json.empty()) {
    std::ofstream out(options.stats_json);
    out << runtime::stats_json((*app)->executor(), summary) << "\n";
    if (!out) {
      std::fprintf(stderr, "s2d-runtime: cannot write %s\n", options.stats_json.c_str());
      return 1;
    }
    std::printf("statistics written to %s\n", options.stats_json.c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  tools::ArgParser parser("s2d-runtime",
                          "The Select2Drive ECU process: runs the 100 ms cycle over the configured point source\n"
                          "and reports per-stage timing, budget overruns, drops and heap allocations.");
  parser.text("config", "FILE", "runtime configuration (YAML), required", &options.config);
  parser.text_list("scans", "PATH", "recorded KITTI .bin scan or directory; replaces replay.paths", &options.scans);
  parser.integer("cycles", "N", "cycles to measure after warm-up; 0 runs until SIGINT (default 50)", &options.cycles, 0,
                 UINT64_MAX);
  parser.choice("clock", {"steady", "sim"}, "steady: real time, sleeping to each deadline (default); sim: lockstep",
                &options.clock);
  parser.text("stats-json", "FILE", "also write the statistics as JSON", &options.stats_json);
  parser.choice("log-level", {"debug", "info", "warn", "error", "off"}, "override logging.level", &options.log_level);
  parser.flag("no-realtime", "skip SCHED_FIFO, affinity and mlockall from the configuration", &options.no_realtime);
  parser.flag("quiet", "no progress lines while running", &options.quiet);
  parser.text("can", "IFACE",
              "CAN mode: drive this SocketCAN interface (can0, vcan0) from --plan-file instead of the cycle "
              "over scans",
              &options.can);
  parser.text("plan-file", "FILE", "CAN mode: scripted drive, one decision cycle per line: speed x0 y0 .. x9 y9",
              &options.plan_file);
  parser.integer("after-plan-cycles", "N", "CAN mode: decision cycles to go on after the script ends (default 20)",
                 &options.after_plan_cycles, 0, 100000);
  parser.choice("plan-end", {"stale", "silent"},
                "CAN mode, after the script: stale: heartbeat with the aging last plan (default); silent: none",
                &options.plan_end);
  if (auto code = parser.parse(argc, argv)) return *code;
  if (options.config.empty()) return usage_error("--config FILE is required (see s2d-runtime --help)");
  if (options.can.empty() && !options.plan_file.empty()) return usage_error("--plan-file needs --can IFACE");
  if (!options.can.empty()) {
    if (options.plan_file.empty()) return usage_error("--can needs --plan-file FILE (the scripted drive)");
    if (!options.scans.empty()) return usage_error("--scans cannot be used with --can (the plan file replaces them)");
    if (options.clock != "steady") return usage_error("--can runs on the steady clock only");
  }
  return run(options);
}
