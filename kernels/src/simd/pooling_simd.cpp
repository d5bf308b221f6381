// Pooling and bilinear resizing (pooling.hpp) with Highway: per output pixel, a vector at a
// time across the channels.

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/pooling_simd.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <limits>

#include "simd/simd.hpp"

HWY_BEFORE_NAMESPACE();
namespace s2d::kernels::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::ScalableTag<float>;
using V = hn::Vec<D>;
constexpr std::int64_t kLanes = static_cast<std::int64_t>(hn::MaxLanes(D()));

// Applies `op(acc, load)` over the channels of `count` input pixels into `out`.
template <class Combine, class Finish>
HWY_INLINE void ReduceChannels(const float* const* pixels, int count, std::int64_t channels, float* out, V init,
                               Combine combine, Finish finish) {
  const D d;
  std::int64_t c = 0;
  for (; c + kLanes <= channels; c += kLanes) {
    V acc = init;
    for (int i = 0; i < count; ++i) acc = combine(acc, hn::LoadU(d, pixels[i] + c));
    hn::StoreU(finish(acc), d, out + c);
  }
  if (c < channels) {
    const auto m = hn::FirstN(d, static_cast<std::size_t>(channels - c));
    V acc = init;
    for (int i = 0; i < count; ++i) acc = combine(acc, hn::MaskedLoad(m, d, pixels[i] + c));
    hn::BlendedStore(finish(acc), m, d, out + c);
  }
}

void Pool(const PoolArgs& a) noexcept {
  const D d;
  const auto h = static_cast<int>(a.input.shape(0));
  const auto w = static_cast<int>(a.input.shape(1));
  const std::int64_t channels = a.input.shape(2);
  const V inv = hn::Set(d, 1.0F / static_cast<float>(a.kernel * a.kernel));  // count_include_pad
  const float* pixels[64];
  const int max_taps = std::min(a.kernel * a.kernel, 64);
  for (int oy = a.row_begin; oy < a.row_end; ++oy) {
    for (int ox = 0; ox < static_cast<int>(a.output.shape(1)); ++ox) {
      int count = 0;
      for (int ky = 0; ky < a.kernel; ++ky) {
        for (int kx = 0; kx < a.kernel && count < max_taps; ++kx) {
          const int iy = oy * a.stride - a.padding + ky;
          const int ix = ox * a.stride - a.padding + kx;
          if (iy >= 0 && iy < h && ix >= 0 && ix < w) pixels[count++] = &a.input(iy, ix, 0);
        }
      }
      float* out = &a.output(oy, ox, 0);
      if (a.kind == PoolKind::kMax) {
        ReduceChannels(pixels, count, channels, out, hn::Set(d, -std::numeric_limits<float>::infinity()),
                       [](V acc, V v) { return hn::Max(acc, v); }, [](V acc) { return acc; });
      } else {
        ReduceChannels(pixels, count, channels, out, hn::Zero(d), [](V acc, V v) { return hn::Add(acc, v); },
                       [inv](V acc) { return hn::Mul(acc, inv); });
      }
    }
  }
}

HWY_INLINE float SourceIndex(int dst, int in_size, int out_size, bool align_corners) {
  if (align_corners) {
    return out_size > 1 ? static_cast<float>(dst) * static_cast<float>(in_size - 1) / static_cast<float>(out_size - 1) : 0.0F;
  }
  const float scale = static_cast<float>(in_size) / static_cast<float>(out_size);
  return std::max(0.0F, (static_cast<float>(dst) + 0.5F) * scale - 0.5F);
}

void Resize(const ResizeArgs& a) noexcept {
  const D d;
  const auto h = static_cast<int>(a.input.shape(0));
  const auto w = static_cast<int>(a.input.shape(1));
  const auto out_h = static_cast<int>(a.output.shape(0));
  const auto out_w = static_cast<int>(a.output.shape(1));
  const std::int64_t channels = a.input.shape(2);
  for (int oy = a.row_begin; oy < a.row_end; ++oy) {
    const float sy = SourceIndex(oy, h, out_h, a.align_corners);
    const int y0 = std::min(static_cast<int>(sy), h - 1);
    const int y1 = std::min(y0 + 1, h - 1);
    const V ty = hn::Set(d, sy - static_cast<float>(y0));
    const V uy = hn::Set(d, 1.0F - (sy - static_cast<float>(y0)));
    for (int ox = 0; ox < out_w; ++ox) {
      const float sx = SourceIndex(ox, w, out_w, a.align_corners);
      const int x0 = std::min(static_cast<int>(sx), w - 1);
      const int x1 = std::min(x0 + 1, w - 1);
      const V tx = hn::Set(d, sx - static_cast<float>(x0));
      const V ux = hn::Set(d, 1.0F - (sx - static_cast<float>(x0)));
      const float *p00 = &a.input(y0, x0, 0), *p01 = &a.input(y0, x1, 0), *p10 = &a.input(y1, x0, 0),
                  *p11 = &a.input(y1, x1, 0);
      float* out = &a.output(oy, ox, 0);
      // Weights form along x, then y, as PyTorch's upsample_bilinear2d computes it.
      const auto blend = [&](V v00, V v01, V v10, V v11) {
        const V top = hn::MulAdd(tx, v01, hn::Mul(ux, v00));
        const V bottom = hn::MulAdd(tx, v11, hn::Mul(ux, v10));
        return hn::MulAdd(ty, bottom, hn::Mul(uy, top));
      };
      std::int64_t c = 0;
      for (; c + kLanes <= channels; c += kLanes) {
        hn::StoreU(blend(hn::LoadU(d, p00 + c), hn::LoadU(d, p01 + c), hn::LoadU(d, p10 + c), hn::LoadU(d, p11 + c)), d,
                   out + c);
      }
      if (c < channels) {
        const auto m = hn::FirstN(d, static_cast<std::size_t>(channels - c));
        hn::BlendedStore(blend(hn::MaskedLoad(m, d, p00 + c), hn::MaskedLoad(m, d, p01 + c), hn::MaskedLoad(m, d, p10 + c),
                               hn::MaskedLoad(m, d, p11 + c)),
                         m, d, out + c);
      }
    }
  }
}

void FillPooling(KernelTable* table) {
  table->pool = &Pool;
  table->resize = &Resize;
}

// NOLINTNEXTLINE(google-readability-namespace-comments)
}  // namespace HWY_NAMESPACE
}  // namespace s2d::kernels::simd
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace s2d::kernels::simd {
HWY_EXPORT(FillPooling);
void fill_pooling(KernelTable& table) noexcept { HWY_DYNAMIC_DISPATCH(FillPooling)(&table); }
}  // namespace s2d::kernels::simd
#endif
