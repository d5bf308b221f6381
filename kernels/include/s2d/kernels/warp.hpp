#pragma once
// Backward warps of channels-last maps by bilinear sampling: every output pixel reads the
// input at a sampling position and interpolates its four neighbours, all C channels at once.
//
//  - Flow warp (DMVFN's `warp`): position = (x + flow_x, y + flow_y) in pixels, which is
//    PyTorch grid_sample with align_corners=True after DMVFN's normalisation; border
//    padding: the position is clamped into [0, W-1] x [0, H-1] first. A non-finite flow
//    samples the pixel itself (flows are validated upstream; this keeps a bad value local).
//  - Affine warp (the pose transform that brings a neighbour's BEV map into the ego frame):
//    position = M (x, y, 1) for a 2 x 3 matrix in pixel units of output -> input; zero
//    padding: neighbours outside the input read as 0 (no information there).

#include <array>

#include "s2d/kernels/tensor.hpp"

namespace s2d::kernels {

struct FlowWarpArgs {
  ConstHwc input;  // H x W x C
  ConstHwc flow;   // H x W x 2: (dx, dy) in pixels
  Hwc output;      // H x W x C
  int row_begin = 0;
  int row_end = 0;
};
using FlowWarpFn = void (*)(const FlowWarpArgs& args) noexcept;

struct AffineWarpArgs {
  ConstHwc input;                  // Hi x Wi x C
  std::array<float, 6> matrix{};   // input x = m0 x + m1 y + m2, input y = m3 x + m4 y + m5
  Hwc output;                      // Ho x Wo x C
  int row_begin = 0;
  int row_end = 0;
};
using AffineWarpFn = void (*)(const AffineWarpArgs& args) noexcept;

// PyTorch's affine_grid theta (normalised coordinates, output -> input) as a pixel matrix,
// for the given output and input sizes and align_corners.
[[nodiscard]] std::array<float, 6> pixel_matrix_from_theta(const std::array<float, 6>& theta, int out_h, int out_w,
                                                           int in_h, int in_w, bool align_corners) noexcept;

}  // namespace s2d::kernels
