// Confidence maps with Highway, compiled once per target. All three kernels are bound by
// memory traffic; the vector code keeps them at one pass over their input:
//  - channel max + sigmoid deinterleaves the three class logits of a vector of cells with
//    one interleaved load and computes one sigmoid per cell;
//  - the Gaussian works on column tiles of a ring of zero-padded input rows, so every input
//    row is gathered once per tile and the taps are unaligned loads with no bounds checks
//    (the padding is the zero padding); four output rows at a time share the loads;
//  - the sigmoid runs over the longest contiguous stretch the views allow.

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/confidence_simd.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "simd/simd.hpp"
#include "simd/simd_math-inl.h"

HWY_BEFORE_NAMESPACE();
namespace s2d::kernels::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::ScalableTag<float>;
using V = hn::Vec<D>;

constexpr std::size_t kMaxLanes = hn::MaxLanes(D());

// The channel maximum of `count` cells from x0 on, NaN for a cell with a NaN logit.
HWY_INLINE void GatherMax(const ConstHwc& in, std::int64_t y, std::int64_t x0, std::size_t count, float* out) {
  for (std::size_t k = 0; k < count; ++k) {
    float best = -std::numeric_limits<float>::infinity();
    bool nan = false;
    for (std::int64_t c = 0; c < in.shape(2); ++c) {
      const float v = in(y, x0 + static_cast<std::int64_t>(k), c);
      nan = nan || std::isnan(v);
      best = v > best ? v : best;
    }
    out[k] = nan ? std::numeric_limits<float>::quiet_NaN() : best;
  }
}

void ChannelMaxSigmoid(const ChannelMaxSigmoidArgs& args) noexcept {
  const D d;
  const ConstHwc& in = args.logits;
  const std::int64_t width = in.shape(1);
  const bool interleaved3 = in.shape(2) == 3 && in.stride(1) == 3 && in.stride(2) == 1;
  const bool out_flat = args.out.stride(1) == 1;
  const auto lanes = static_cast<std::int64_t>(hn::Lanes(d));
  HWY_ALIGN float buffer[kMaxLanes] = {};
  for (std::int64_t y = 0; y < in.shape(0); ++y) {
    const float* row = in.data() + y * in.stride(0);
    float* out_row = args.out.data() + y * args.out.stride(0);
    for (std::int64_t x0 = 0; x0 < width; x0 += lanes) {
      const auto count = static_cast<std::size_t>(std::min(lanes, width - x0));
      const bool full = count == hn::Lanes(d);
      V s;
      if (full && interleaved3) {
        V a, b, c;
        hn::LoadInterleaved3(d, row + 3 * x0, a, b, c);
        // Max does not promise to propagate NaN, so the NaN cells are marked separately.
        const auto nan = hn::Or(hn::IsNaN(a), hn::Or(hn::IsNaN(b), hn::IsNaN(c)));
        s = Sigmoid(d, hn::Max(hn::Max(a, b), c));
        s = hn::IfThenElse(nan, hn::Set(d, std::numeric_limits<float>::quiet_NaN()), s);
      } else {
        GatherMax(in, y, x0, count, buffer);
        s = Sigmoid(d, hn::Load(d, buffer));
      }
      if (full && out_flat) {
        hn::StoreU(s, d, out_row + x0);
        continue;
      }
      hn::Store(s, d, buffer);
      for (std::size_t k = 0; k < count; ++k) out_row[(x0 + static_cast<std::int64_t>(k)) * args.out.stride(1)] = buffer[k];
    }
  }
}

constexpr int kHalf = kGaussianSize / 2;
constexpr std::int64_t kTile = 256;   // output columns per tile: the ring stays in L1
constexpr int kRowsPerStep = 4;       // output rows computed together
constexpr int kRingRows = 8;          // >= kRowsPerStep + 2 kHalf, a power of two
constexpr std::size_t kRowFloats = static_cast<std::size_t>(kTile) + 2 * kHalf + kMaxLanes;

// Zero-padded copies of the input rows a step reads, for one column tile, and a row of
// zeros that stands for the rows outside the map.
struct RowRing {
  HWY_ALIGN float rows[kRingRows + 1][kRowFloats] = {};

  float* slot(std::int64_t r) noexcept { return rows[static_cast<std::size_t>((r + kRingRows) % kRingRows)]; }
  const float* row(std::int64_t r, std::int64_t height) noexcept { return r < 0 || r >= height ? rows[kRingRows] : slot(r); }

  // Columns [x0 - 2, x0 + count + 2) of input row r, zeros outside the map.
  void load(const ConstHwc& in, std::int64_t r, std::int64_t x0, std::int64_t count) noexcept {
    float* dst = slot(r);
    const std::int64_t first = x0 - kHalf;  // the map column of dst[0]
    const std::int64_t end = first + count + 2 * kHalf;
    const std::int64_t lo = std::max<std::int64_t>(first, 0);
    const std::int64_t hi = std::min(end, in.shape(1));
    std::fill(dst, dst + (lo - first), 0.0F);
    const float* src = in.data() + r * in.stride(0);
    if (in.stride(1) == 1) {
      std::copy(src + lo, src + hi, dst + (lo - first));
    } else {
      for (std::int64_t x = lo; x < hi; ++x) dst[x - first] = src[x * in.stride(1)];
    }
    std::fill(dst + (hi - first), dst + (end - first), 0.0F);
  }
};

// Output rows [y0, y0 + kRows) of one tile: each loaded input vector (row y0 - 2 + i, shift
// dx) feeds the FMAs of every output row it reaches, so a full step does 8 x 5 loads for
// 4 x 25 FMAs instead of 25 loads per output vector. All loop bounds are compile-time, so
// the accumulators stay in registers.
template <int kRows>
HWY_INLINE void GaussianRows(D d, RowRing& ring, const V* taps, std::int64_t height, std::int64_t y0, std::int64_t count,
                             float* out, std::int64_t out_row_stride, std::int64_t out_pixel_stride) {
  constexpr int kInputs = kRows + 2 * kHalf;
  const float* in[static_cast<std::size_t>(kInputs)];
  for (int i = 0; i < kInputs; ++i) in[i] = ring.row(y0 - kHalf + i, height);
  const auto lanes = static_cast<std::int64_t>(hn::Lanes(d));
  HWY_ALIGN float spill[kMaxLanes];
  for (std::int64_t o = 0; o < count; o += lanes) {
    V acc[static_cast<std::size_t>(kRows)];
    for (V& a : acc) a = hn::Zero(d);
    // Fully unrolled (GCC would not on its own), so acc[j] is a register, not the stack.
#pragma GCC unroll 8
    for (int i = 0; i < kInputs; ++i) {
#pragma GCC unroll 5
      for (int dx = 0; dx < kGaussianSize; ++dx) {
        const V v = hn::LoadU(d, in[i] + o + dx);
#pragma GCC unroll 4
        for (int j = 0; j < kRows; ++j) {
          const int ky = i - j;  // kernel row: input row y0 - 2 + i for output row y0 + j
          if (ky >= 0 && ky < kGaussianSize) acc[j] = hn::MulAdd(taps[ky * kGaussianSize + dx], v, acc[j]);
        }
      }
    }
    for (int j = 0; j < kRows; ++j) {
      float* row = out + (y0 + j) * out_row_stride;
      if (out_pixel_stride == 1 && o + lanes <= count) {
        hn::StoreU(acc[j], d, row + o);
        continue;
      }
      hn::Store(acc[j], d, spill);
      for (std::int64_t l = 0; l < lanes && o + l < count; ++l) row[(o + l) * out_pixel_stride] = spill[static_cast<std::size_t>(l)];
    }
  }
}

void Gaussian5(const Gaussian5Args& args) noexcept {
  const D d;
  const ConstHwc& in = args.in;
  const std::int64_t height = in.shape(0);
  const std::int64_t width = in.shape(1);
  const std::int64_t row_begin = std::max<std::int64_t>(args.row_begin, 0);
  const std::int64_t row_end = args.row_end < 0 ? height : std::min<std::int64_t>(args.row_end, height);
  V taps[kGaussianSize * kGaussianSize];
  for (std::size_t t = 0; t < std::size(taps); ++t) taps[t] = hn::Set(d, (*args.kernel)[t]);
  RowRing ring;
  const std::int64_t rs = args.out.stride(0), ps = args.out.stride(1);
  for (std::int64_t x0 = 0; x0 < width; x0 += kTile) {
    const std::int64_t count = std::min(kTile, width - x0);
    float* out = args.out.data() + x0 * ps;
    std::int64_t loaded = std::max<std::int64_t>(row_begin - kHalf, 0);  // rows below this are in the ring
    for (std::int64_t y0 = row_begin; y0 < row_end; y0 += kRowsPerStep) {
      const auto rows = std::min<std::int64_t>(kRowsPerStep, row_end - y0);
      for (; loaded < std::min<std::int64_t>(y0 + rows + kHalf, height); ++loaded) ring.load(in, loaded, x0, count);
      switch (rows) {
        case 4: GaussianRows<4>(d, ring, taps, height, y0, count, out, rs, ps); break;
        case 3: GaussianRows<3>(d, ring, taps, height, y0, count, out, rs, ps); break;
        case 2: GaussianRows<2>(d, ring, taps, height, y0, count, out, rs, ps); break;
        default: GaussianRows<1>(d, ring, taps, height, y0, count, out, rs, ps); break;
      }
    }
  }
}

// Elementwise: the whole map when both views are gap-free, else row by row, else pixel by
// pixel (channel stride 1), else element by element.
void SigmoidMap(const SigmoidArgs& args) noexcept {
  const D d;
  const auto op = [d](V v) { return Sigmoid(d, v); };
  const ConstHwc& in = args.in;
  const Hwc& out = args.out;
  if (in.is_contiguous() && out.is_contiguous()) {
    MapRun(d, in.data(), out.data(), static_cast<std::size_t>(in.size()), op);
    return;
  }
  const std::int64_t channels = in.shape(2);
  const bool pixels_contiguous = in.stride(2) == 1 && out.stride(2) == 1;
  const bool rows_contiguous = pixels_contiguous && in.stride(1) == channels && out.stride(1) == channels;
  for (std::int64_t y = 0; y < in.shape(0); ++y) {
    if (rows_contiguous) {
      MapRun(d, in.data() + y * in.stride(0), out.data() + y * out.stride(0),
             static_cast<std::size_t>(in.shape(1) * channels), op);
      continue;
    }
    for (std::int64_t x = 0; x < in.shape(1); ++x) {
      if (pixels_contiguous) {
        MapRun(d, &in(y, x, 0), &out(y, x, 0), static_cast<std::size_t>(channels), op);
        continue;
      }
      for (std::int64_t c = 0; c < channels; ++c) MapRun(d, &in(y, x, c), &out(y, x, c), 1, op);
    }
  }
}

void FillConfidence(KernelTable* table) {
  table->channel_max_sigmoid = &ChannelMaxSigmoid;
  table->gaussian5 = &Gaussian5;
  table->sigmoid = &SigmoidMap;
}

// NOLINTNEXTLINE(google-readability-namespace-comments)
}  // namespace HWY_NAMESPACE
}  // namespace s2d::kernels::simd
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace s2d::kernels::simd {
HWY_EXPORT(FillConfidence);
void fill_confidence(KernelTable& table) noexcept { HWY_DYNAMIC_DISPATCH(FillConfidence)(&table); }
}  // namespace s2d::kernels::simd
#endif
