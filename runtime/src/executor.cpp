#include "s2d/runtime/executor.hpp"

namespace s2d::runtime {

using platform::Duration;
using platform::Errc;
using platform::Status;

CycleExecutor::CycleExecutor(const platform::Clock& timing_clock, Duration period) noexcept
    : timing_clock_(timing_clock), period_(period) {}

Status CycleExecutor::add_stage(Stage& stage, Duration budget, StageKind kind) noexcept {
  if (count_ == kMaxStages) return Status(Errc::kCapacityExceeded, "executor: stage table is full");
  if (budget.count() <= 0) return Status(Errc::kInvalidArgument, "executor: a stage budget must be positive");
  for (const StageEntry& existing : stages()) {
    if (existing.stage->name() == stage.name()) return Status(Errc::kInvalidArgument, "executor: duplicate stage name");
  }
  if (kind == StageKind::kRequired) {
    for (std::size_t i = 0; i < count_; ++i) entries_[i].reserve_after += budget;
  }
  StageEntry& entry = entries_[count_++];
  entry.stage = &stage;
  entry.budget = budget;
  entry.kind = kind;
  return Status::ok();
}

bool CycleExecutor::fits(const StageEntry& entry, Duration used) const noexcept {
  return entry.kind == StageKind::kRequired || used + entry.budget + entry.reserve_after <= period_;
}

void CycleExecutor::run_stage(StageEntry& entry, const CycleContext& context, CycleOutcome& outcome) noexcept {
  const platform::TimePoint start = timing_clock_.now();
  const Status status = entry.stage->run(context);
  const Duration elapsed = timing_clock_.now() - start;

  StageStats& stats = entry.stats;
  stats.runs += 1;
  stats.run_time.record(elapsed);
  if (elapsed > entry.budget) {
    stats.overruns += 1;
    stats.last_overrun_cycle = context.cycle;
    if (elapsed - entry.budget > stats.worst_overrun) stats.worst_overrun = elapsed - entry.budget;
    outcome.overruns += 1;
    entry.stage->on_overrun({context.cycle, elapsed, entry.budget});
  }
  if (!status.is_ok()) {
    stats.failures += 1;
    stats.last_failure = status;
    outcome.failures += 1;
    entry.stage->on_failure(context, status);
  }
}

CycleOutcome CycleExecutor::run_cycle(const CycleContext& context) noexcept {
  CycleOutcome outcome;
  const platform::TimePoint cycle_start = timing_clock_.now();
  for (StageEntry& entry : std::span(entries_.data(), count_)) {
    // The cycle started `lateness` into its period; that time is gone for every stage.
    const Duration used = context.lateness + (timing_clock_.now() - cycle_start);
    if (!fits(entry, used)) {
      entry.stats.skips += 1;
      outcome.skips += 1;
      entry.stage->on_skipped(context);
      continue;
    }
    run_stage(entry, context, outcome);
  }
  outcome.compute = timing_clock_.now() - cycle_start;
  outcome.deadline_missed = context.lateness + outcome.compute > period_;

  cycle_stats_.cycles += 1;
  cycle_stats_.compute.record(outcome.compute);
  if (outcome.deadline_missed) cycle_stats_.deadline_misses += 1;
  return outcome;
}

void CycleExecutor::reset_stats() noexcept {
  for (StageEntry& entry : std::span(entries_.data(), count_)) entry.stats = StageStats{};
  cycle_stats_ = CycleStats{};
}

}  // namespace s2d::runtime
