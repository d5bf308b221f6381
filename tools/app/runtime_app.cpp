#include "runtime_app.hpp"

#include <string>

#include "s2d/platform/alloc_counter.hpp"

namespace s2d::tools {

using platform::Expected;
using platform::InitError;
using platform::unexpected;

RuntimeApp::RuntimeApp(const runtime::RuntimeConfig& config, ClockKind clock, platform::Logger& logger,
                       platform::Arena arena)
    : config_(config), clock_kind_(clock), logger_(logger), arena_(std::move(arena)) {
  if (clock == ClockKind::kSim) {
    schedule_clock_ = std::make_unique<platform::SimClock>();
  } else {
    schedule_clock_ = std::make_unique<platform::SteadyClock>();
  }
}

Expected<std::unique_ptr<RuntimeApp>, InitError> RuntimeApp::create(const runtime::RuntimeConfig& config,
                                                                     ClockKind clock, platform::Logger& logger) {
  auto arena = platform::Arena::create(config.arena_bytes);
  if (!arena) return unexpected(arena.error());
  std::unique_ptr<RuntimeApp> app(new RuntimeApp(config, clock, logger, std::move(arena).value()));
  // mlockall(MCL_CURRENT | MCL_FUTURE) locks the arena mapped above and all that is built below.
  app->realtime_ = platform::apply_realtime(config.realtime, logger);

  auto scans = drivers::RecordedScans::load(config.replay, config.lidar.max_points, app->arena_);
  if (!scans) return unexpected(scans.error());
  app->scans_ = std::move(scans).value();
  auto buffer = runtime::SweepBuffer::create(app->arena_, config.lidar.max_points);
  if (!buffer) return unexpected(buffer.error());
  app->sensed_.sweep = *buffer;

  if (auto built = app->build_stages(); !built) return unexpected(built.error());
  app->arena_.seal();
  logger.log(platform::LogLevel::kInfo, "init", "%zu scans (%zu points) loaded; arena %zu of %zu bytes used",
             app->scans_->scan_count(), app->scans_->total_points(), app->arena_.used(), app->arena_.capacity());
  return app;
}

Expected<void, InitError> RuntimeApp::build_stages() {
  executor_ = std::make_unique<runtime::CycleExecutor>(timing_clock_, config_.cycle.period);
  sense_ = std::make_unique<runtime::SenseStage>(*scans_, sensed_, config_.lidar, logger_);
  runtime::Stage* const stages[] = {sense_.get()};

  std::string names;
  for (runtime::Stage* stage : stages) names += (names.empty() ? "" : ", ") + std::string(stage->name());
  const std::string where = config_.source.string() + ": stages.";
  for (runtime::Stage* stage : stages) {
    const auto budget = config_.stages.find(stage->name());
    if (budget == config_.stages.end()) {
      return unexpected(InitError{where + std::string(stage->name()) + ": missing (every stage needs a budget_ms)"});
    }
    const auto kind = budget->second.optional ? runtime::StageKind::kOptional : runtime::StageKind::kRequired;
    if (const platform::Status added = executor_->add_stage(*stage, budget->second.budget, kind); !added.is_ok()) {
      return unexpected(InitError{where + std::string(stage->name()) + ": " + added.what()});
    }
  }
  for (const auto& [name, budget] : config_.stages) {
    bool known = false;
    for (runtime::Stage* stage : stages) known = known || stage->name() == name;
    if (!known) return unexpected(InitError{where + name + ": no such stage in this runtime (stages: " + names + ")"});
  }
  return {};
}

runtime::LoopResult RuntimeApp::run(std::uint64_t measured_cycles, const std::atomic<bool>& stop,
                                    platform::Mailbox<runtime::LoopProgress>* progress) {
  if (const platform::Status attached = logger_.attach_current_thread(); !attached.is_ok()) {
    logger_.log(platform::LogLevel::kWarn, "init", "cycle thread logs directly: %s", attached.what());
  }
  timer_ = std::make_unique<platform::PeriodicTimer>(*schedule_clock_, config_.cycle.period, schedule_clock_->now(),
                                                     config_.cycle.late_threshold);
  runtime::CycleLoop loop(*schedule_clock_, *timer_, *executor_);
  runtime::LoopOptions options;
  options.warmup_cycles = config_.cycle.warmup_cycles;
  options.measured_cycles = measured_cycles;
  const runtime::LoopResult result = loop.run(options, stop, progress);
  logger_.detach_current_thread();
  return result;
}

runtime::RunSummary RuntimeApp::summary(const runtime::LoopResult& result) const {
  runtime::RunSummary s;
  s.clock = clock_kind_ == ClockKind::kSim ? "sim" : "steady";
  s.period_ms = platform::to_ms(config_.cycle.period);
  s.warmup_cycles = result.warmup_cycles;
  s.measured_cycles = result.measured_cycles;
  if (platform::counting_active()) {
    s.allocations_after_warmup = result.allocations_after_warmup;
    s.allocation_counting = platform::counting_malloc() ? "malloc" : "operator new";
  } else {
    s.allocation_counting = "none";
  }
  if (timer_) s.timer = timer_->stats();
  s.arena_capacity = arena_.capacity();
  s.arena_used = arena_.used();
  s.arena_failed = arena_.failed_allocations();
  s.log_records = logger_.records_logged();
  s.log_dropped = logger_.records_dropped();
  s.realtime = realtime_;
  return s;
}

}  // namespace s2d::tools
