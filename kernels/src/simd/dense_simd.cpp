// Dense layers with Highway, compiled once per target. The planner's layers are small
// matrix-vector products: four weight rows at a time share every load of x, and the
// activation and the GRU gates run as vectors over the outputs.

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/dense_simd.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>
#include <hwy/contrib/math/math-inl.h>

#include <array>
#include <cassert>

#include "simd/simd.hpp"
#include "simd/simd_math-inl.h"

HWY_BEFORE_NAMESPACE();
namespace s2d::kernels::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::ScalableTag<float>;
using V = hn::Vec<D>;

template <int kRows>
HWY_INLINE void DotRows(D d, const float* w, const float* x, int in, float* sums) {
  const auto lanes = static_cast<int>(hn::Lanes(d));
  V acc[static_cast<std::size_t>(kRows)];
  for (int r = 0; r < kRows; ++r) acc[r] = hn::Zero(d);
  int i = 0;
  for (; i + lanes <= in; i += lanes) {
    const V xv = hn::LoadU(d, x + i);
    for (int r = 0; r < kRows; ++r) acc[r] = hn::MulAdd(hn::LoadU(d, w + r * in + i), xv, acc[r]);
  }
  for (int r = 0; r < kRows; ++r) {
    float s = hn::GetLane(hn::SumOfLanes(d, acc[r]));
    for (int k = i; k < in; ++k) s += w[r * in + k] * x[k];
    sums[r] = s;
  }
}

// y[o] = bias[o] + W[o] . x for o in [0, out), W row-major [out][in].
void Affine(const float* w, std::span<const float> bias, const float* x, int in, int out, float* y) {
  const D d;
  int o = 0;
  for (; o + 4 <= out; o += 4) DotRows<4>(d, w + static_cast<std::ptrdiff_t>(o) * in, x, in, y + o);
  for (; o < out; ++o) DotRows<1>(d, w + static_cast<std::ptrdiff_t>(o) * in, x, in, y + o);
  if (bias.empty()) return;
  MapRunBinary(d, y, bias.data(), y, static_cast<std::size_t>(out), [](V a, V b) { return hn::Add(a, b); });
}

void Activate(D d, float* y, int out, Activation a, std::span<const float> slopes) {
  const auto n = static_cast<std::size_t>(out);
  switch (a) {
    case Activation::kNone: return;
    case Activation::kRelu: MapRun(d, y, y, n, [d](V v) { return hn::Max(v, hn::Zero(d)); }); return;
    case Activation::kSigmoid: MapRun(d, y, y, n, [d](V v) { return Sigmoid(d, v); }); return;
    case Activation::kPrelu: {
      const auto prelu = [d](V v, V slope) { return hn::IfThenElse(hn::Gt(v, hn::Zero(d)), v, hn::Mul(v, slope)); };
      if (slopes.size() == 1) {
        const V slope = hn::Set(d, slopes[0]);
        MapRun(d, y, y, n, [&](V v) { return prelu(v, slope); });
      } else {
        MapRunBinary(d, y, slopes.data(), y, n, prelu);
      }
      return;
    }
  }
}

void Linear(const LinearArgs& args) noexcept {
  assert(args.weight.size() >= static_cast<std::size_t>(args.out) * static_cast<std::size_t>(args.in));
  assert(args.x.size() >= static_cast<std::size_t>(args.batch) * static_cast<std::size_t>(args.in));
  assert(args.y.size() >= static_cast<std::size_t>(args.batch) * static_cast<std::size_t>(args.out));
  const D d;
  for (int b = 0; b < args.batch; ++b) {
    float* y = args.y.data() + static_cast<std::ptrdiff_t>(b) * args.out;
    Affine(args.weight.data(), args.bias, args.x.data() + static_cast<std::ptrdiff_t>(b) * args.in, args.in, args.out, y);
    Activate(d, y, args.out, args.activation, args.slopes);
  }
}

// h' = (1 - z) n + z h for one vector of hidden units; `p` points at the seven inputs:
// the input and hidden parts of r, z and n, and h.
HWY_INLINE V Gates(D d, const std::array<const float*, 7>& p) {
  const V one = hn::Set(d, 1.0F);
  const V r = Sigmoid(d, hn::Add(hn::LoadU(d, p[0]), hn::LoadU(d, p[1])));
  const V z = Sigmoid(d, hn::Add(hn::LoadU(d, p[2]), hn::LoadU(d, p[3])));
  const V n = hn::Tanh(d, hn::MulAdd(r, hn::LoadU(d, p[5]), hn::LoadU(d, p[4])));
  return hn::MulAdd(hn::Sub(one, z), n, hn::Mul(z, hn::LoadU(d, p[6])));
}

void GruCell(const GruCellArgs& args) noexcept {
  const int hidden = args.hidden;
  assert(args.scratch.size() >= 6 * static_cast<std::size_t>(hidden));
  const D d;
  const auto lanes = static_cast<int>(hn::Lanes(d));
  float* gi = args.scratch.data();               // W_i* x + b_i*, gates r, z, n
  float* gh = args.scratch.data() + 3 * hidden;  // W_h* h + b_h*
  for (int b = 0; b < args.batch; ++b) {
    const float* x = args.x.data() + static_cast<std::ptrdiff_t>(b) * args.input;
    const float* h = args.h.data() + static_cast<std::ptrdiff_t>(b) * hidden;
    float* h_out = args.h_out.data() + static_cast<std::ptrdiff_t>(b) * hidden;
    Affine(args.weight_ih.data(), args.bias_ih, x, args.input, 3 * hidden, gi);
    Affine(args.weight_hh.data(), args.bias_hh, h, hidden, 3 * hidden, gh);
    const auto inputs = [&](int k) {
      return std::array<const float*, 7>{gi + k, gh + k, gi + hidden + k, gh + hidden + k, gi + 2 * hidden + k,
                                         gh + 2 * hidden + k, h + k};
    };
    int k = 0;
    for (; k + lanes <= hidden; k += lanes) hn::StoreU(Gates(d, inputs(k)), d, h_out + k);
    if (k == hidden) continue;
    // The tail through padded copies, so no lane reads past a gate's row or the scratch.
    HWY_ALIGN float tail[8][hn::MaxLanes(D())] = {};
    const auto from = inputs(k);
    std::array<const float*, 7> padded{};
    for (std::size_t g = 0; g < 7; ++g) {
      for (int l = 0; k + l < hidden; ++l) tail[g][l] = from[g][l];
      padded[g] = tail[g];
    }
    hn::Store(Gates(d, padded), d, tail[7]);
    for (int l = 0; k + l < hidden; ++l) h_out[k + l] = tail[7][l];
  }
}

void FillDense(KernelTable* table) {
  table->linear = &Linear;
  table->gru_cell = &GruCell;
}

// NOLINTNEXTLINE(google-readability-namespace-comments)
}  // namespace HWY_NAMESPACE
}  // namespace s2d::kernels::simd
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace s2d::kernels::simd {
HWY_EXPORT(FillDense);
void fill_dense(KernelTable& table) noexcept { HWY_DYNAMIC_DISPATCH(FillDense)(&table); }
}  // namespace s2d::kernels::simd
#endif
