// Dense layers, plainly: one dot product per output, PyTorch's formulas spelt out.

#include <cassert>
#include <cmath>

#include "reference.hpp"
#include "scalar_math.hpp"

namespace s2d::kernels::reference {

namespace {

float activate(float v, Activation a, float slope) noexcept {
  switch (a) {
    case Activation::kNone: return v;
    case Activation::kRelu: return v > 0.0F ? v : 0.0F;
    case Activation::kPrelu: return v > 0.0F ? v : v * slope;
    case Activation::kSigmoid: return detail::sigmoid(v);
  }
  return v;
}

// bias[o] + W[o] . x for the `out` rows of a row-major [out][in] matrix.
float affine(std::span<const float> weight, std::span<const float> bias, const float* x, int in, int o) noexcept {
  const float* row = weight.data() + static_cast<std::ptrdiff_t>(o) * in;
  float acc = bias.empty() ? 0.0F : bias[static_cast<std::size_t>(o)];
  for (int i = 0; i < in; ++i) acc += row[i] * x[i];
  return acc;
}

void linear(const LinearArgs& args) noexcept {
  assert(args.weight.size() >= static_cast<std::size_t>(args.out) * static_cast<std::size_t>(args.in));
  assert(args.x.size() >= static_cast<std::size_t>(args.batch) * static_cast<std::size_t>(args.in));
  assert(args.y.size() >= static_cast<std::size_t>(args.batch) * static_cast<std::size_t>(args.out));
  for (int b = 0; b < args.batch; ++b) {
    const float* x = args.x.data() + static_cast<std::ptrdiff_t>(b) * args.in;
    float* y = args.y.data() + static_cast<std::ptrdiff_t>(b) * args.out;
    for (int o = 0; o < args.out; ++o) {
      const float slope = args.slopes.empty() ? 0.0F : args.slopes[args.slopes.size() == 1 ? 0 : static_cast<std::size_t>(o)];
      y[o] = activate(affine(args.weight, args.bias, x, args.in, o), args.activation, slope);
    }
  }
}

void gru_cell(const GruCellArgs& args) noexcept {
  const int hidden = args.hidden;
  assert(args.scratch.size() >= 6 * static_cast<std::size_t>(hidden));
  float* gi = args.scratch.data();           // W_i* x + b_i*, gates r, z, n
  float* gh = args.scratch.data() + 3 * hidden;  // W_h* h + b_h*
  for (int b = 0; b < args.batch; ++b) {
    const float* x = args.x.data() + static_cast<std::ptrdiff_t>(b) * args.input;
    const float* h = args.h.data() + static_cast<std::ptrdiff_t>(b) * hidden;
    float* h_out = args.h_out.data() + static_cast<std::ptrdiff_t>(b) * hidden;
    for (int g = 0; g < 3 * hidden; ++g) {
      gi[g] = affine(args.weight_ih, args.bias_ih, x, args.input, g);
      gh[g] = affine(args.weight_hh, args.bias_hh, h, hidden, g);
    }
    for (int k = 0; k < hidden; ++k) {
      const float r = detail::sigmoid(gi[k] + gh[k]);
      const float z = detail::sigmoid(gi[hidden + k] + gh[hidden + k]);
      const float n = std::tanh(gi[2 * hidden + k] + r * gh[2 * hidden + k]);
      h_out[k] = (1.0F - z) * n + z * h[k];
    }
  }
}

}  // namespace

void fill_dense(KernelTable& table) noexcept {
  table.linear = &linear;
  table.gru_cell = &gru_cell;
}

}  // namespace s2d::kernels::reference
