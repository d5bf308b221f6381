// The tap-list convolution (conv.hpp) with Highway, compiled once per target.
//
// Register blocking: a tile is kPixels output pixels of one row times kBlocks blocks of 16
// output channels, all accumulators in registers. For each tap and input channel the tile
// loads the weights of its output channels once (contiguous in the packed layout) and
// broadcasts one input value per pixel, so every loaded weight feeds kPixels FMAs and every
// broadcast feeds kBlocks * 16 / lanes FMAs. Pixels whose tap falls outside the source read
// a row of zeros instead of branching in the inner loop.

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/conv_simd.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>

#include "simd/simd.hpp"
#include "simd/simd_math-inl.h"
#include "zero_row.hpp"

HWY_BEFORE_NAMESPACE();
namespace s2d::kernels::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::ScalableTag<float>;
using V = hn::Vec<D>;

constexpr int kLanes = static_cast<int>(hn::MaxLanes(D()));
constexpr int kVectorsPerBlock = kConvBlock / kLanes;

// Tile shape per target, bounded by the vector registers: 32 on AVX-512 and NEON, 16 on AVX2.
#if HWY_TARGET == HWY_AVX3
constexpr int kPixels = 6;
constexpr int kMaxBlocks = 4;  // 6 pixels x 4 vectors: 24 accumulators
#elif HWY_TARGET == HWY_AVX2
constexpr int kPixels = 3;
constexpr int kMaxBlocks = 2;  // 3 pixels x 4 vectors: 12 accumulators
#else
constexpr int kPixels = 6;
constexpr int kMaxBlocks = 1;  // 6 pixels x 4 vectors (16 channels of 4 lanes): 24
#endif

HWY_INLINE V Activate(D d, V v, Activation a, V slope) {
  switch (a) {
    case Activation::kNone: return v;
    case Activation::kRelu: return hn::Max(v, hn::Zero(d));
    case Activation::kPrelu: return hn::IfThenElse(hn::Gt(v, hn::Zero(d)), v, hn::Mul(v, slope));
    case Activation::kSigmoid: return Sigmoid(d, v);
  }
  return v;
}

template <int kBlocks>
HWY_INLINE void Tile(const ConvArgs& args, int oy, int ox0, int pixels, int b0) {
  const D d;
  constexpr int kVectors = kBlocks * kVectorsPerBlock;
  const PackedConv& plan = *args.plan;
  const std::int64_t block_floats = plan.block_floats();

  V acc[static_cast<std::size_t>(kPixels)][static_cast<std::size_t>(kVectors)];
  for (int v = 0; v < kVectors; ++v) {
    const V bias = hn::Load(d, plan.bias.data() + b0 * kConvBlock + v * kLanes);
    for (int p = 0; p < kPixels; ++p) acc[p][v] = bias;
  }

  for (int t = 0; t < plan.tap_count; ++t) {
    const ConvTap tap = plan.taps[static_cast<std::size_t>(t)];
    const ConstHwc& src = args.sources[tap.source];
    const int iy = oy * plan.stride + tap.dy;
    if (iy < 0 || iy >= src.shape(0)) continue;
    const float* pixel[kPixels];
    for (int p = 0; p < kPixels; ++p) {
      const int ix = (ox0 + p) * plan.stride + tap.dx;
      const bool inside = p < pixels && ix >= 0 && ix < src.shape(1);
      pixel[p] = inside ? src.data() + iy * src.stride(0) + ix * src.stride(1) : kZeroRow;
    }
    const float* w = plan.weights.data() + b0 * block_floats + plan.tap_offset[static_cast<std::size_t>(t)];
    const int channels = plan.source_channels[tap.source];
    for (int ci = 0; ci < channels; ++ci) {
      V wv[static_cast<std::size_t>(kVectors)];
      for (int b = 0; b < kBlocks; ++b) {
        for (int j = 0; j < kVectorsPerBlock; ++j) {
          wv[b * kVectorsPerBlock + j] = hn::Load(d, w + b * block_floats + ci * kConvBlock + j * kLanes);
        }
      }
      for (int p = 0; p < kPixels; ++p) {
        const V x = hn::Set(d, pixel[p][ci]);
        for (int v = 0; v < kVectors; ++v) acc[p][v] = hn::MulAdd(x, wv[v], acc[p][v]);
      }
    }
  }

  for (int v = 0; v < kVectors; ++v) {
    const int channel = b0 * kConvBlock + v * kLanes;
    if (channel >= plan.out_channels) break;
    const V slope = plan.slopes.empty() ? hn::Zero(d) : hn::Load(d, plan.slopes.data() + channel);
    const int valid = plan.out_channels - channel;
    for (int p = 0; p < pixels; ++p) {
      float* out = args.output.data() + oy * args.output.stride(0) + (ox0 + p) * args.output.stride(1) + channel;
      const V y = Activate(d, acc[p][v], plan.activation, slope);
      if (valid >= kLanes) {
        hn::StoreU(y, d, out);
      } else {
        hn::BlendedStore(y, hn::FirstN(d, static_cast<std::size_t>(valid)), d, out);
      }
    }
  }
}

void Conv(const ConvArgs& args) noexcept {
  const PackedConv& plan = *args.plan;
  const int width = static_cast<int>(args.output.shape(1));
  for (int oy = args.row_begin; oy < args.row_end; ++oy) {
    for (int b0 = 0; b0 < plan.blocks(); b0 += kMaxBlocks) {
      const int blocks = std::min(kMaxBlocks, plan.blocks() - b0);
      for (int ox0 = 0; ox0 < width; ox0 += kPixels) {
        const int pixels = std::min(kPixels, width - ox0);
        switch (blocks) {
          case 1: Tile<1>(args, oy, ox0, pixels, b0); break;
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX2
          case 2: Tile<2>(args, oy, ox0, pixels, b0); break;
#endif
#if HWY_TARGET == HWY_AVX3
          case 3: Tile<3>(args, oy, ox0, pixels, b0); break;
          case 4: Tile<4>(args, oy, ox0, pixels, b0); break;
#endif
          default: break;
        }
      }
    }
  }
}

void FillConv(KernelTable* table) { table->conv = &Conv; }

// NOLINTNEXTLINE(google-readability-namespace-comments)
}  // namespace HWY_NAMESPACE
}  // namespace s2d::kernels::simd
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace s2d::kernels::simd {
HWY_EXPORT(FillConv);
void fill_conv(KernelTable& table) noexcept { HWY_DYNAMIC_DISPATCH(FillConv)(&table); }
}  // namespace s2d::kernels::simd
#endif
