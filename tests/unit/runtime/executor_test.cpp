#include "s2d/runtime/executor.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace s2d::runtime {
namespace {

using platform::Duration;
using platform::Errc;
using platform::SimClock;
using platform::Status;
using std::chrono::milliseconds;

// A stage whose run time is scripted on a simulated timing clock, recording every call.
class ScriptedStage final : public Stage {
 public:
  ScriptedStage(std::string name, SimClock& clock, std::vector<std::string>& trace)
      : name_(std::move(name)), clock_(clock), trace_(trace) {}

  std::string_view name() const noexcept override { return name_; }
  Status run(const CycleContext&) noexcept override {
    trace_.push_back(name_);
    clock_.advance(work);
    return result;
  }
  void on_overrun(const StageEvent& e) noexcept override { overruns.push_back(e); }
  void on_skipped(const CycleContext& c) noexcept override { skipped_cycles.push_back(c.cycle); }
  void on_failure(const CycleContext&, Status s) noexcept override { failures.push_back(s); }

  Duration work{milliseconds(1)};
  Status result;
  std::vector<StageEvent> overruns;
  std::vector<std::uint64_t> skipped_cycles;
  std::vector<Status> failures;

 private:
  std::string name_;
  SimClock& clock_;
  std::vector<std::string>& trace_;
};

struct ExecutorTest : ::testing::Test {
  SimClock clock;
  std::vector<std::string> trace;
  ScriptedStage sense{"sense", clock, trace};
  ScriptedStage serve{"serve", clock, trace};
  ScriptedStage act{"act", clock, trace};
  CycleExecutor executor{clock, milliseconds(100)};

  void add_three() {
    ASSERT_TRUE(executor.add_stage(sense, milliseconds(30), StageKind::kRequired).is_ok());
    ASSERT_TRUE(executor.add_stage(serve, milliseconds(20), StageKind::kOptional).is_ok());
    ASSERT_TRUE(executor.add_stage(act, milliseconds(10), StageKind::kRequired).is_ok());
  }
  CycleOutcome cycle(std::uint64_t index, Duration lateness = Duration{0}) {
    CycleContext c;
    c.cycle = index;
    c.lateness = lateness;
    return executor.run_cycle(c);
  }
};

TEST_F(ExecutorTest, RunsStagesInOrderAndTimesThem) {
  add_three();
  sense.work = milliseconds(3);
  serve.work = milliseconds(7);
  act.work = milliseconds(2);
  for (std::uint64_t k = 0; k < 5; ++k) {
    const CycleOutcome o = cycle(k);
    EXPECT_EQ(o.compute, milliseconds(12));
    EXPECT_FALSE(o.deadline_missed);
  }
  ASSERT_EQ(trace.size(), 15u);
  EXPECT_EQ(trace[0], "sense");
  EXPECT_EQ(trace[1], "serve");
  EXPECT_EQ(trace[2], "act");
  const auto stages = executor.stages();
  EXPECT_EQ(stages[0].stats.runs, 5u);
  EXPECT_EQ(stages[1].stats.run_time.max(), milliseconds(7));
  EXPECT_EQ(stages[2].stats.run_time.percentile(0.5), milliseconds(2));
  EXPECT_EQ(executor.cycle_stats().cycles, 5u);
  EXPECT_EQ(executor.cycle_stats().compute.max(), milliseconds(12));
}

TEST_F(ExecutorTest, OverrunIsRecordedAndReportedToTheStage) {
  add_three();
  sense.work = milliseconds(37);
  const CycleOutcome o = cycle(4);
  EXPECT_EQ(o.overruns, 1u);
  ASSERT_EQ(sense.overruns.size(), 1u);
  EXPECT_EQ(sense.overruns[0].elapsed, milliseconds(37));
  EXPECT_EQ(sense.overruns[0].budget, milliseconds(30));
  EXPECT_EQ(sense.overruns[0].cycle, 4u);
  const StageStats& stats = executor.stages()[0].stats;
  EXPECT_EQ(stats.overruns, 1u);
  EXPECT_EQ(stats.worst_overrun, milliseconds(7));
  EXPECT_EQ(stats.last_overrun_cycle, 4u);
  EXPECT_TRUE(serve.overruns.empty());
}

TEST_F(ExecutorTest, OptionalStageIsSkippedToProtectTheRequiredTail) {
  add_three();
  sense.work = milliseconds(70);  // 70 + serve 20 + act 10 = 100: still fits
  cycle(0);
  EXPECT_TRUE(serve.skipped_cycles.empty());
  sense.work = milliseconds(75);  // 75 + 20 + 10 > 100: serve must go
  trace.clear();
  const CycleOutcome o = cycle(1);
  EXPECT_EQ(o.skips, 1u);
  EXPECT_EQ(serve.skipped_cycles, (std::vector<std::uint64_t>{1}));
  EXPECT_EQ(trace, (std::vector<std::string>{"sense", "act"}));  // act still runs
  EXPECT_EQ(executor.stages()[1].stats.skips, 1u);
  EXPECT_EQ(executor.stages()[1].stats.runs, 1u);
}

TEST_F(ExecutorTest, LateStartCountsAgainstTheCycle) {
  add_three();
  sense.work = milliseconds(45);
  const CycleOutcome on_time = cycle(0);
  EXPECT_EQ(on_time.skips, 0u);
  const CycleOutcome late = cycle(1, milliseconds(30));  // 30 + 45 + 20 + 10 > 100
  EXPECT_EQ(late.skips, 1u);
}

TEST_F(ExecutorTest, RequiredStagesRunEvenWhenTheCycleIsLost) {
  add_three();
  sense.work = milliseconds(120);
  trace.clear();
  const CycleOutcome o = cycle(0);
  EXPECT_EQ(trace, (std::vector<std::string>{"sense", "act"}));
  EXPECT_TRUE(o.deadline_missed);
  EXPECT_EQ(executor.cycle_stats().deadline_misses, 1u);
}

TEST_F(ExecutorTest, FailureIsCountedAndTheCycleGoesOn) {
  add_three();
  serve.result = Status(Errc::kStale, "supporter features too old");
  const CycleOutcome o = cycle(0);
  EXPECT_EQ(o.failures, 1u);
  ASSERT_EQ(serve.failures.size(), 1u);
  EXPECT_EQ(serve.failures[0].code(), Errc::kStale);
  EXPECT_EQ(trace.back(), "act");
  EXPECT_EQ(executor.stages()[1].stats.failures, 1u);
  EXPECT_STREQ(executor.stages()[1].stats.last_failure.what(), "supporter features too old");
}

TEST_F(ExecutorTest, StageTableIsValidated) {
  EXPECT_EQ(executor.add_stage(sense, Duration{0}, StageKind::kRequired).code(), Errc::kInvalidArgument);
  ASSERT_TRUE(executor.add_stage(sense, milliseconds(1), StageKind::kRequired).is_ok());
  EXPECT_EQ(executor.add_stage(sense, milliseconds(1), StageKind::kRequired).code(), Errc::kInvalidArgument);
  std::vector<std::unique_ptr<ScriptedStage>> many;
  for (std::size_t i = 1; i < CycleExecutor::kMaxStages; ++i) {
    std::string name = "stage";
    name += std::to_string(i);
    many.push_back(std::make_unique<ScriptedStage>(name, clock, trace));
    ASSERT_TRUE(executor.add_stage(*many.back(), milliseconds(1), StageKind::kRequired).is_ok());
  }
  ScriptedStage extra("extra", clock, trace);
  EXPECT_EQ(executor.add_stage(extra, milliseconds(1), StageKind::kRequired).code(), Errc::kCapacityExceeded);
}

TEST_F(ExecutorTest, ResetClearsStatisticsButKeepsStages) {
  add_three();
  cycle(0);
  executor.reset_stats();
  EXPECT_EQ(executor.cycle_stats().cycles, 0u);
  EXPECT_EQ(executor.stages()[0].stats.runs, 0u);
  ASSERT_EQ(executor.stages().size(), 3u);
  cycle(1);
  EXPECT_EQ(executor.stages()[2].stats.runs, 1u);
}

}  // namespace
}  // namespace s2d::runtime
