// Confidence maps, plainly: per-cell loops with bounds checks for the zero padding.

#include <algorithm>
#include <cmath>
#include <limits>

#include "reference.hpp"
#include "scalar_math.hpp"

namespace s2d::kernels::reference {

namespace {

void channel_max_sigmoid(const ChannelMaxSigmoidArgs& args) noexcept {
  const ConstHwc& in = args.logits;
  for (std::int64_t y = 0; y < in.shape(0); ++y) {
    for (std::int64_t x = 0; x < in.shape(1); ++x) {
      float best = -std::numeric_limits<float>::infinity();
      bool nan = false;
      for (std::int64_t c = 0; c < in.shape(2); ++c) {
        const float v = in(y, x, c);
        nan = nan || std::isnan(v);
        best = v > best ? v : best;
      }
      // The sigmoid is monotone, so the maximum of the sigmoids is the sigmoid of the
      // maximum: one exp per cell instead of one per class.
      args.out(y, x, 0) = nan ? std::numeric_limits<float>::quiet_NaN() : detail::sigmoid(best);
    }
  }
}

void gaussian5(const Gaussian5Args& args) noexcept {
  const ConstHwc& in = args.in;
  const GaussianKernel& k = *args.kernel;
  const std::int64_t h = in.shape(0);
  const std::int64_t w = in.shape(1);
  const std::int64_t row_begin = std::max<std::int64_t>(args.row_begin, 0);
  const std::int64_t row_end = args.row_end < 0 ? h : std::min<std::int64_t>(args.row_end, h);
  constexpr int kHalf = kGaussianSize / 2;
  for (std::int64_t y = row_begin; y < row_end; ++y) {
    for (std::int64_t x = 0; x < w; ++x) {
      float acc = 0.0F;
      for (int dy = -kHalf; dy <= kHalf; ++dy) {
        const std::int64_t iy = y + dy;
        if (iy < 0 || iy >= h) continue;
        for (int dx = -kHalf; dx <= kHalf; ++dx) {
          const std::int64_t ix = x + dx;
          if (ix < 0 || ix >= w) continue;
          acc += k[static_cast<std::size_t>((dy + kHalf) * kGaussianSize + dx + kHalf)] * in(iy, ix, 0);
        }
      }
      args.out(y, x, 0) = acc;
    }
  }
}

void sigmoid(const SigmoidArgs& args) noexcept {
  for (std::int64_t y = 0; y < args.in.shape(0); ++y)
    for (std::int64_t x = 0; x < args.in.shape(1); ++x)
      for (std::int64_t c = 0; c < args.in.shape(2); ++c) args.out(y, x, c) = detail::sigmoid(args.in(y, x, c));
}

}  // namespace

void fill_confidence(KernelTable& table) noexcept {
  table.channel_max_sigmoid = &channel_max_sigmoid;
  table.gaussian5 = &gaussian5;
  table.sigmoid = &sigmoid;
}

}  // namespace s2d::kernels::reference
