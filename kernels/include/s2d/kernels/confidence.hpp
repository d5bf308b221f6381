#pragma once
// Confidence maps (Where2Comm, Hu et al. NeurIPS 2022; the paper's Eq. 3): the per-cell
// confidence is the channel maximum of the sigmoid of the detection heatmap, smoothed by a
// 5 x 5 Gaussian with zero padding. The kernel is Where2Comm's:
//   k(x, y) = exp(-(x^2 + y^2) / (2 sigma^2)) / (2 pi sigma), not renormalised
// (with sigma = 1 it sums to 0.982). Element (dy, dx), dy and dx in -2..2, is at index
// (dy + 2) * 5 + (dx + 2).

#include <array>
#include <span>

#include "s2d/kernels/tensor.hpp"

namespace s2d::kernels {

inline constexpr int kGaussianSize = 5;
using GaussianKernel = std::array<float, kGaussianSize * kGaussianSize>;
// sigma must be positive and finite.
[[nodiscard]] GaussianKernel where2comm_gaussian(float sigma = 1.0F) noexcept;

// out(y, x, 0) = max over c of sigmoid(logits(y, x, c)); NaN when a logit of the cell is
// NaN (a broken heatmap must not turn into a plausible confidence).
struct ChannelMaxSigmoidArgs {
  ConstHwc logits;
  Hwc out;  // H x W x 1
};
using ChannelMaxSigmoidFn = void (*)(const ChannelMaxSigmoidArgs& args) noexcept;

// out = in (*) kernel, zero padding, for H x W x 1 maps (`in` and `out` must not overlap):
//   out(y, x) = sum over dy, dx in -2..2 of k(dy, dx) in(y + dy, x + dx),
// a correlation, as PyTorch's conv2d and cv::filter2D compute it (the kernel is not
// flipped; this matters only for kernels that are not symmetric).
// One call computes output rows [row_begin, row_end) (reading input rows two beyond), so
// the rows of one map can be split across threads; the defaults compute every row.
struct Gaussian5Args {
  ConstHwc in;
  Hwc out;
  const GaussianKernel* kernel = nullptr;
  int row_begin = 0;
  int row_end = -1;  // -1: through the last row
};
using Gaussian5Fn = void (*)(const Gaussian5Args& args) noexcept;

// Elementwise sigmoid of an H x W x C map (in place allowed: `out` the same view as `in`;
// otherwise they must not overlap). NaN stays NaN.
struct SigmoidArgs {
  ConstHwc in;
  Hwc out;
};
using SigmoidFn = void (*)(const SigmoidArgs& args) noexcept;

}  // namespace s2d::kernels
