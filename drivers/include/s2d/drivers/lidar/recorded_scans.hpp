#pragma once
// PointSource over recorded scans in the KITTI Velodyne format (.bin: float32 x, y, z,
// intensity per point, little-endian, no header). Every scan is read and checked at init
// into arena memory, so the cycle only copies from memory: no file I/O, no page faults.
// A recording too large for memory belongs to a streaming reader on a non-real-time thread,
// not here.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <vector>

#include "s2d/platform/arena.hpp"
#include "s2d/runtime/config.hpp"
#include "s2d/runtime/ports/point_source.hpp"

namespace s2d::drivers {

// Expands files and directories (all *.bin inside, sorted by name) into the scan list.
[[nodiscard]] platform::Expected<std::vector<std::filesystem::path>, platform::InitError> list_scan_files(
    const std::vector<std::filesystem::path>& paths);

class RecordedScans final : public runtime::PointSource {
 public:
  [[nodiscard]] static platform::Expected<std::unique_ptr<RecordedScans>, platform::InitError> load(
      const runtime::ReplayConfig& replay, std::size_t max_points, platform::Arena& arena);

  // Delivers the next scan, stamped `now` (the replay plays the sensor that just finished a
  // sweep). After the last scan: the first again when looping, else kEndOfStream.
  [[nodiscard]] platform::Status read_sweep(platform::TimePoint now, runtime::SweepBuffer& out) noexcept override;

  [[nodiscard]] std::size_t scan_count() const noexcept { return scans_.size(); }
  [[nodiscard]] std::size_t total_points() const noexcept;
  [[nodiscard]] const std::vector<std::filesystem::path>& files() const noexcept { return files_; }

 private:
  RecordedScans() = default;

  std::vector<std::filesystem::path> files_;
  std::vector<std::span<const runtime::PointXYZI>> scans_;
  std::size_t next_ = 0;
  std::uint64_t sequence_ = 0;
  bool loop_ = true;
};

}  // namespace s2d::drivers
