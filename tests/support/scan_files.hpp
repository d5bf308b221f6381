#pragma once
// Writes LiDAR scans in the KITTI Velodyne format (float32 x, y, z, intensity) for tests.

#include <array>
#include <cstdint>
#include <filesystem>
#include <vector>

namespace s2d::test {

using RawPoint = std::array<float, 4>;

void write_kitti_scan(const std::filesystem::path& file, const std::vector<RawPoint>& points);
// A deterministic ring-like scan of `count` points, all inside a 100 m box.
[[nodiscard]] std::vector<RawPoint> synthetic_scan(std::size_t count, std::uint32_t seed);

}  // namespace s2d::test
