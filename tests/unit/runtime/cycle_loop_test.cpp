// The cycle loop over the real pieces: recorded scans behind the PointSource port, the sense
// stage, the executor and the periodic timer on a lockstep clock. The allocation tests are
// the proof of DESIGN.md section 4's first rule: after warm-up, a cycle makes no heap
// allocation, logging included.

#include "s2d/runtime/cycle_loop.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "s2d/drivers/lidar/recorded_scans.hpp"
#include "s2d/platform/alloc_counter.hpp"
#include "s2d/runtime/stages/sense_stage.hpp"
#include "scan_files.hpp"
#include "test_paths.hpp"

namespace s2d::runtime {
namespace {

using platform::Status;
using std::chrono::milliseconds;

// Logs every cycle, with a rate-limited warning as well, so the logging path is on the
// measured cycle path.
class ChattyStage final : public Stage {
 public:
  explicit ChattyStage(platform::Logger& logger) : logger_(logger) {}
  std::string_view name() const noexcept override { return "chatty"; }
  Status run(const CycleContext& c) noexcept override {
    S2D_LOG(logger_, platform::LogLevel::kInfo, "chatty", "cycle %llu at %.3f ms", static_cast<unsigned long long>(c.cycle),
            platform::to_ms(c.now));
    S2D_LOG_EVERY(logger_, milliseconds(500), platform::LogLevel::kWarn, "chatty", "rate-limited %s", "warning");
    return Status::ok();
  }

 private:
  platform::Logger& logger_;
};

// Allocates every cycle: the negative control that shows the count can fail.
class AllocatingStage final : public Stage {
 public:
  std::string_view name() const noexcept override { return "allocating"; }
  Status run(const CycleContext&) noexcept override {
    try {
      held_.push_back(std::make_unique<int>(1));
    } catch (...) {
      return Status(platform::Errc::kInternal, "allocation failed");
    }
    return Status::ok();
  }

 private:
  std::vector<std::unique_ptr<int>> held_;
};

struct CycleLoopTest : ::testing::Test {
  void SetUp() override {
    const auto dir = test::scratch_dir("cycle_loop");
    for (std::uint32_t i = 0; i < 4; ++i) {
      test::write_kitti_scan(dir / ("scan" + std::to_string(i) + ".bin"), test::synthetic_scan(5000 + 100 * i, i));
    }
    ReplayConfig replay;
    replay.paths = {dir};
    auto scans = drivers::RecordedScans::load(replay, limits.max_points, arena);
    ASSERT_TRUE(scans.has_value()) << scans.error().message;
    source = std::move(scans).value();
    sensed.sweep = std::move(SweepBuffer::create(arena, limits.max_points)).value();
    sense = std::make_unique<SenseStage>(*source, sensed, limits, logger);
    ASSERT_TRUE(executor.add_stage(*sense, milliseconds(5), StageKind::kRequired).is_ok());
    ASSERT_TRUE(executor.add_stage(chatty, milliseconds(1), StageKind::kRequired).is_ok());
    arena.seal();
    ASSERT_TRUE(logger.attach_current_thread().is_ok());
  }
  void TearDown() override { logger.detach_current_thread(); }

  LoopResult run(std::uint64_t warmup, std::uint64_t cycles) {
    LoopOptions options;
    options.warmup_cycles = warmup;
    options.measured_cycles = cycles;
    return loop.run(options, stop, &progress);
  }

  LidarConfig limits;
  platform::Arena arena = std::move(platform::Arena::create(std::size_t{8} << 20)).value();
  std::unique_ptr<drivers::RecordedScans> source;
  SensedSweep sensed;
  std::size_t sunk = 0;
  platform::Logger logger{platform::LogLevel::kInfo, [this](const platform::LogRecord&) { ++sunk; }};
  std::unique_ptr<SenseStage> sense;
  ChattyStage chatty{logger};
  platform::SimClock schedule;
  platform::SteadyClock timing;
  CycleExecutor executor{timing, milliseconds(100)};
  platform::PeriodicTimer timer{schedule, milliseconds(100), platform::TimePoint{}};
  CycleLoop loop{schedule, timer, executor};
  std::atomic<bool> stop{false};
  platform::Mailbox<LoopProgress> progress;

};

TEST_F(CycleLoopTest, RunsWarmupThenMeasuredCyclesOnTheTimeGrid) {
  const LoopResult result = run(5, 40);
  EXPECT_EQ(result.warmup_cycles, 5u);
  EXPECT_EQ(result.measured_cycles, 40u);
  EXPECT_FALSE(result.stopped);
  EXPECT_EQ(executor.cycle_stats().cycles, 40u);  // warm-up is not in the statistics
  EXPECT_EQ(executor.stages()[0].stats.runs, 40u);
  EXPECT_EQ(sense->count(SenseStage::kSweepsAccepted), 45u);
  EXPECT_EQ(schedule.now(), platform::TimePoint{milliseconds(100 * 44)});
  EXPECT_EQ(timer.stats().releases, 40u);
  ASSERT_TRUE(progress.refresh());
  EXPECT_EQ(progress.value().measured_cycles, 40u);
  EXPECT_FALSE(progress.value().warming_up);
}

TEST_F(CycleLoopTest, StopFlagEndsTheRun) {
  stop.store(true);
  const LoopResult result = run(5, 0);
  EXPECT_TRUE(result.stopped);
  EXPECT_EQ(result.measured_cycles, 0u);
}

TEST_F(CycleLoopTest, NoHeapAllocationAfterWarmup) {
  ASSERT_TRUE(platform::counting_active()) << "the allocation hooks are not linked: the count below would be vacuous";
  logger.start_drain_thread(milliseconds(1));  // as in the process: a drain runs beside the cycle
  const LoopResult result = run(10, 3000);
  logger.stop_drain_thread();
  EXPECT_EQ(result.measured_cycles, 3000u);
  EXPECT_EQ(result.allocations_after_warmup, 0u);
  EXPECT_EQ(sense->count(SenseStage::kSweepsAccepted), 3010u);
  // The chatty stage really logged on the measured path: each record was delivered, or
  // refused by a full channel and counted.
  EXPECT_GE(sunk + logger.records_dropped(), 3010u);
}

TEST(CycleLoopNegativeControl, AnAllocatingStageIsCaught) {
  ASSERT_TRUE(platform::counting_active());
  platform::SimClock schedule;
  platform::SteadyClock timing;
  CycleExecutor executor(timing, milliseconds(100));
  AllocatingStage allocating;
  ASSERT_TRUE(executor.add_stage(allocating, milliseconds(1), StageKind::kRequired).is_ok());
  platform::PeriodicTimer timer(schedule, milliseconds(100), platform::TimePoint{});
  CycleLoop loop(schedule, timer, executor);
  const std::atomic<bool> stop{false};
  LoopOptions options;
  options.warmup_cycles = 2;
  options.measured_cycles = 100;
  const LoopResult result = loop.run(options, stop, nullptr);
  EXPECT_GE(result.allocations_after_warmup, 100u);
}

}  // namespace
}  // namespace s2d::runtime
