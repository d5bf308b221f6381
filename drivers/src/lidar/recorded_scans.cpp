#include "s2d/drivers/lidar/recorded_scans.hpp"

#include <algorithm>
#include <bit>
#include <cstring>
#include <fstream>

namespace s2d::drivers {

namespace {

using platform::InitError;
using platform::unexpected;
using runtime::PointXYZI;

static_assert(std::endian::native == std::endian::little,
              "KITTI scans are little-endian float32; a big-endian target needs a byte swap here");

platform::Expected<std::span<const PointXYZI>, InitError> read_scan(const std::filesystem::path& file,
                                                                    std::size_t max_points,
                                                                    platform::Arena& arena) {
  std::error_code error;
  const std::uintmax_t bytes = std::filesystem::file_size(file, error);
  if (error) return unexpected(InitError{file.string() + ": cannot read: " + error.message()});
  if (bytes == 0) return unexpected(InitError{file.string() + ": empty scan"});
  if (bytes % sizeof(PointXYZI) != 0) {
    return unexpected(InitError{file.string() + ": size " + std::to_string(bytes) +
                                " bytes is not a multiple of 16 (float32 x, y, z, intensity per point)"});
  }
  const std::size_t count = static_cast<std::size_t>(bytes / sizeof(PointXYZI));
  if (count > max_points) {
    return unexpected(InitError{file.string() + ": " + std::to_string(count) + " points exceed lidar.max_points (" +
                                std::to_string(max_points) + ")"});
  }
  std::span<PointXYZI> points = arena.allocate_array<PointXYZI>(count);
  if (points.size() != count) {
    return unexpected(InitError{file.string() + ": arena too small for " + std::to_string(bytes) +
                                " bytes of scan; raise memory.arena_mib"});
  }
  std::ifstream in(file, std::ios::binary);
  if (!in.read(reinterpret_cast<char*>(points.data()), static_cast<std::streamsize>(bytes))) {
    return unexpected(InitError{file.string() + ": read failed"});
  }
  return std::span<const PointXYZI>(points);
}

}  // namespace

platform::Expected<std::vector<std::filesystem::path>, InitError> list_scan_files(
    const std::vector<std::filesystem::path>& paths) {
  std::vector<std::filesystem::path> files;
  for (const std::filesystem::path& path : paths) {
    std::error_code error;
    if (std::filesystem::is_directory(path, error)) {
      std::vector<std::filesystem::path> inside;
      for (const auto& entry : std::filesystem::directory_iterator(path, error)) {
        if (entry.is_regular_file() && entry.path().extension() == ".bin") inside.push_back(entry.path());
      }
      if (inside.empty()) return unexpected(InitError{path.string() + ": no .bin scans in this directory"});
      std::sort(inside.begin(), inside.end());
      files.insert(files.end(), inside.begin(), inside.end());
    } else if (std::filesystem::is_regular_file(path, error)) {
      files.push_back(path);
    } else {
      return unexpected(InitError{path.string() + ": no such scan file or directory"});
    }
  }
  if (files.empty()) return unexpected(InitError{"no LiDAR scans given (replay.paths is empty)"});
  return files;
}

platform::Expected<std::unique_ptr<RecordedScans>, InitError> RecordedScans::load(const runtime::ReplayConfig& replay,
                                                                                 std::size_t max_points,
                                                                                 platform::Arena& arena) {
  auto files = list_scan_files(replay.paths);
  if (!files) return unexpected(files.error());
  std::unique_ptr<RecordedScans> source(new RecordedScans());
  source->loop_ = replay.loop;
  source->files_ = std::move(*files);
  for (const std::filesystem::path& file : source->files_) {
    auto scan = read_scan(file, max_points, arena);
    if (!scan) return unexpected(scan.error());
    source->scans_.push_back(*scan);
  }
  return source;
}

platform::Status RecordedScans::read_sweep(platform::TimePoint now, runtime::SweepBuffer& out) noexcept {
  if (next_ == scans_.size()) {
    if (!loop_) return platform::Status(platform::Errc::kEndOfStream, "replay: recording is over");
    next_ = 0;
  }
  const std::span<const PointXYZI> scan = scans_[next_++];
  const std::size_t n = std::min(scan.size(), out.capacity());
  std::memcpy(out.storage().data(), scan.data(), n * sizeof(PointXYZI));
  out.set_size(n);
  out.truncated = scan.size() - n;
  out.sequence = ++sequence_;
  out.stamp = now;
  return platform::Status::ok();
}

std::size_t RecordedScans::total_points() const noexcept {
  std::size_t total = 0;
  for (const auto& scan : scans_) total += scan.size();
  return total;
}

}  // namespace s2d::drivers
