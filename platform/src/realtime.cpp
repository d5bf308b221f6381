#include "s2d/platform/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>

namespace s2d::platform {

namespace {

void refuse(RealtimeReport& report, Logger& logger, const std::string& what, int error) {
  report.refusals.push_back(what + ": " + std::strerror(error));
  logger.log(LogLevel::kWarn, "rt", "%s not applied (%s); continuing without it", what.c_str(),
             std::strerror(error));
}

// Touches `bytes` of stack below the caller's frame so those pages are resident (and, with
// mlockall, locked) before the first cycle; a page fault on the stack mid-cycle costs
// microseconds to milliseconds.
__attribute__((noinline)) void prefault_stack(std::size_t bytes) {
  constexpr std::size_t kPage = 4096;
  auto* stack = static_cast<volatile unsigned char*>(__builtin_alloca(bytes));
  for (std::size_t offset = 0; offset < bytes; offset += kPage) stack[offset] = 0;
}

bool apply_fifo(int priority, RealtimeReport& report, Logger& logger) {
  if (priority < 1 || priority > 99) {
    refuse(report, logger, "SCHED_FIFO priority " + std::to_string(priority) + " (valid: 1..99)", EINVAL);
    return false;
  }
  sched_param param{};
  param.sched_priority = priority;
  const int error = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
  if (error != 0) refuse(report, logger, "SCHED_FIFO priority " + std::to_string(priority), error);
  return error == 0;
}

bool apply_affinity(const std::vector<int>& cpus, RealtimeReport& report, Logger& logger) {
  cpu_set_t set;
  CPU_ZERO(&set);
  for (int cpu : cpus) {
    if (cpu < 0 || cpu >= CPU_SETSIZE) {
      refuse(report, logger, "CPU affinity to cpu " + std::to_string(cpu), EINVAL);
      return false;
    }
    CPU_SET(static_cast<std::size_t>(cpu), &set);
  }
  const int error = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
  if (error != 0) refuse(report, logger, "CPU affinity", error);
  return error == 0;
}

}  // namespace

RealtimeReport apply_realtime(const RealtimeOptions& options, Logger& logger) {
  RealtimeReport report;
  if (options.lock_memory) {
    report.memory_locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    if (!report.memory_locked) refuse(report, logger, "mlockall", errno);
  }
  if (options.prefault_stack_bytes > 0) {
    prefault_stack(options.prefault_stack_bytes);
    report.stack_prefaulted = true;
  }
  if (!options.cpus.empty()) report.affinity_applied = apply_affinity(options.cpus, report, logger);
  if (options.fifo_priority != 0) report.fifo_applied = apply_fifo(options.fifo_priority, report, logger);
  return report;
}

}  // namespace s2d::platform
