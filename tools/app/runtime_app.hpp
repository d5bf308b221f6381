#pragma once
// The composition root of a runtime process: reads the configuration, takes the arena,
// builds the drivers behind the runtime's ports and the stages of the cycle, checks the
// budget table against the stages, seals the arena, and runs the cycle loop. Shared by
// s2d-runtime (the ECU process) and the s2d tool; it links runtime and drivers only.

#include <atomic>
#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include "s2d/drivers/lidar/recorded_scans.hpp"
#include "s2d/platform/arena.hpp"
#include "s2d/platform/clock.hpp"
#include "s2d/platform/log.hpp"
#include "s2d/platform/periodic_timer.hpp"
#include "s2d/platform/realtime.hpp"
#include "s2d/runtime/config.hpp"
#include "s2d/runtime/cycle_loop.hpp"
#include "s2d/runtime/executor.hpp"
#include "s2d/runtime/stages/sense_stage.hpp"
#include "s2d/runtime/stats_report.hpp"

namespace s2d::tools {

enum class ClockKind { kSteady, kSim };

class RuntimeApp {
 public:
  [[nodiscard]] static platform::Expected<std::unique_ptr<RuntimeApp>, platform::InitError> create(
      const runtime::RuntimeConfig& config, ClockKind clock, platform::Logger& logger);

  // Runs on the calling thread, which becomes the cycle thread.
  runtime::LoopResult run(std::uint64_t measured_cycles, const std::atomic<bool>& stop,
                          platform::Mailbox<runtime::LoopProgress>* progress);

  [[nodiscard]] runtime::RunSummary summary(const runtime::LoopResult& result) const;
  [[nodiscard]] const runtime::CycleExecutor& executor() const noexcept { return *executor_; }
  [[nodiscard]] const drivers::RecordedScans& scans() const noexcept { return *scans_; }

 private:
  RuntimeApp(const runtime::RuntimeConfig& config, ClockKind clock, platform::Logger& logger,
             platform::Arena arena);
  [[nodiscard]] platform::Expected<void, platform::InitError> build_stages();

  runtime::RuntimeConfig config_;
  ClockKind clock_kind_;
  platform::Logger& logger_;
  platform::Arena arena_;
  platform::SteadyClock timing_clock_;
  std::unique_ptr<platform::Clock> schedule_clock_;
  platform::RealtimeReport realtime_;
  std::unique_ptr<drivers::RecordedScans> scans_;
  runtime::SensedSweep sensed_;
  std::unique_ptr<runtime::SenseStage> sense_;
  std::unique_ptr<runtime::CycleExecutor> executor_;
  std::unique_ptr<platform::PeriodicTimer> timer_;
};

}  // namespace s2d::tools
