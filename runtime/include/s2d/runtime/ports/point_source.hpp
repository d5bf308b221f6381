#pragma once
// Port: where LiDAR sweeps come from. Implemented by the drivers (recorded files, the SIL
// feed, a real sensor); the runtime never knows which.

#include "s2d/platform/clock.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/point_cloud.hpp"

namespace s2d::runtime {

class PointSource {
 public:
  PointSource() = default;
  PointSource(const PointSource&) = delete;
  PointSource& operator=(const PointSource&) = delete;
  virtual ~PointSource() = default;

  // Called on the cycle path: copies the newest sweep not delivered before into `out` and
  // returns ok, or returns kUnavailable (nothing new) / kEndOfStream (a finite recording
  // is over). Must not block, allocate or throw.
  [[nodiscard]] virtual platform::Status read_sweep(platform::TimePoint now, SweepBuffer& out) noexcept = 0;
};

}  // namespace s2d::runtime
