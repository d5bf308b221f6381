#pragma once
// Real-time set-up of the process, best-effort: on a development PC or in a container the
// process is often not allowed to raise its priority or lock its memory. Each step that
// cannot be applied is reported once (a warning with the reason) and the process goes on;
// the report says what took effect, so the cycle statistics can be read in that light.

#include <cstddef>
#include <string>
#include <vector>

#include "s2d/platform/log.hpp"

namespace s2d::platform {

struct RealtimeOptions {
  int fifo_priority = 0;           // 1..99 asks for SCHED_FIFO; 0 keeps normal scheduling
  std::vector<int> cpus;           // CPU affinity of the calling thread; empty keeps all CPUs
  bool lock_memory = false;        // mlockall(MCL_CURRENT | MCL_FUTURE)
  std::size_t prefault_stack_bytes = 0;  // touch this much stack now so it is resident
};

struct RealtimeReport {
  bool fifo_applied = false;
  bool affinity_applied = false;
  bool memory_locked = false;
  bool stack_prefaulted = false;
  std::vector<std::string> refusals;  // one line per step that could not be applied
};

// Applies `options` to the calling thread and the process. Never fails: refusals are
// logged at warn level once each and listed in the report.
RealtimeReport apply_realtime(const RealtimeOptions& options, Logger& logger);

}  // namespace s2d::platform
