#include "scan_files.hpp"

#include <cmath>
#include <fstream>
#include <stdexcept>

namespace s2d::test {

void write_kitti_scan(const std::filesystem::path& file, const std::vector<RawPoint>& points) {
  std::ofstream out(file, std::ios::binary);
  out.write(reinterpret_cast<const char*>(points.data()), static_cast<std::streamsize>(points.size() * sizeof(RawPoint)));
  if (!out) throw std::runtime_error("cannot write " + file.string());
}

std::vector<RawPoint> synthetic_scan(std::size_t count, std::uint32_t seed) {
  std::vector<RawPoint> points(count);
  for (std::size_t i = 0; i < count; ++i) {
    const double azimuth = 2.0 * M_PI * static_cast<double>(i) / static_cast<double>(count);
    const double range = 5.0 + static_cast<double>((i * 7919 + seed) % 6000) * 0.01;
    points[i] = {static_cast<float>(range * std::cos(azimuth)), static_cast<float>(range * std::sin(azimuth)),
                 static_cast<float>(-1.7 + 0.001 * static_cast<double>(i % 100)),
                 static_cast<float>((i + seed) % 100) * 0.01F};
  }
  return points;
}

}  // namespace s2d::test
