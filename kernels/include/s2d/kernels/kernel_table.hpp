#pragma once
// The kernels of one variant, as function pointers filled once at init. The runtime holds a
// `const KernelTable&` and calls through it; nothing on the cycle path asks which CPU it is
// on. Adding a kernel: declare its argument struct and function type in its family header,
// add the pointer here, implement the scalar reference in src/reference/ and the Highway
// variant in src/simd/, and fill both in src/kernel_table.cpp.

#include "s2d/kernels/attention.hpp"
#include "s2d/kernels/confidence.hpp"
#include "s2d/kernels/conv.hpp"
#include "s2d/kernels/dense.hpp"
#include "s2d/kernels/detection.hpp"
#include "s2d/kernels/pillars.hpp"
#include "s2d/kernels/pooling.hpp"
#include "s2d/kernels/variant.hpp"
#include "s2d/kernels/warp.hpp"

namespace s2d::kernels {

struct KernelTable {
  Variant variant = Variant::kScalar;
  ConvFn conv = nullptr;
  PoolFn pool = nullptr;
  ResizeFn resize = nullptr;
  FlowWarpFn flow_warp = nullptr;
  AffineWarpFn affine_warp = nullptr;
  AttentionFn attention = nullptr;
  PillarNetFn pillar_net = nullptr;
  ChannelMaxSigmoidFn channel_max_sigmoid = nullptr;
  Gaussian5Fn gaussian5 = nullptr;
  SigmoidFn sigmoid = nullptr;
  TopKFn top_k = nullptr;
  NmsFn nms = nullptr;
  LinearFn linear = nullptr;
  GruCellFn gru_cell = nullptr;

  // True when every kernel is filled (checked by the tests for every variant).
  [[nodiscard]] bool complete() const noexcept {
    return conv && pool && resize && flow_warp && affine_warp && attention && pillar_net && channel_max_sigmoid &&
           gaussian5 && sigmoid && top_k && nms && linear && gru_cell;
  }
};

// The table of a supported variant (see supported_variants()); any other is a contract
// violation. Tables are built on first use, which should be at init.
[[nodiscard]] const KernelTable& kernel_table(Variant variant) noexcept;

}  // namespace s2d::kernels
