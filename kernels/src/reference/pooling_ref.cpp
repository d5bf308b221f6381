#include <algorithm>
#include <cmath>
#include <limits>

#include "reference.hpp"

namespace s2d::kernels::reference {

namespace {

void pool(const PoolArgs& a) noexcept {
  const auto h = static_cast<int>(a.input.shape(0));
  const auto w = static_cast<int>(a.input.shape(1));
  const std::int64_t channels = a.input.shape(2);
  const float divisor = static_cast<float>(a.kernel * a.kernel);  // count_include_pad
  for (int oy = a.row_begin; oy < a.row_end; ++oy) {
    for (int ox = 0; ox < static_cast<int>(a.output.shape(1)); ++ox) {
      float* out = &a.output(oy, ox, 0);
      for (std::int64_t c = 0; c < channels; ++c) {
        float acc = a.kind == PoolKind::kMax ? -std::numeric_limits<float>::infinity() : 0.0F;
        for (int ky = 0; ky < a.kernel; ++ky) {
          for (int kx = 0; kx < a.kernel; ++kx) {
            const int iy = oy * a.stride - a.padding + ky;
            const int ix = ox * a.stride - a.padding + kx;
            if (iy < 0 || iy >= h || ix < 0 || ix >= w) continue;  // padding: ignored by max, zero for average
            const float v = a.input(iy, ix, c);
            acc = a.kind == PoolKind::kMax ? std::max(acc, v) : acc + v;
          }
        }
        out[c] = a.kind == PoolKind::kMax ? acc : acc / divisor;
      }
    }
  }
}

// PyTorch's area_pixel_compute_source_index for the linear modes.
float source_index(int dst, int in_size, int out_size, bool align_corners) noexcept {
  if (align_corners) {
    return out_size > 1 ? static_cast<float>(dst) * static_cast<float>(in_size - 1) / static_cast<float>(out_size - 1) : 0.0F;
  }
  const float scale = static_cast<float>(in_size) / static_cast<float>(out_size);
  return std::max(0.0F, (static_cast<float>(dst) + 0.5F) * scale - 0.5F);
}

void resize(const ResizeArgs& a) noexcept {
  const auto h = static_cast<int>(a.input.shape(0));
  const auto w = static_cast<int>(a.input.shape(1));
  const auto out_h = static_cast<int>(a.output.shape(0));
  const auto out_w = static_cast<int>(a.output.shape(1));
  const std::int64_t channels = a.input.shape(2);
  for (int oy = a.row_begin; oy < a.row_end; ++oy) {
    const float sy = source_index(oy, h, out_h, a.align_corners);
    const int y0 = std::min(static_cast<int>(sy), h - 1);
    const int y1 = std::min(y0 + 1, h - 1);
    const float ty = sy - static_cast<float>(y0);
    for (int ox = 0; ox < out_w; ++ox) {
      const float sx = source_index(ox, w, out_w, a.align_corners);
      const int x0 = std::min(static_cast<int>(sx), w - 1);
      const int x1 = std::min(x0 + 1, w - 1);
      const float tx = sx - static_cast<float>(x0);
      float* out = &a.output(oy, ox, 0);
      for (std::int64_t c = 0; c < channels; ++c) {
        const float top = (1 - tx) * a.input(y0, x0, c) + tx * a.input(y0, x1, c);
        const float bottom = (1 - tx) * a.input(y1, x0, c) + tx * a.input(y1, x1, c);
        out[c] = (1 - ty) * top + ty * bottom;
      }
    }
  }
}

}  // namespace

void fill_pooling(KernelTable& table) noexcept {
  table.pool = &pool;
  table.resize = &resize;
}

}  // namespace s2d::kernels::reference
