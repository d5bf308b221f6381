#pragma once
// Stage "sense": takes the newest sweep from the PointSource port into the cycle's sweep
// buffer and validates it before anything downstream sees it. A sweep is rejected whole
// when it is out of sequence or not fresh; single points are dropped when they are not
// finite or outside the configured volume. Every rejection is counted by reason.

#include <array>

#include "s2d/platform/log.hpp"
#include "s2d/runtime/config.hpp"
#include "s2d/runtime/ports/point_source.hpp"
#include "s2d/runtime/stage.hpp"

namespace s2d::runtime {

// The sweep that downstream stages of this cycle read. `valid` is false when this cycle
// has no usable sweep (missing, stale, rejected): perception then runs without LiDAR.
struct SensedSweep {
  SweepBuffer sweep;
  bool valid = false;
};

class SenseStage final : public Stage {
 public:
  enum Counter : std::size_t {
    kSweepsAccepted,
    kSweepsMissing,       // the source had nothing new this cycle
    kSweepsEnded,         // the recording is over
    kSweepsOutOfOrder,    // sequence not above the last accepted one
    kSweepsStale,         // older than lidar.max_age, or stamped in the future
    kSweepsEmpty,         // no valid point left after filtering
    kPointsAccepted,
    kPointsNonFinite,
    kPointsOutOfRange,
    kPointsTruncated,     // the source had more points than the buffer holds
    kCounterCount,
  };

  SenseStage(PointSource& source, SensedSweep& output, const LidarConfig& limits, platform::Logger& logger) noexcept;

  [[nodiscard]] std::string_view name() const noexcept override { return "sense"; }
  [[nodiscard]] platform::Status run(const CycleContext& context) noexcept override;
  void on_failure(const CycleContext& context, platform::Status status) noexcept override;
  [[nodiscard]] std::span<const StageCounter> counters() const noexcept override { return counters_; }

  [[nodiscard]] std::uint64_t count(Counter c) const noexcept { return counters_[c].value; }

 private:
  platform::Status check_sweep(const CycleContext& context) noexcept;
  void filter_points() noexcept;
  void bump(Counter c, std::uint64_t n = 1) noexcept { counters_[c].value += n; }

  PointSource& source_;
  SensedSweep& output_;
  LidarConfig limits_;
  platform::Logger& logger_;
  std::uint64_t last_sequence_ = 0;
  bool has_last_ = false;
  std::array<StageCounter, kCounterCount> counters_;
};

}  // namespace s2d::runtime
