#pragma once
// The cycle executor: named stages in a fixed order, each timed on the monotonic clock and
// checked against its budget by the deadline monitor.
//
// Degradation instead of stalling: before an optional stage runs, the executor checks that
// the time used so far, the stage's budget and the budgets of all required stages still to
// come fit in the period; if not, the stage is skipped (and told so). Required stages
// always run, so the stages at the end of the cycle (act: a command on the bus) get their
// time even in a cycle whose perception ran long.
//
// Two clocks: the timing clock measures run times (steady in a real process, so a SIL run
// still measures real compute), and the cycle context carries schedule-clock time.

#include <array>
#include <cstdint>
#include <span>
#include <string_view>

#include "s2d/platform/clock.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/latency_histogram.hpp"
#include "s2d/runtime/stage.hpp"

namespace s2d::runtime {

enum class StageKind : std::uint8_t { kRequired, kOptional };

struct StageStats {
  LatencyHistogram run_time;
  std::uint64_t runs = 0;
  std::uint64_t overruns = 0;
  std::uint64_t skips = 0;
  std::uint64_t failures = 0;
  platform::Duration worst_overrun{};  // largest (run time - budget)
  std::uint64_t last_overrun_cycle = 0;
  platform::Status last_failure;
};

struct StageEntry {
  Stage* stage = nullptr;
  platform::Duration budget{};
  StageKind kind = StageKind::kRequired;
  platform::Duration reserve_after{};  // sum of the budgets of required stages after this one
  StageStats stats;
};

struct CycleOutcome {
  platform::Duration compute{};  // sum of stage run times plus executor overhead
  std::uint32_t overruns = 0;
  std::uint32_t skips = 0;
  std::uint32_t failures = 0;
  bool deadline_missed = false;  // lateness + compute exceeded the period
};

struct CycleStats {
  LatencyHistogram compute;
  std::uint64_t cycles = 0;
  std::uint64_t deadline_misses = 0;
};

class CycleExecutor {
 public:
  static constexpr std::size_t kMaxStages = 16;

  CycleExecutor(const platform::Clock& timing_clock, platform::Duration period) noexcept;

  // Init only. Fails on a full table, a duplicate name or a budget that is not positive.
  [[nodiscard]] platform::Status add_stage(Stage& stage, platform::Duration budget, StageKind kind) noexcept;

  CycleOutcome run_cycle(const CycleContext& context) noexcept;

  // Clears the statistics (after warm-up) without touching the stage table.
  void reset_stats() noexcept;

  [[nodiscard]] std::span<const StageEntry> stages() const noexcept { return {entries_.data(), count_}; }
  [[nodiscard]] const CycleStats& cycle_stats() const noexcept { return cycle_stats_; }
  [[nodiscard]] platform::Duration period() const noexcept { return period_; }

 private:
  bool fits(const StageEntry& entry, platform::Duration used) const noexcept;
  void run_stage(StageEntry& entry, const CycleContext& context, CycleOutcome& outcome) noexcept;

  const platform::Clock& timing_clock_;
  platform::Duration period_;
  std::array<StageEntry, kMaxStages> entries_{};
  std::size_t count_ = 0;
  CycleStats cycle_stats_;
};

}  // namespace s2d::runtime
