#include "s2d/runtime/point_cloud.hpp"

#include <string>

namespace s2d::runtime {

platform::Expected<SweepBuffer, platform::InitError> SweepBuffer::create(platform::Arena& arena, std::size_t capacity) {
  std::span<PointXYZI> storage = arena.allocate_array<PointXYZI>(capacity);
  if (storage.size() != capacity) {
    return platform::unexpected(platform::InitError{"arena too small for a sweep buffer of " + std::to_string(capacity) +
                                                    " points (" + std::to_string(capacity * sizeof(PointXYZI)) +
                                                    " bytes); raise memory.arena_mib"});
  }
  return SweepBuffer(storage);
}

}  // namespace s2d::runtime
