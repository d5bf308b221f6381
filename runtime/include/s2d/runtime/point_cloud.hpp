#pragma once
// LiDAR points as the runtime sees them, and the pre-allocated buffer a sweep is read into.

#include <cstddef>
#include <cstdint>
#include <span>

#include "s2d/platform/arena.hpp"
#include "s2d/platform/clock.hpp"

namespace s2d::runtime {

// Sensor frame: x forward, y left, z up, metres. The memory layout is the KITTI Velodyne
// record (four little-endian float32), so recorded scans map onto it byte for byte.
struct PointXYZI {
  float x = 0.0F;
  float y = 0.0F;
  float z = 0.0F;
  float intensity = 0.0F;
};
static_assert(sizeof(PointXYZI) == 16, "must match the 16-byte KITTI point record");

// A sweep in a buffer of fixed capacity, taken from the arena at init.
class SweepBuffer {
 public:
  SweepBuffer() = default;
  explicit SweepBuffer(std::span<PointXYZI> storage) noexcept : storage_(storage) {}

  [[nodiscard]] static platform::Expected<SweepBuffer, platform::InitError> create(platform::Arena& arena,
                                                                                   std::size_t capacity);

  [[nodiscard]] std::size_t capacity() const noexcept { return storage_.size(); }
  [[nodiscard]] std::size_t size() const noexcept { return size_; }
  [[nodiscard]] std::span<PointXYZI> storage() noexcept { return storage_; }
  [[nodiscard]] std::span<PointXYZI> points() noexcept { return storage_.first(size_); }
  [[nodiscard]] std::span<const PointXYZI> points() const noexcept { return storage_.first(size_); }

  // Clamped to the capacity; a producer that had more points reports them in `truncated`.
  void set_size(std::size_t n) noexcept { size_ = n < storage_.size() ? n : storage_.size(); }

  std::uint64_t sequence = 0;      // increases by one per sweep at the source
  platform::TimePoint stamp{};     // when the sweep was taken (schedule clock)
  std::uint64_t truncated = 0;     // points the source had but could not fit

 private:
  std::span<PointXYZI> storage_;
  std::size_t size_ = 0;
};

}  // namespace s2d::runtime
