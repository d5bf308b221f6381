// Flow and affine warps (warp.hpp) with Highway, compiled once per target.
//
// Two phases per group of up to kLanes output pixels: the sampling positions, corner
// pointers and bilinear weights are computed with one vector per quantity (lane = pixel),
// then each pixel blends its four corners across all channels a vector at a time. The first
// phase costs a few instructions per pixel; the second streams the channels and is bound by
// memory bandwidth, which is what the benchmark measures it against.

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/warp_simd.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <cstdint>

#include "simd/simd.hpp"
#include "zero_row.hpp"

HWY_BEFORE_NAMESPACE();
namespace s2d::kernels::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::ScalableTag<float>;
using V = hn::Vec<D>;
using DI = hn::RebindToSigned<D>;
constexpr std::size_t kLanes = hn::MaxLanes(D());

// The four corners and weights of one group of pixels.
struct Corners {
  alignas(64) float w[4][kLanes];
  const float* p[4][kLanes];
};

// Blends the corners of `count` pixels into out + i * out_stride, `channels` channels each.
// Whole vectors at vector-aligned addresses are written with non-temporal stores: the
// output (tens of MB) is not read again soon, and bypassing the cache saves the read for
// ownership that an ordinary store of a missed line costs, a third of the traffic.
// kChannels != 0 makes the channel count compile-time, for aligned outputs only (see Blend).
template <std::int64_t kChannels>
HWY_INLINE void BlendWith(const Corners& k, std::size_t count, std::int64_t channels, float* out, std::int64_t out_stride,
                          bool aligned) {
  const D d;
  const auto full = static_cast<std::int64_t>(kLanes);
  const std::int64_t c_end = kChannels != 0 ? kChannels : channels;
  for (std::size_t i = 0; i < count; ++i) {
    const V w0 = hn::Set(d, k.w[0][i]), w1 = hn::Set(d, k.w[1][i]), w2 = hn::Set(d, k.w[2][i]), w3 = hn::Set(d, k.w[3][i]);
    const float *p0 = k.p[0][i], *p1 = k.p[1][i], *p2 = k.p[2][i], *p3 = k.p[3][i];
    float* o = out + static_cast<std::int64_t>(i) * out_stride;
    std::int64_t c = 0;
    HWY_UNROLL(16)
    for (; c + full <= c_end; c += full) {
      V v = hn::Mul(w0, hn::LoadU(d, p0 + c));
      v = hn::MulAdd(w1, hn::LoadU(d, p1 + c), v);
      v = hn::MulAdd(w2, hn::LoadU(d, p2 + c), v);
      v = hn::MulAdd(w3, hn::LoadU(d, p3 + c), v);
      if (kChannels != 0 || aligned) {
        hn::Stream(v, d, o + c);
      } else {
        hn::StoreU(v, d, o + c);
      }
    }
    if (c < c_end) {
      const auto m = hn::FirstN(d, static_cast<std::size_t>(c_end - c));
      V v = hn::Mul(w0, hn::MaskedLoad(m, d, p0 + c));
      v = hn::MulAdd(w1, hn::MaskedLoad(m, d, p1 + c), v);
      v = hn::MulAdd(w2, hn::MaskedLoad(m, d, p2 + c), v);
      v = hn::MulAdd(w3, hn::MaskedLoad(m, d, p3 + c), v);
      hn::BlendedStore(v, m, d, o + c);
    }
  }
}

// 64 channels at aligned addresses (the models' maps) with constant trip counts, so the
// channel loop unrolls and the store needs no test.
HWY_INLINE void Blend(const Corners& k, std::size_t count, std::int64_t channels, float* out, std::int64_t out_stride) {
  const bool aligned = reinterpret_cast<std::uintptr_t>(out) % (kLanes * sizeof(float)) == 0 &&
                       out_stride % static_cast<std::int64_t>(kLanes) == 0;
  if (channels == 64 && aligned) {
    BlendWith<64>(k, count, channels, out, out_stride, aligned);
  } else {
    BlendWith<0>(k, count, channels, out, out_stride, aligned);
  }
}

HWY_INLINE void StoreWeights(D d, V tx, V ty, Corners& k) {
  const V one = hn::Set(d, 1.0F);
  const V ux = hn::Sub(one, tx), uy = hn::Sub(one, ty);
  hn::Store(hn::Mul(ux, uy), d, k.w[0]);
  hn::Store(hn::Mul(tx, uy), d, k.w[1]);
  hn::Store(hn::Mul(ux, ty), d, k.w[2]);
  hn::Store(hn::Mul(tx, ty), d, k.w[3]);
}

// Sampling positions of pixels x0 .. x0 + kLanes - 1 of row y, flow read from `flow`.
HWY_INLINE void FlowPositions(const FlowWarpArgs& a, int y, int x0, std::size_t count, V& sx, V& sy) {
  const D d;
  alignas(64) float fx[kLanes] = {};
  alignas(64) float fy[kLanes] = {};
  if (a.flow.stride(1) == 2 && count == kLanes) {
    V vx, vy;
    hn::LoadInterleaved2(d, &a.flow(y, x0, 0), vx, vy);
    hn::Store(vx, d, fx);
    hn::Store(vy, d, fy);
  } else {
    for (std::size_t i = 0; i < count; ++i) {
      fx[i] = a.flow(y, x0 + static_cast<int>(i), 0);
      fy[i] = a.flow(y, x0 + static_cast<int>(i), 1);
    }
  }
  V vx = hn::Load(d, fx), vy = hn::Load(d, fy);
  // A non-finite flow samples the pixel itself.
  const auto finite = hn::And(hn::IsFinite(vx), hn::IsFinite(vy));
  vx = hn::IfThenElseZero(finite, vx);
  vy = hn::IfThenElseZero(finite, vy);
  sx = hn::Add(hn::Add(hn::Iota(d, 0.0F), hn::Set(d, static_cast<float>(x0))), vx);
  sy = hn::Add(hn::Set(d, static_cast<float>(y)), vy);
}

// Output columns per pass over the rows. With flows of a few cells a group's corners lie in
// the input rows around its own, and DMVFN-sized maps (192 x 576 x 64: 147 KB a row) make
// that window of rows larger than a core's L2; narrower passes keep it there, so each input
// line comes from DRAM once and is then reused from L2 rather than L3. The window budget
// is a third of a 1 MiB L2 (Zen 4/5) for eight rows (flows up to +-3 rows plus the
// bilinear neighbour); measured on the bench's 192 x 576 x 64 case with random flows in
// [-3, 3] on Zen 5: 1.92 ms in one pass, 1.6-1.8 ms at 144-288 columns.
constexpr std::int64_t kFlowWindowBytes = 384 * 1024;
constexpr std::int64_t kFlowWindowRows = 8;

int FlowPassWidth(const FlowWarpArgs& a) {
  const std::int64_t pixel_bytes = std::max<std::int64_t>(a.input.stride(1), 1) * static_cast<std::int64_t>(sizeof(float));
  const std::int64_t width = kFlowWindowBytes / (kFlowWindowRows * pixel_bytes) / static_cast<std::int64_t>(kLanes) *
                             static_cast<std::int64_t>(kLanes);
  return static_cast<int>(std::max<std::int64_t>(width, static_cast<std::int64_t>(kLanes)));
}

void FlowWarp(const FlowWarpArgs& a) noexcept {
  const D d;
  const DI di;
  const auto h = static_cast<int>(a.input.shape(0));
  const auto w = static_cast<int>(a.input.shape(1));
  const std::int64_t channels = a.input.shape(2);
  const V max_x = hn::Set(d, static_cast<float>(w - 1)), max_y = hn::Set(d, static_cast<float>(h - 1));
  const auto last_x = hn::Set(di, w - 1), last_y = hn::Set(di, h - 1);
  const auto one_i = hn::Set(di, 1);
  const auto row_stride = hn::Set(di, static_cast<std::int32_t>(a.input.stride(0)));
  const auto pixel_stride = hn::Set(di, static_cast<std::int32_t>(a.input.stride(1)));
  Corners k;
  alignas(64) std::int32_t offset[4][kLanes];
  const auto warp_group = [&](int y, int x0, std::size_t count) {
    V sx, sy;
    FlowPositions(a, y, x0, count, sx, sy);
    // Border padding: clamp into the image first (PyTorch grid_sample, padding "border").
    sx = hn::Min(hn::Max(sx, hn::Zero(d)), max_x);
    sy = hn::Min(hn::Max(sy, hn::Zero(d)), max_y);
    const auto ix0 = hn::ConvertTo(di, sx);  // truncation = floor for non-negative values
    const auto iy0 = hn::ConvertTo(di, sy);
    const auto ix1 = hn::Min(hn::Add(ix0, one_i), last_x);
    const auto iy1 = hn::Min(hn::Add(iy0, one_i), last_y);
    StoreWeights(d, hn::Sub(sx, hn::ConvertTo(d, ix0)), hn::Sub(sy, hn::ConvertTo(d, iy0)), k);
    const auto r0 = hn::Mul(iy0, row_stride), r1 = hn::Mul(iy1, row_stride);
    const auto c0 = hn::Mul(ix0, pixel_stride), c1 = hn::Mul(ix1, pixel_stride);
    hn::Store(hn::Add(r0, c0), di, offset[0]);
    hn::Store(hn::Add(r0, c1), di, offset[1]);
    hn::Store(hn::Add(r1, c0), di, offset[2]);
    hn::Store(hn::Add(r1, c1), di, offset[3]);
    for (int c = 0; c < 4; ++c) {
      for (std::size_t i = 0; i < count; ++i) k.p[c][i] = a.input.data() + offset[c][i];
    }
    Blend(k, count, channels, &a.output(y, x0, 0), a.output.stride(1));
  };
  const int out_w = static_cast<int>(a.output.shape(1));
  const int pass_width = FlowPassWidth(a);
  for (int x_begin = 0; x_begin < out_w; x_begin += pass_width) {
    const int x_end = std::min(out_w, x_begin + pass_width);
    for (int y = a.row_begin; y < a.row_end; ++y) {
      for (int x0 = x_begin; x0 < x_end; x0 += static_cast<int>(kLanes)) {
        warp_group(y, x0, std::min<std::size_t>(kLanes, static_cast<std::size_t>(x_end - x0)));
      }
    }
  }
}

void AffineWarp(const AffineWarpArgs& a) noexcept {
  const D d;
  const DI di;
  const auto h = static_cast<int>(a.input.shape(0));
  const auto w = static_cast<int>(a.input.shape(1));
  const std::int64_t channels = a.input.shape(2);
  const auto& m = a.matrix;
  const int out_w = static_cast<int>(a.output.shape(1));
  Corners k;
  alignas(64) std::int32_t ix[kLanes], iy[kLanes];
  for (int y = a.row_begin; y < a.row_end; ++y) {
    const float fy = static_cast<float>(y);
    for (int x0 = 0; x0 < out_w; x0 += static_cast<int>(kLanes)) {
      const std::size_t count = std::min<std::size_t>(kLanes, static_cast<std::size_t>(out_w - x0));
      const V px = hn::Add(hn::Iota(d, 0.0F), hn::Set(d, static_cast<float>(x0)));
      V sx = hn::MulAdd(hn::Set(d, m[0]), px, hn::Set(d, m[1] * fy + m[2]));
      V sy = hn::MulAdd(hn::Set(d, m[3]), px, hn::Set(d, m[4] * fy + m[5]));
      // Positions far outside (or not finite) become a corner set that reads zeros only.
      const auto inside = hn::And(hn::And(hn::Gt(sx, hn::Set(d, -1.0F)), hn::Lt(sx, hn::Set(d, static_cast<float>(w)))),
                                  hn::And(hn::Gt(sy, hn::Set(d, -1.0F)), hn::Lt(sy, hn::Set(d, static_cast<float>(h)))));
      sx = hn::IfThenElse(inside, sx, hn::Set(d, -2.0F));
      sy = hn::IfThenElse(inside, sy, hn::Set(d, -2.0F));
      const V fx0 = hn::Floor(sx), fy0 = hn::Floor(sy);
      StoreWeights(d, hn::Sub(sx, fx0), hn::Sub(sy, fy0), k);
      hn::Store(hn::ConvertTo(di, fx0), di, ix);
      hn::Store(hn::ConvertTo(di, fy0), di, iy);
      for (std::size_t i = 0; i < count; ++i) {
        for (int c = 0; c < 4; ++c) {
          const int cx = ix[i] + (c & 1), cy = iy[i] + (c >> 1);
          k.p[c][i] = cx >= 0 && cx < w && cy >= 0 && cy < h ? &a.input(cy, cx, 0) : kZeroRow;
        }
      }
      Blend(k, count, channels, &a.output(y, x0, 0), a.output.stride(1));
    }
  }
}

void FillWarp(KernelTable* table) {
  table->flow_warp = &FlowWarp;
  table->affine_warp = &AffineWarp;
}

// NOLINTNEXTLINE(google-readability-namespace-comments)
}  // namespace HWY_NAMESPACE
}  // namespace s2d::kernels::simd
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace s2d::kernels::simd {
HWY_EXPORT(FillWarp);
void fill_warp(KernelTable& table) noexcept { HWY_DYNAMIC_DISPATCH(FillWarp)(&table); }
}  // namespace s2d::kernels::simd
#endif
