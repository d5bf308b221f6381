// Pillar grid, grouping and scatter (pillars.hpp): the scalar stages around the pillar net.

#include "s2d/kernels/pillars.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>
#include <limits>

namespace s2d::kernels {

namespace {

int cells_along(float lo, float hi, float cell) noexcept {
  const float n = std::round((hi - lo) / cell);
  // Guards the conversion for invalid grids; valid() rejects them by name.
  return n >= 0.0F && n < 2.0e9F ? static_cast<int>(n) : 0;
}

// One axis of the grid as the grouping loop uses it. `hi` is the box's upper bound cut to
// the grid's extent, so a box that is not a whole number of cells keeps only whole cells.
struct Axis {
  float lo, hi, cell;
  int count;

  Axis(float min, float max, float cell_size, int cells) noexcept
      : lo(min), hi(std::min(max, min + static_cast<float>(cells) * cell_size)), cell(cell_size), count(cells) {}

  // The cell of v, or -1 outside [lo, hi) (NaN included: every comparison with it fails).
  [[nodiscard]] int index(float v) const noexcept {
    if (!(v >= lo && v < hi)) return -1;
    // v - lo >= 0, so truncation is floor. Rounding can carry a value just below hi onto
    // `count`; the box check above says it is inside, so it belongs to the last cell.
    const int i = static_cast<int>((v - lo) / cell);
    return i < count ? i : count - 1;
  }
};

}  // namespace

int PillarGrid::cols() const noexcept { return cells_along(x_min, x_max, cell); }
int PillarGrid::rows() const noexcept { return cells_along(y_min, y_max, cell); }

bool PillarGrid::valid() const noexcept {
  const auto ordered = [](float lo, float hi) { return std::isfinite(lo) && std::isfinite(hi) && lo < hi; };
  if (!ordered(x_min, x_max) || !ordered(y_min, y_max) || !ordered(z_min, z_max)) return false;
  if (!(std::isfinite(cell) && cell > 0.0F)) return false;
  if (max_points_per_pillar < 1 || max_pillars < 1) return false;
  const long long cells = static_cast<long long>(cols()) * rows();
  return cols() >= 1 && rows() >= 1 && cells <= std::numeric_limits<std::int32_t>::max();
}

PillarBufferSizes pillar_buffer_sizes(const PillarGrid& grid) noexcept {
  const auto positive = [](long long v) { return v > 0 ? static_cast<std::size_t>(v) : std::size_t{0}; };
  const std::size_t pillars = positive(grid.max_pillars);
  return {positive(grid.cols()) * positive(grid.rows()), pillars,
          pillars * positive(grid.max_points_per_pillar) * 4U};
}

void prepare_pillar_buffers(PillarBuffers& buffers) noexcept {
  std::fill(buffers.cell_to_pillar.begin(), buffers.cell_to_pillar.end(), -1);
}

PillarStats group_points(const PillarGrid& grid, std::span<const float> xyzi, std::size_t point_count,
                         PillarBuffers& buffers) noexcept {
  assert(xyzi.size() >= point_count * 4U);
  const Axis ax(grid.x_min, grid.x_max, grid.cell, grid.cols());
  const Axis ay(grid.y_min, grid.y_max, grid.cell, grid.rows());
  const int max_points = grid.max_points_per_pillar;
  const int max_pillars = grid.max_pillars;
  assert(buffers.cell_to_pillar.size() >= static_cast<std::size_t>(ax.count) * static_cast<std::size_t>(ay.count));
  assert(buffers.pillar_cell.size() >= static_cast<std::size_t>(max_pillars));
  assert(buffers.pillar_count.size() >= static_cast<std::size_t>(max_pillars));
  assert(buffers.points.size() >= pillar_buffer_sizes(grid).points);

  std::int32_t* const cell_to_pillar = buffers.cell_to_pillar.data();
  std::int32_t* const pillar_cell = buffers.pillar_cell.data();
  std::int32_t* const pillar_count = buffers.pillar_count.data();
  float* const slots = buffers.points.data();

  PillarStats stats;
  int pillars = 0;
  for (std::size_t i = 0; i < point_count; ++i) {
    const float* point = xyzi.data() + 4 * i;
    const int col = ax.index(point[0]);
    const int row = ay.index(point[1]);
    const float z = point[2];
    if (col < 0 || row < 0 || !(z >= grid.z_min && z < grid.z_max) || !std::isfinite(point[3])) {
      ++stats.points_outside;
      continue;
    }
    const int cell = row * ax.count + col;
    int pillar = cell_to_pillar[cell];
    if (pillar < 0) {
      if (pillars == max_pillars) {
        ++stats.points_no_pillar;
        continue;
      }
      pillar = pillars++;
      cell_to_pillar[cell] = pillar;
      pillar_cell[pillar] = cell;
      pillar_count[pillar] = 0;
    }
    const int slot = pillar_count[pillar];
    if (slot == max_points) {
      ++stats.points_pillar_full;
      continue;
    }
    std::memcpy(slots + (static_cast<std::ptrdiff_t>(pillar) * max_points + slot) * 4, point, 4 * sizeof(float));
    pillar_count[pillar] = slot + 1;
    ++stats.points_kept;
  }
  // Undo only what this frame set: a few thousand stores instead of clearing the grid.
  for (int p = 0; p < pillars; ++p) cell_to_pillar[pillar_cell[p]] = -1;
  stats.pillars = static_cast<std::uint32_t>(pillars);
  return stats;
}

void scatter_pillars(const PillarBuffers& buffers, std::span<const float> features, int pillars, Hwc canvas,
                     ScatterState& state) noexcept {
  const std::int64_t cols = canvas.shape(1);
  const std::int64_t channels = canvas.shape(2);
  assert(canvas.stride(2) == 1 || channels <= 1);
  assert(pillars >= 0 && state.written_cells.size() >= static_cast<std::size_t>(pillars));
  assert(features.size() >= static_cast<std::size_t>(pillars) * static_cast<std::size_t>(channels));
  const auto pixel = [&](std::int32_t cell) {
    return canvas.data() + (cell / cols) * canvas.stride(0) + (cell % cols) * canvas.stride(1);
  };
  const auto bytes = static_cast<std::size_t>(channels) * sizeof(float);

  for (std::int32_t i = 0; i < state.written_count; ++i) std::memset(pixel(state.written_cells[static_cast<std::size_t>(i)]), 0, bytes);
  for (int p = 0; p < pillars; ++p) {
    const std::int32_t cell = buffers.pillar_cell[static_cast<std::size_t>(p)];
    std::memcpy(pixel(cell), features.data() + static_cast<std::int64_t>(p) * channels, bytes);
    state.written_cells[static_cast<std::size_t>(p)] = cell;
  }
  state.written_count = pillars;
}

}  // namespace s2d::kernels
