#pragma once
// Small dense layers for the planner, in PyTorch's layouts and semantics.

#include <span>

#include "s2d/kernels/conv.hpp"

namespace s2d::kernels {

// nn.Linear: y[b] = act(W x[b] + bias), W [out][in]. `y` must not overlap `x`.
struct LinearArgs {
  std::span<const float> x;       // [batch][in]
  std::span<const float> weight;  // [out][in]
  std::span<const float> bias;    // [out] or empty
  int batch = 1;
  int in = 0;
  int out = 0;
  Activation activation = Activation::kNone;
  std::span<const float> slopes;  // nn.PReLU: [out] or [1]; used only with kPrelu
  std::span<float> y;             // [batch][out]
};
using LinearFn = void (*)(const LinearArgs& args) noexcept;

// nn.GRUCell: gates in PyTorch's order (reset r, update z, new n):
//   r = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
//   z = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
//   n = tanh(W_in x + b_in + r * (W_hn h + b_hn))
//   h' = (1 - z) * n + z * h
struct GruCellArgs {
  std::span<const float> x;          // [batch][input]
  std::span<const float> h;          // [batch][hidden]
  std::span<const float> weight_ih;  // [3 hidden][input]
  std::span<const float> weight_hh;  // [3 hidden][hidden]
  std::span<const float> bias_ih;    // [3 hidden] or empty (GRUCell(bias=False))
  std::span<const float> bias_hh;    // [3 hidden] or empty
  int batch = 1;
  int input = 0;
  int hidden = 0;
  std::span<float> scratch;          // >= 6 hidden floats per call, caller-owned
  std::span<float> h_out;            // [batch][hidden], not overlapping h
};
using GruCellFn = void (*)(const GruCellArgs& args) noexcept;

}  // namespace s2d::kernels
