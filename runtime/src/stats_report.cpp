#include "s2d/runtime/stats_report.hpp"

#include <nlohmann/json.hpp>

namespace s2d::runtime {

namespace {

// ordered_json keeps the keys in the order written, which is the order a reader wants.
using json = nlohmann::ordered_json;
using platform::to_ms;

json distribution(const LatencyHistogram& h) {
  return {{"count", h.count()},
          {"p50_ms", to_ms(h.percentile(0.50))},
          {"p99_ms", to_ms(h.percentile(0.99))},
          {"max_ms", to_ms(h.max())},
          {"mean_ms", to_ms(h.mean())}};
}

json stage_json(const StageEntry& entry) {
  const StageStats& s = entry.stats;
  json counters = json::object();
  for (const StageCounter& c : entry.stage->counters()) counters[c.name] = c.value;
  return {{"name", std::string(entry.stage->name())},
          {"budget_ms", to_ms(entry.budget)},
          {"optional", entry.kind == StageKind::kOptional},
          {"runs", s.runs},
          {"run_time", distribution(s.run_time)},
          {"overruns", s.overruns},
          {"worst_overrun_ms", to_ms(s.worst_overrun)},
          {"skips", s.skips},
          {"failures", s.failures},
          {"last_failure", s.failures > 0 ? s.last_failure.what() : ""},
          {"counters", counters}};
}

}  // namespace

std::string stats_json(const CycleExecutor& executor, const RunSummary& summary) {
  json stages = json::array();
  for (const StageEntry& entry : executor.stages()) stages.push_back(stage_json(entry));
  const CycleStats& cycle = executor.cycle_stats();
  json root = {
      {"clock", summary.clock},
      {"period_ms", summary.period_ms},
      {"warmup_cycles", summary.warmup_cycles},
      {"measured_cycles", summary.measured_cycles},
      {"allocation_counting", summary.allocation_counting},
      {"heap_allocations_after_warmup",
       summary.allocations_after_warmup ? json(*summary.allocations_after_warmup) : json(nullptr)},
      {"cycle", {{"compute", distribution(cycle.compute)}, {"deadline_misses", cycle.deadline_misses}}},
      {"stages", stages},
      {"timer",
       {{"releases", summary.timer.releases},
        {"skipped_releases", summary.timer.skipped_releases},
        {"late_releases", summary.timer.late_releases},
        {"max_lateness_ms", to_ms(summary.timer.max_lateness)},
        {"mean_lateness_ms", summary.timer.releases == 0
                                 ? 0.0
                                 : to_ms(summary.timer.total_lateness) / static_cast<double>(summary.timer.releases)}}},
      {"arena",
       {{"capacity_bytes", summary.arena_capacity},
        {"used_bytes", summary.arena_used},
        {"failed_allocations", summary.arena_failed}}},
      {"log", {{"records", summary.log_records}, {"dropped", summary.log_dropped}}},
      {"realtime",
       {{"fifo", summary.realtime.fifo_applied},
        {"affinity", summary.realtime.affinity_applied},
        {"memory_locked", summary.realtime.memory_locked},
        {"stack_prefaulted", summary.realtime.stack_prefaulted},
        {"refusals", summary.realtime.refusals}}},
  };
  return root.dump(2);
}

void print_stats(std::FILE* out, const CycleExecutor& executor, const RunSummary& summary) {
  const CycleStats& cycle = executor.cycle_stats();
  std::fprintf(out, "cycles: %llu measured after %llu warm-up, period %.1f ms, %s clock\n",
               static_cast<unsigned long long>(summary.measured_cycles),
               static_cast<unsigned long long>(summary.warmup_cycles), summary.period_ms, summary.clock.c_str());
  std::fprintf(out, "%-12s %9s %9s %9s %9s %9s %8s %6s %8s\n", "stage", "budget_ms", "p50_ms", "p99_ms", "max_ms",
               "runs", "overruns", "skips", "failures");
  for (const StageEntry& e : executor.stages()) {
    const StageStats& s = e.stats;
    std::fprintf(out, "%-12.*s %9.3f %9.3f %9.3f %9.3f %9llu %8llu %6llu %8llu\n",
                 static_cast<int>(e.stage->name().size()), e.stage->name().data(), to_ms(e.budget),
                 to_ms(s.run_time.percentile(0.5)), to_ms(s.run_time.percentile(0.99)), to_ms(s.run_time.max()),
                 static_cast<unsigned long long>(s.runs), static_cast<unsigned long long>(s.overruns),
                 static_cast<unsigned long long>(s.skips), static_cast<unsigned long long>(s.failures));
  }
  std::fprintf(out, "%-12s %9.3f %9.3f %9.3f %9.3f %9llu %8llu\n", "cycle", to_ms(executor.period()),
               to_ms(cycle.compute.percentile(0.5)), to_ms(cycle.compute.percentile(0.99)), to_ms(cycle.compute.max()),
               static_cast<unsigned long long>(cycle.cycles), static_cast<unsigned long long>(cycle.deadline_misses));
  for (const StageEntry& e : executor.stages()) {
    std::span<const StageCounter> counters = e.stage->counters();
    if (counters.empty()) continue;
    std::fprintf(out, "%.*s:", static_cast<int>(e.stage->name().size()), e.stage->name().data());
    for (const StageCounter& c : counters) std::fprintf(out, " %s=%llu", c.name, static_cast<unsigned long long>(c.value));
    std::fprintf(out, "\n");
  }
  std::fprintf(out, "timer: %llu releases, %llu late (> threshold), %llu skipped, max lateness %.3f ms\n",
               static_cast<unsigned long long>(summary.timer.releases),
               static_cast<unsigned long long>(summary.timer.late_releases),
               static_cast<unsigned long long>(summary.timer.skipped_releases), to_ms(summary.timer.max_lateness));
  if (summary.allocations_after_warmup) {
    std::fprintf(out, "heap allocations on the cycle thread after warm-up: %llu (counting %s)\n",
                 static_cast<unsigned long long>(*summary.allocations_after_warmup),
                 summary.allocation_counting.c_str());
  } else {
    std::fprintf(out, "heap allocations: not counted in this build\n");
  }
  std::fprintf(out, "arena: %zu of %zu bytes used, %llu refused requests; log: %llu records, %llu dropped\n",
               summary.arena_used, summary.arena_capacity, static_cast<unsigned long long>(summary.arena_failed),
               static_cast<unsigned long long>(summary.log_records),
               static_cast<unsigned long long>(summary.log_dropped));
  const auto yes_no = [](bool b) { return b ? "yes" : "no"; };
  std::fprintf(out, "realtime: SCHED_FIFO %s, affinity %s, memory locked %s\n", yes_no(summary.realtime.fifo_applied),
               yes_no(summary.realtime.affinity_applied), yes_no(summary.realtime.memory_locked));
}

}  // namespace s2d::runtime
