#pragma once
// A stage of the 100 ms cycle (sense, encode, decode, ..., act). The executor calls run()
// once per cycle in a fixed order; the hooks are each stage's degradation policy, called by
// the deadline monitor when the stage overran, was skipped, or failed.

#include <cstdint>
#include <span>
#include <string_view>

#include "s2d/platform/clock.hpp"
#include "s2d/platform/status.hpp"

namespace s2d::runtime {

struct CycleContext {
  std::uint64_t cycle = 0;           // release index on the fixed time grid
  platform::TimePoint release{};     // when this cycle was due (schedule clock)
  platform::Duration lateness{};     // how late the cycle started (schedule clock)
  platform::TimePoint now{};         // schedule-clock time at the start of the cycle
};

struct StageEvent {
  std::uint64_t cycle = 0;
  platform::Duration elapsed{};  // the stage's own run time
  platform::Duration budget{};
};

// A named counter a stage exports to the cycle statistics (e.g. sweeps rejected).
struct StageCounter {
  const char* name;
  std::uint64_t value;
};

class Stage {
 public:
  Stage() = default;
  Stage(const Stage&) = delete;
  Stage& operator=(const Stage&) = delete;
  virtual ~Stage() = default;

  [[nodiscard]] virtual std::string_view name() const noexcept = 0;
  [[nodiscard]] virtual platform::Status run(const CycleContext& context) noexcept = 0;

  // The stage ran longer than its budget (it did finish: stages are not preempted).
  virtual void on_overrun(const StageEvent& /*event*/) noexcept {}
  // An optional stage was not run this cycle, to leave the required stages their budget.
  virtual void on_skipped(const CycleContext& /*context*/) noexcept {}
  // run() returned an error.
  virtual void on_failure(const CycleContext& /*context*/, platform::Status /*status*/) noexcept {}

  // Stage-specific counters for the statistics; read outside the cycle.
  [[nodiscard]] virtual std::span<const StageCounter> counters() const noexcept { return {}; }
};

}  // namespace s2d::runtime
