#include "s2d/runtime/stages/sense_stage.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <limits>
#include <vector>

namespace s2d::runtime {
namespace {

using platform::Errc;
using platform::Status;
using platform::TimePoint;
using std::chrono::milliseconds;

struct ScriptedSweep {
  std::vector<PointXYZI> points;
  std::uint64_t sequence = 0;
  TimePoint stamp{};
  Status status;
};

class ScriptedSource final : public PointSource {
 public:
  Status read_sweep(TimePoint, SweepBuffer& out) noexcept override {
    if (script.empty()) return Status(Errc::kUnavailable, "no new sweep");
    const ScriptedSweep s = script.front();
    script.pop_front();
    if (!s.status.is_ok()) return s.status;
    const std::size_t n = std::min(s.points.size(), out.capacity());
    std::copy_n(s.points.begin(), n, out.storage().begin());
    out.set_size(n);
    out.truncated = s.points.size() - n;
    out.sequence = s.sequence;
    out.stamp = s.stamp;
    return Status::ok();
  }
  std::deque<ScriptedSweep> script;
};

struct SenseStageTest : ::testing::Test {
  std::vector<PointXYZI> storage = std::vector<PointXYZI>(8);
  SensedSweep sensed{SweepBuffer(storage), false};
  ScriptedSource source;
  LidarConfig limits;
  platform::Logger logger{platform::LogLevel::kOff, [](const platform::LogRecord&) {}};
  SenseStage stage{source, sensed, limits, logger};

  Status run_at(int ms) {
    CycleContext c;
    c.now = TimePoint{milliseconds(ms)};
    return stage.run(c);
  }
  void push(std::vector<PointXYZI> points, std::uint64_t seq, int stamp_ms) {
    source.script.push_back({std::move(points), seq, TimePoint{milliseconds(stamp_ms)}, Status::ok()});
  }
};

const PointXYZI kGood{10.0F, -2.0F, 0.5F, 0.3F};

TEST_F(SenseStageTest, AcceptsAFreshSweep) {
  push({kGood, kGood, kGood}, 1, 1000);
  ASSERT_TRUE(run_at(1010).is_ok());
  EXPECT_TRUE(sensed.valid);
  EXPECT_EQ(sensed.sweep.size(), 3u);
  EXPECT_EQ(stage.count(SenseStage::kSweepsAccepted), 1u);
  EXPECT_EQ(stage.count(SenseStage::kPointsAccepted), 3u);
}

TEST_F(SenseStageTest, DropsInvalidPointsAndKeepsOrder) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  push({{1, 0, 0, 0.1F},
        {nan, 0, 0, 0.1F},
        {2, 0, 0, 0.2F},
        {0, inf, 0, 0.1F},
        {500, 0, 0, 0.1F},   // beyond range_m
        {3, 0, -9, 0.1F},    // below z_min_m
        {4, 0, 0, 7.0F},     // intensity above intensity_max
        {5, 0, 0, 0.5F}},
       1, 0);
  ASSERT_TRUE(run_at(0).is_ok());
  ASSERT_EQ(sensed.sweep.size(), 3u);
  EXPECT_EQ(sensed.sweep.points()[0].x, 1.0F);
  EXPECT_EQ(sensed.sweep.points()[1].x, 2.0F);
  EXPECT_EQ(sensed.sweep.points()[2].x, 5.0F);
  EXPECT_EQ(stage.count(SenseStage::kPointsNonFinite), 2u);
  EXPECT_EQ(stage.count(SenseStage::kPointsOutOfRange), 3u);
}

TEST_F(SenseStageTest, RejectsStaleAndFutureSweeps) {
  push({kGood}, 1, 0);
  EXPECT_EQ(run_at(201).code(), Errc::kStale);  // max_age 200 ms
  EXPECT_FALSE(sensed.valid);
  push({kGood}, 2, 500);
  EXPECT_EQ(run_at(200).code(), Errc::kStale);  // stamped 300 ms ahead of now
  EXPECT_EQ(stage.count(SenseStage::kSweepsStale), 2u);
  EXPECT_EQ(stage.count(SenseStage::kSweepsAccepted), 0u);
}

TEST_F(SenseStageTest, RejectsRepeatedOrOlderSequence) {
  push({kGood}, 5, 0);
  push({kGood}, 5, 0);
  push({kGood}, 4, 0);
  push({kGood}, 6, 0);
  EXPECT_TRUE(run_at(0).is_ok());
  EXPECT_EQ(run_at(0).code(), Errc::kInvalidArgument);
  EXPECT_EQ(run_at(0).code(), Errc::kInvalidArgument);
  EXPECT_TRUE(run_at(0).is_ok());
  EXPECT_EQ(stage.count(SenseStage::kSweepsOutOfOrder), 2u);
}

TEST_F(SenseStageTest, MissingAndEndedSweepsAreCountedApart) {
  EXPECT_EQ(run_at(0).code(), Errc::kUnavailable);
  source.script.push_back({{}, 0, {}, Status(Errc::kEndOfStream, "over")});
  EXPECT_EQ(run_at(0).code(), Errc::kEndOfStream);
  EXPECT_EQ(stage.count(SenseStage::kSweepsMissing), 1u);
  EXPECT_EQ(stage.count(SenseStage::kSweepsEnded), 1u);
  EXPECT_FALSE(sensed.valid);
}

TEST_F(SenseStageTest, SweepWithoutValidPointsIsRejected) {
  push({{999, 0, 0, 0}}, 1, 0);
  EXPECT_EQ(run_at(0).code(), Errc::kCorrupt);
  EXPECT_FALSE(sensed.valid);
  EXPECT_EQ(stage.count(SenseStage::kSweepsEmpty), 1u);
}

TEST_F(SenseStageTest, TruncationByTheSourceIsCounted) {
  push(std::vector<PointXYZI>(11, kGood), 1, 0);
  ASSERT_TRUE(run_at(0).is_ok());
  EXPECT_EQ(sensed.sweep.size(), 8u);
  EXPECT_EQ(stage.count(SenseStage::kPointsTruncated), 3u);
}

TEST_F(SenseStageTest, ExportsEveryCounterByName) {
  const auto counters = stage.counters();
  ASSERT_EQ(counters.size(), static_cast<std::size_t>(SenseStage::kCounterCount));
  EXPECT_STREQ(counters[SenseStage::kSweepsStale].name, "sweeps_stale");
  EXPECT_STREQ(counters[SenseStage::kPointsTruncated].name, "points_truncated");
}

}  // namespace
}  // namespace s2d::runtime
