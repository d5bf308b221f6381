#include "s2d/runtime/stages/sense_stage.hpp"

#include <cmath>

namespace s2d::runtime {

using platform::Errc;
using platform::Status;

SenseStage::SenseStage(PointSource& source, SensedSweep& output, const LidarConfig& limits,
                       platform::Logger& logger) noexcept
    : source_(source),
      output_(output),
      limits_(limits),
      logger_(logger),
      counters_{{{"sweeps_accepted", 0},
                 {"sweeps_missing", 0},
                 {"sweeps_ended", 0},
                 {"sweeps_out_of_order", 0},
                 {"sweeps_stale", 0},
                 {"sweeps_empty", 0},
                 {"points_accepted", 0},
                 {"points_non_finite", 0},
                 {"points_out_of_range", 0},
                 {"points_truncated", 0}}} {}

Status SenseStage::run(const CycleContext& context) noexcept {
  output_.valid = false;
  const Status read = source_.read_sweep(context.now, output_.sweep);
  if (!read.is_ok()) {
    bump(read.code() == Errc::kEndOfStream ? kSweepsEnded : kSweepsMissing);
    return read;
  }
  if (const Status checked = check_sweep(context); !checked.is_ok()) return checked;
  bump(kPointsTruncated, output_.sweep.truncated);
  filter_points();
  if (output_.sweep.size() == 0) {
    bump(kSweepsEmpty);
    return Status(Errc::kCorrupt, "sense: no valid point in the sweep");
  }
  last_sequence_ = output_.sweep.sequence;
  has_last_ = true;
  output_.valid = true;
  bump(kSweepsAccepted);
  return Status::ok();
}

void SenseStage::on_failure(const CycleContext& context, Status status) noexcept {
  // Perception runs without LiDAR this cycle; say so, but not 10 times a second.
  S2D_LOG_EVERY(logger_, std::chrono::seconds(1), platform::LogLevel::kWarn, "sense",
                "cycle %llu: no usable sweep (%s: %s)", static_cast<unsigned long long>(context.cycle),
                platform::errc_name(status.code()), status.what());
}

Status SenseStage::check_sweep(const CycleContext& context) noexcept {
  const SweepBuffer& sweep = output_.sweep;
  if (has_last_ && sweep.sequence <= last_sequence_) {
    bump(kSweepsOutOfOrder);
    return Status(Errc::kInvalidArgument, "sense: sweep sequence did not increase");
  }
  const platform::Duration age = context.now - sweep.stamp;
  if (age > limits_.max_age || age < -limits_.max_age) {
    bump(kSweepsStale);
    return Status(Errc::kStale, "sense: sweep is older than lidar.max_age or stamped in the future");
  }
  return Status::ok();
}

// Compacts the valid points to the front of the buffer, keeping their order.
void SenseStage::filter_points() noexcept {
  std::span<PointXYZI> points = output_.sweep.points();
  std::size_t kept = 0;
  std::uint64_t non_finite = 0;
  std::uint64_t out_of_range = 0;
  for (const PointXYZI& p : points) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z) || !std::isfinite(p.intensity)) {
      ++non_finite;
      continue;
    }
    const bool inside = std::fabs(p.x) <= limits_.range_m && std::fabs(p.y) <= limits_.range_m &&
                        p.z >= limits_.z_min_m && p.z <= limits_.z_max_m && p.intensity >= 0.0F &&
                        p.intensity <= limits_.intensity_max;
    if (!inside) {
      ++out_of_range;
      continue;
    }
    points[kept++] = p;
  }
  output_.sweep.set_size(kept);
  bump(kPointsAccepted, kept);
  bump(kPointsNonFinite, non_finite);
  bump(kPointsOutOfRange, out_of_range);
}

}  // namespace s2d::runtime
