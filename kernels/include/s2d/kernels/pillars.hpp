#pragma once
// PointPillars encoding (Lang et al., CVPR 2019) on caller-owned buffers: points -> pillar
// grid -> decorated points -> pillar feature net -> scatter onto the BEV canvas.
//
// Grid: columns along x (forward), rows along y (left), row 0 at y_min; cell (row, col)
// covers x in [x_min + col*cell, x_min + (col+1)*cell) and likewise for y. Points outside
// [x_min, x_max) x [y_min, y_max) x [z_min, z_max) are dropped (counted), and so are points
// with any non-finite value (intensity included: it is a feature).
// In float arithmetic the column is floor((x - x_min) / cell), which for a point just below
// x_max can round up to `cols`; such a point is inside the box and goes to the last column.
// When the box is not a whole number of cells, the grid is cols() cells wide and points
// beyond the last cell count as outside.
//
// Decoration, 10 features per point (as PointPillars with absolute coordinates):
//   x, y, z, intensity,
//   x - mean_x, y - mean_y, z - mean_z          (mean over the pillar's kept points),
//   x - centre_x, y - centre_y, z - centre_z     (centre of the pillar cell; centre_z is the
//                                                 middle of [z_min, z_max)).
// Pillar feature net: one linear layer 10 -> C (batch-norm folded in: y = W x + b), ReLU,
// then the maximum over the pillar's max_points_per_pillar slots, where empty slots carry
// all-zero features (so they contribute relu(b)), exactly as the PyTorch PFN that zeroes the
// padded points before the linear layer.
//
// Capacities are explicit: a pillar keeps its first max_points_per_pillar points (later ones
// are dropped and counted), and at most max_pillars pillars are made, in order of first
// appearance in the sweep (points of further pillars are dropped and counted).

#include <cstddef>
#include <cstdint>
#include <span>

#include "s2d/kernels/tensor.hpp"

namespace s2d::kernels {

struct PillarGrid {
  float x_min = -36.0F, x_max = 36.0F;
  float y_min = -12.0F, y_max = 12.0F;
  float z_min = -3.0F, z_max = 1.0F;
  float cell = 0.125F;
  int max_points_per_pillar = 32;
  int max_pillars = 20000;

  [[nodiscard]] int cols() const noexcept;  // round((x_max - x_min) / cell)
  [[nodiscard]] int rows() const noexcept;  // round((y_max - y_min) / cell)
  // Finite bounds with min < max, a positive cell, at least one column and row, both
  // capacities >= 1 and rows * cols within int32 (cells are stored as int32). The kernels
  // assume a valid grid; check it once at init.
  [[nodiscard]] bool valid() const noexcept;
};

inline constexpr int kPillarFeatures = 10;
// The SIMD pillar net keeps the folded weights of every channel on its stack.
inline constexpr int kMaxPillarChannels = 256;

// points_kept + points_outside + points_pillar_full + points_no_pillar == point_count.
struct PillarStats {
  std::uint32_t pillars = 0;
  std::uint32_t points_kept = 0;
  std::uint32_t points_outside = 0;       // outside the grid's box (or not finite)
  std::uint32_t points_pillar_full = 0;   // beyond max_points_per_pillar
  std::uint32_t points_no_pillar = 0;     // their pillar would exceed max_pillars
};

// Buffers the caller owns (from the arena), sized by pillar_buffer_sizes() for a grid.
// Only the first pillar_count[p] point slots of pillar p are written (never the rest), and
// every pillar made has at least one point.
struct PillarBuffers {
  std::span<std::int32_t> cell_to_pillar;  // [rows * cols], -1 = no pillar; kept all -1 between frames
  std::span<std::int32_t> pillar_cell;     // [max_pillars] row * cols + col
  std::span<std::int32_t> pillar_count;    // [max_pillars] kept points
  std::span<float> points;                 // [max_pillars * max_points_per_pillar * 4] x, y, z, i
};

struct PillarBufferSizes {
  std::size_t cell_to_pillar, pillar_slots, points;
};
[[nodiscard]] PillarBufferSizes pillar_buffer_sizes(const PillarGrid& grid) noexcept;

// Once, after allocating the buffers (the arena hands out zeros): cell_to_pillar all -1.
void prepare_pillar_buffers(PillarBuffers& buffers) noexcept;

// Stage 1 (scalar: a data-dependent scatter): groups the points into pillars. Leaves
// cell_to_pillar all -1 again on return, so the next frame starts clean without a full clear.
// `xyzi` holds at least 4 * point_count floats (the KITTI record layout, PointXYZI).
PillarStats group_points(const PillarGrid& grid, std::span<const float> xyzi, std::size_t point_count,
                         PillarBuffers& buffers) noexcept;

// Stage 2 (SIMD): decoration + linear + ReLU + max for pillars [begin, end). Pillar p's C
// features go to features[p * C, (p + 1) * C) (p counts from 0, not from pillar_begin), and
// nothing else is written, so disjoint pillar ranges can run on different threads.
// 1 <= channels <= kMaxPillarChannels.
struct PillarNetArgs {
  const PillarGrid* grid = nullptr;
  const PillarBuffers* buffers = nullptr;
  std::span<const float> weight;  // [C][10], batch-norm folded
  std::span<const float> bias;    // [C]
  int channels = 64;
  int pillar_begin = 0;
  int pillar_end = 0;
  std::span<float> features;      // [pillars * C] output
};
using PillarNetFn = void (*)(const PillarNetArgs& args) noexcept;

// Stage 3: writes each pillar's features into its cell of the H x W x C canvas, first
// zeroing the cells the previous call wrote (and only those): the canvas stays valid
// without clearing 192 x 576 x 64 floats per frame. The canvas must be all zero before the
// first call. H = rows, W = cols of the grid the pillars came from, C = the pillar net's
// channels, and a pixel's channels are adjacent (stride 1); features as the pillar net wrote
// them for pillars [0, pillars).
struct ScatterState {
  std::span<std::int32_t> written_cells;  // [max_pillars]
  std::int32_t written_count = 0;
};
void scatter_pillars(const PillarBuffers& buffers, std::span<const float> features, int pillars, Hwc canvas,
                     ScatterState& state) noexcept;

}  // namespace s2d::kernels
