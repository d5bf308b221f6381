#pragma once
// Pooling and resizing of channels-last maps, with PyTorch's semantics.

#include "s2d/kernels/tensor.hpp"

namespace s2d::kernels {

enum class PoolKind : std::uint8_t { kMax, kAverage };

// nn.MaxPool2d / nn.AvgPool2d(kernel, stride, padding); average counts padded cells
// (count_include_pad=True, PyTorch's default); max ignores them.
struct PoolArgs {
  ConstHwc input;
  Hwc output;  // conv_out_size(...) per axis
  PoolKind kind = PoolKind::kMax;
  int kernel = 2;
  int stride = 2;
  int padding = 0;
  int row_begin = 0;
  int row_end = 0;
};
using PoolFn = void (*)(const PoolArgs& args) noexcept;

// F.interpolate(mode="bilinear", align_corners=...) to the output's size.
struct ResizeArgs {
  ConstHwc input;
  Hwc output;
  bool align_corners = false;
  int row_begin = 0;
  int row_end = 0;
};
using ResizeFn = void (*)(const ResizeArgs& args) noexcept;

}  // namespace s2d::kernels
