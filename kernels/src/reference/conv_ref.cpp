#include <algorithm>
#include <cmath>

#include "reference.hpp"

namespace s2d::kernels::reference {

namespace {

float activate(float v, Activation a, float slope) noexcept {
  switch (a) {
    case Activation::kNone: return v;
    case Activation::kRelu: return v > 0.0F ? v : 0.0F;
    case Activation::kPrelu: return v > 0.0F ? v : v * slope;
    case Activation::kSigmoid: return 1.0F / (1.0F + std::exp(-v));
  }
  return v;
}

void conv(const ConvArgs& args) noexcept {
  const PackedConv& plan = *args.plan;
  const std::int64_t block_floats = plan.block_floats();
  const int out_w = static_cast<int>(args.output.shape(1));
  for (int oy = args.row_begin; oy < args.row_end; ++oy) {
    for (int ox = 0; ox < out_w; ++ox) {
      float* out = &args.output(oy, ox, 0);
      for (int b = 0; b < plan.blocks(); ++b) {
        float acc[kConvBlock];
        for (int l = 0; l < kConvBlock; ++l) acc[l] = plan.bias[static_cast<std::size_t>(b * kConvBlock + l)];
        const float* block = plan.weights.data() + b * block_floats;
        for (int t = 0; t < plan.tap_count; ++t) {
          const ConvTap tap = plan.taps[static_cast<std::size_t>(t)];
          const ConstHwc& src = args.sources[tap.source];
          const int iy = oy * plan.stride + tap.dy;
          const int ix = ox * plan.stride + tap.dx;
          if (iy < 0 || iy >= src.shape(0) || ix < 0 || ix >= src.shape(1)) continue;  // zero padding
          const float* pixel = &src(iy, ix, 0);
          const float* w = block + plan.tap_offset[static_cast<std::size_t>(t)];
          for (int ci = 0; ci < plan.source_channels[tap.source]; ++ci) {
            for (int l = 0; l < kConvBlock; ++l) acc[l] += pixel[ci] * w[ci * kConvBlock + l];
          }
        }
        const int valid = std::min(kConvBlock, plan.out_channels - b * kConvBlock);
        for (int l = 0; l < valid; ++l) {
          const int co = b * kConvBlock + l;
          const float slope = plan.slopes.empty() ? 0.0F : plan.slopes[static_cast<std::size_t>(co)];
          out[co] = activate(acc[l], plan.activation, slope);
        }
      }
    }
  }
}

}  // namespace

void fill_conv(KernelTable& table) noexcept { table.conv = &conv; }

}  // namespace s2d::kernels::reference
