#include "s2d/platform/realtime.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <algorithm>
#include <string>
#include <vector>

namespace s2d::platform {
namespace {

struct Warnings {
  std::vector<std::string> lines;
  LogSink sink() {
    return [this](const LogRecord& r) {
      if (r.level == LogLevel::kWarn) lines.emplace_back(r.text.data());
    };
  }
};

TEST(Realtime, NothingRequestedChangesNothing) {
  Warnings w;
  Logger logger(LogLevel::kInfo, w.sink());
  const RealtimeReport report = apply_realtime({}, logger);
  EXPECT_FALSE(report.fifo_applied || report.affinity_applied || report.memory_locked || report.stack_prefaulted);
  EXPECT_TRUE(report.refusals.empty());
  EXPECT_TRUE(w.lines.empty());
}

TEST(Realtime, InvalidRequestsAreRefusedOnceEachAndTheProcessGoesOn) {
  Warnings w;
  Logger logger(LogLevel::kInfo, w.sink());
  RealtimeOptions options;
  options.fifo_priority = 150;
  options.cpus = {-1};
  const RealtimeReport report = apply_realtime(options, logger);
  EXPECT_FALSE(report.fifo_applied);
  EXPECT_FALSE(report.affinity_applied);
  ASSERT_EQ(report.refusals.size(), 2u);
  EXPECT_EQ(w.lines.size(), 2u);
  EXPECT_NE(report.refusals[0].find("cpu -1"), std::string::npos);
  EXPECT_NE(report.refusals[1].find("SCHED_FIFO priority 150"), std::string::npos);
}

TEST(Realtime, AffinityToAnAllowedCpuTakesEffect) {
  cpu_set_t allowed;
  ASSERT_EQ(sched_getaffinity(0, sizeof allowed, &allowed), 0);
  int first = -1;
  for (int cpu = 0; cpu < CPU_SETSIZE && first < 0; ++cpu) {
    if (CPU_ISSET(static_cast<std::size_t>(cpu), &allowed)) first = cpu;
  }
  ASSERT_GE(first, 0);
  Logger logger(LogLevel::kInfo, [](const LogRecord&) {});
  RealtimeOptions options;
  options.cpus = {first};
  const RealtimeReport report = apply_realtime(options, logger);
  ASSERT_TRUE(report.affinity_applied);
  cpu_set_t now;
  ASSERT_EQ(sched_getaffinity(0, sizeof now, &now), 0);
  EXPECT_EQ(CPU_COUNT(&now), 1);
  EXPECT_TRUE(CPU_ISSET(static_cast<std::size_t>(first), &now));
  ASSERT_EQ(sched_setaffinity(0, sizeof allowed, &allowed), 0);  // give the CPUs back
}

TEST(Realtime, MemoryLockAndFifoEitherApplyOrSaySoOnce) {
  // Whether this process may lock memory or use SCHED_FIFO depends on the machine; what
  // must hold everywhere is that each step either took effect or left exactly one refusal.
  Warnings w;
  Logger logger(LogLevel::kInfo, w.sink());
  RealtimeOptions options;
  options.lock_memory = true;
  options.fifo_priority = 10;
  options.prefault_stack_bytes = 256 * 1024;
  const RealtimeReport report = apply_realtime(options, logger);
  EXPECT_TRUE(report.stack_prefaulted);
  const auto mentions = [&](const char* what) {
    return std::count_if(report.refusals.begin(), report.refusals.end(),
                         [&](const std::string& r) { return r.find(what) != std::string::npos; });
  };
  EXPECT_EQ(mentions("mlockall"), report.memory_locked ? 0 : 1);
  EXPECT_EQ(mentions("SCHED_FIFO"), report.fifo_applied ? 0 : 1);
  EXPECT_EQ(w.lines.size(), report.refusals.size());
  if (report.memory_locked) munlockall();
  if (report.fifo_applied) {
    sched_param normal{};
    pthread_setschedparam(pthread_self(), SCHED_OTHER, &normal);
  }
}

}  // namespace
}  // namespace s2d::platform
