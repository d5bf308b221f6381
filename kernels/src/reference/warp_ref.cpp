#include <algorithm>
#include <cmath>

#include "reference.hpp"

namespace s2d::kernels::reference {

namespace {

// Bilinear blend of four pixels' channels; `weights` for (y0 x0, y0 x1, y1 x0, y1 x1).
void blend(const float* p00, const float* p01, const float* p10, const float* p11, const float (&w)[4], float* out,
           std::int64_t channels) noexcept {
  for (std::int64_t c = 0; c < channels; ++c) out[c] = w[0] * p00[c] + w[1] * p01[c] + w[2] * p10[c] + w[3] * p11[c];
}

void flow_warp(const FlowWarpArgs& a) noexcept {
  const auto h = static_cast<int>(a.input.shape(0));
  const auto w = static_cast<int>(a.input.shape(1));
  const std::int64_t channels = a.input.shape(2);
  for (int y = a.row_begin; y < a.row_end; ++y) {
    for (int x = 0; x < static_cast<int>(a.output.shape(1)); ++x) {
      float fx = a.flow(y, x, 0);
      float fy = a.flow(y, x, 1);
      if (!std::isfinite(fx) || !std::isfinite(fy)) fx = fy = 0.0F;
      // Border padding: clamp the position into the image, then interpolate.
      const float sx = std::clamp(static_cast<float>(x) + fx, 0.0F, static_cast<float>(w - 1));
      const float sy = std::clamp(static_cast<float>(y) + fy, 0.0F, static_cast<float>(h - 1));
      const int x0 = static_cast<int>(sx);
      const int y0 = static_cast<int>(sy);
      const int x1 = std::min(x0 + 1, w - 1);
      const int y1 = std::min(y0 + 1, h - 1);
      const float tx = sx - static_cast<float>(x0);
      const float ty = sy - static_cast<float>(y0);
      const float weights[4] = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
      blend(&a.input(y0, x0, 0), &a.input(y0, x1, 0), &a.input(y1, x0, 0), &a.input(y1, x1, 0), weights,
            &a.output(y, x, 0), channels);
    }
  }
}

void affine_warp(const AffineWarpArgs& a) noexcept {
  const auto h = static_cast<int>(a.input.shape(0));
  const auto w = static_cast<int>(a.input.shape(1));
  const std::int64_t channels = a.input.shape(2);
  const auto& m = a.matrix;
  const auto pixel = [&](int yy, int xx) -> const float* {
    return yy >= 0 && yy < h && xx >= 0 && xx < w ? &a.input(yy, xx, 0) : nullptr;  // zero padding
  };
  for (int y = a.row_begin; y < a.row_end; ++y) {
    for (int x = 0; x < static_cast<int>(a.output.shape(1)); ++x) {
      const float sx = m[0] * static_cast<float>(x) + m[1] * static_cast<float>(y) + m[2];
      const float sy = m[3] * static_cast<float>(x) + m[4] * static_cast<float>(y) + m[5];
      float* out = &a.output(y, x, 0);
      if (!std::isfinite(sx) || !std::isfinite(sy) || sx <= -1.0F || sy <= -1.0F || sx >= static_cast<float>(w) ||
          sy >= static_cast<float>(h)) {
        for (std::int64_t c = 0; c < channels; ++c) out[c] = 0.0F;
        continue;
      }
      const int x0 = static_cast<int>(std::floor(sx));
      const int y0 = static_cast<int>(std::floor(sy));
      const float tx = sx - static_cast<float>(x0);
      const float ty = sy - static_cast<float>(y0);
      const float weights[4] = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
      const float* corners[4] = {pixel(y0, x0), pixel(y0, x0 + 1), pixel(y0 + 1, x0), pixel(y0 + 1, x0 + 1)};
      for (std::int64_t c = 0; c < channels; ++c) {
        float v = 0.0F;
        for (int k = 0; k < 4; ++k) v += corners[k] != nullptr ? weights[k] * corners[k][c] : 0.0F;
        out[c] = v;
      }
    }
  }
}

}  // namespace

void fill_warp(KernelTable& table) noexcept {
  table.flow_warp = &flow_warp;
  table.affine_warp = &affine_warp;
}

}  // namespace s2d::kernels::reference
