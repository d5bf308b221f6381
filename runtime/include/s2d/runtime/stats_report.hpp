#pragma once
// The statistics a run of the cycle reports: per-stage and whole-cycle latency
// distributions, budget overruns, skips, failures, stage counters, timer lag, memory and
// logging. Built after the loop has stopped (never on the cycle path), printed as a table
// for people and exported as JSON for tools.

#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>

#include "s2d/platform/periodic_timer.hpp"
#include "s2d/platform/realtime.hpp"
#include "s2d/runtime/executor.hpp"

namespace s2d::runtime {

struct RunSummary {
  std::string clock;  // "steady" or "sim"
  double period_ms = 0.0;
  std::uint64_t warmup_cycles = 0;
  std::uint64_t measured_cycles = 0;
  // Heap allocations on the cycle thread after warm-up; empty when counting is not linked.
  std::optional<std::uint64_t> allocations_after_warmup;
  std::string allocation_counting;  // what was counted: "malloc", "operator new", "none"
  platform::TimerStats timer;
  std::size_t arena_capacity = 0;
  std::size_t arena_used = 0;
  std::uint64_t arena_failed = 0;
  std::uint64_t log_records = 0;
  std::uint64_t log_dropped = 0;
  platform::RealtimeReport realtime;
};

[[nodiscard]] std::string stats_json(const CycleExecutor& executor, const RunSummary& summary);
void print_stats(std::FILE* out, const CycleExecutor& executor, const RunSummary& summary);

}  // namespace s2d::runtime
