#pragma once
// The loop around the executor: wait for the next release on the fixed grid, run one cycle,
// publish a progress snapshot, repeat. The first `warmup_cycles` cycles run but are not
// measured (caches, lazily bound symbols, first-touch pages); when they end, statistics
// are cleared and the heap-allocation count of the loop thread starts.

#include <atomic>
#include <cstdint>

#include "s2d/platform/mailbox.hpp"
#include "s2d/platform/periodic_timer.hpp"
#include "s2d/runtime/executor.hpp"

namespace s2d::runtime {

// What a monitor thread may read while the loop runs (through a Mailbox).
struct LoopProgress {
  std::uint64_t measured_cycles = 0;
  bool warming_up = true;
  double last_compute_ms = 0.0;
  double max_compute_ms = 0.0;
  std::uint64_t deadline_misses = 0;
  std::uint64_t stage_overruns = 0;
  std::uint64_t stage_skips = 0;
  std::uint64_t stage_failures = 0;
};

struct LoopOptions {
  std::uint64_t warmup_cycles = 10;
  std::uint64_t measured_cycles = 0;  // 0: until stopped, or until the point source ends
};

struct LoopResult {
  std::uint64_t warmup_cycles = 0;
  std::uint64_t measured_cycles = 0;
  std::uint64_t allocations_after_warmup = 0;  // on the loop thread, if counting is linked
  bool stopped = false;                         // the stop flag ended the run
};

class CycleLoop {
 public:
  CycleLoop(platform::Clock& schedule_clock, platform::PeriodicTimer& timer, CycleExecutor& executor) noexcept
      : schedule_clock_(schedule_clock), timer_(timer), executor_(executor) {}

  // `stop` may be set from another thread or a signal handler. `progress` may be null.
  LoopResult run(const LoopOptions& options, const std::atomic<bool>& stop,
                 platform::Mailbox<LoopProgress>* progress) noexcept;

 private:
  CycleOutcome run_one() noexcept;

  platform::Clock& schedule_clock_;
  platform::PeriodicTimer& timer_;
  CycleExecutor& executor_;
};

}  // namespace s2d::runtime
