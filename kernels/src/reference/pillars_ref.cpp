// The pillar feature net as pillars.hpp documents it: decorate each kept point with its 10
// features, apply the linear layer and ReLU, take the maximum over the slots.

#include <algorithm>
#include <array>
#include <cassert>

#include "reference.hpp"

namespace s2d::kernels::reference {

namespace {

using Features = std::array<float, kPillarFeatures>;

void pillar_net(const PillarNetArgs& args) noexcept {
  const PillarGrid& grid = *args.grid;
  const PillarBuffers& buffers = *args.buffers;
  const int cols = grid.cols();
  const auto channels = static_cast<std::size_t>(args.channels);
  const float centre_z = grid.z_min + 0.5F * (grid.z_max - grid.z_min);
  assert(args.weight.size() >= channels * kPillarFeatures && args.bias.size() >= channels);
  assert(args.pillar_begin >= 0 && args.features.size() >= static_cast<std::size_t>(args.pillar_end) * channels);

  for (int p = args.pillar_begin; p < args.pillar_end; ++p) {
    const auto up = static_cast<std::size_t>(p);
    const int count = buffers.pillar_count[up];
    const int cell = buffers.pillar_cell[up];
    const float* points =
        buffers.points.data() + static_cast<std::ptrdiff_t>(p) * grid.max_points_per_pillar * 4;
    const float centre_x = grid.x_min + (static_cast<float>(cell % cols) + 0.5F) * grid.cell;
    const float centre_y = grid.y_min + (static_cast<float>(cell / cols) + 0.5F) * grid.cell;
    float sum[3] = {0.0F, 0.0F, 0.0F};
    for (int k = 0; k < count; ++k) {
      for (int a = 0; a < 3; ++a) sum[a] += points[4 * k + a];
    }
    const float n = static_cast<float>(count);
    const float mean[3] = {sum[0] / n, sum[1] / n, sum[2] / n};
    const float centre[3] = {centre_x, centre_y, centre_z};

    float* out = args.features.data() + up * channels;
    // Every empty slot has the same all-zero features, so one evaluation stands for them all.
    const int slots = count < grid.max_points_per_pillar ? count + 1 : count;
    for (std::size_t c = 0; c < channels; ++c) out[c] = 0.0F;  // the ReLU floor of the maximum
    for (int k = 0; k < slots; ++k) {
      Features f{};
      if (k < count) {
        const float* pt = points + 4 * k;
        for (int a = 0; a < 3; ++a) {
          f[static_cast<std::size_t>(a)] = pt[a];
          f[static_cast<std::size_t>(4 + a)] = pt[a] - mean[a];
          f[static_cast<std::size_t>(7 + a)] = pt[a] - centre[a];
        }
        f[3] = pt[3];
      }
      for (std::size_t c = 0; c < channels; ++c) {
        const float* w = args.weight.data() + c * kPillarFeatures;
        float y = args.bias[c];
        for (std::size_t j = 0; j < kPillarFeatures; ++j) y += w[j] * f[j];
        out[c] = std::max(out[c], y);  // max(relu(y_k)) == max(0, max(y_k))
      }
    }
  }
}

}  // namespace

void fill_pillars(KernelTable& table) noexcept { table.pillar_net = &pillar_net; }

}  // namespace s2d::kernels::reference
