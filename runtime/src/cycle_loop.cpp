#include "s2d/runtime/cycle_loop.hpp"

#include <algorithm>

#include "s2d/platform/alloc_counter.hpp"

namespace s2d::runtime {

CycleOutcome CycleLoop::run_one() noexcept {
  const platform::Release release = timer_.wait_next();
  CycleContext context;
  context.cycle = release.index;
  context.release = release.due;
  context.lateness = release.lateness;
  context.now = schedule_clock_.now();
  return executor_.run_cycle(context);
}

LoopResult CycleLoop::run(const LoopOptions& options, const std::atomic<bool>& stop,
                          platform::Mailbox<LoopProgress>* progress) noexcept {
  LoopResult result;
  LoopProgress snapshot;
  // relaxed: the flag carries no data; seeing it one cycle late is fine.
  const auto stopping = [&] { return stop.load(std::memory_order_relaxed); };

  for (; result.warmup_cycles < options.warmup_cycles && !stopping(); ++result.warmup_cycles) {
    (void)run_one();
    if (progress != nullptr) progress->write(snapshot);
  }
  executor_.reset_stats();
  timer_.reset_stats();
  snapshot.warming_up = false;

  const std::uint64_t allocations_before = platform::thread_allocation_count();
  while (!stopping() && (options.measured_cycles == 0 || result.measured_cycles < options.measured_cycles)) {
    const CycleOutcome outcome = run_one();
    result.measured_cycles += 1;
    snapshot.measured_cycles = result.measured_cycles;
    snapshot.last_compute_ms = platform::to_ms(outcome.compute);
    snapshot.max_compute_ms = std::max(snapshot.max_compute_ms, snapshot.last_compute_ms);
    snapshot.deadline_misses += outcome.deadline_missed ? 1 : 0;
    snapshot.stage_overruns += outcome.overruns;
    snapshot.stage_skips += outcome.skips;
    snapshot.stage_failures += outcome.failures;
    if (progress != nullptr) progress->write(snapshot);
  }
  result.allocations_after_warmup = platform::thread_allocation_count() - allocations_before;
  result.stopped = stopping();
  return result;
}

}  // namespace s2d::runtime
