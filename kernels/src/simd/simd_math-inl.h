// Vector functions shared by the Highway kernels of several families. Included once per
// target from inside a file compiled by hwy/foreach_target.h (Highway's -inl.h convention:
// the guard flips with HWY_TARGET_TOGGLE, so each target gets its own copy).

#if defined(S2D_KERNELS_SIMD_MATH_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef S2D_KERNELS_SIMD_MATH_INL_H_
#undef S2D_KERNELS_SIMD_MATH_INL_H_
#else
#define S2D_KERNELS_SIMD_MATH_INL_H_
#endif

#include <hwy/highway.h>
#include <hwy/contrib/math/math-inl.h>

#include <cstddef>

HWY_BEFORE_NAMESPACE();
namespace s2d::kernels::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// 1 / (1 + exp(-x)). Highway's Exp is valid up to +104 only, and beyond |x| = 88 the
// float result is 0 or 1 to within a denormal anyway, hence the clamp; NaN passes through
// as in the scalar formula. (A reciprocal estimate with a Newton step instead of Div
// measured no faster: the exponential's polynomial dominates.)
template <class D, class V = hn::Vec<D>>
HWY_INLINE V Sigmoid(D d, V x) {
  const V clamped = hn::Min(hn::Max(x, hn::Set(d, -88.0F)), hn::Set(d, 88.0F));
  const V one = hn::Set(d, 1.0F);
  const V s = hn::Div(one, hn::Add(one, hn::Exp(d, hn::Neg(clamped))));
  return hn::IfThenElse(hn::IsNaN(x), x, s);
}

// Applies `op` (vector -> vector) to n contiguous floats from `in` to `out` (which may be
// `in`). The tail goes through a stack copy, so no lane ever reads or writes past the end:
// a masked load is a full load on some targets, and the end of a row can be the end of a
// mapping.
template <class D, class Op>
HWY_INLINE void MapRun(D d, const float* in, float* out, std::size_t n, const Op& op) {
  const std::size_t lanes = hn::Lanes(d);
  std::size_t i = 0;
  for (; i + lanes <= n; i += lanes) hn::StoreU(op(hn::LoadU(d, in + i)), d, out + i);
  if (i == n) return;
  HWY_ALIGN float tail[hn::MaxLanes(D())] = {};
  for (std::size_t k = 0; i + k < n; ++k) tail[k] = in[i + k];
  hn::Store(op(hn::Load(d, tail)), d, tail);
  for (std::size_t k = 0; i + k < n; ++k) out[i + k] = tail[k];
}

// The same for a binary `op` over two inputs of n floats (`out` may be either input).
template <class D, class Op>
HWY_INLINE void MapRunBinary(D d, const float* a, const float* b, float* out, std::size_t n, const Op& op) {
  const std::size_t lanes = hn::Lanes(d);
  std::size_t i = 0;
  for (; i + lanes <= n; i += lanes) hn::StoreU(op(hn::LoadU(d, a + i), hn::LoadU(d, b + i)), d, out + i);
  if (i == n) return;
  HWY_ALIGN float ta[hn::MaxLanes(D())] = {};
  HWY_ALIGN float tb[hn::MaxLanes(D())] = {};
  for (std::size_t k = 0; i + k < n; ++k) {
    ta[k] = a[i + k];
    tb[k] = b[i + k];
  }
  hn::Store(op(hn::Load(d, ta), hn::Load(d, tb)), d, ta);
  for (std::size_t k = 0; i + k < n; ++k) out[i + k] = ta[k];
}

// NOLINTNEXTLINE(google-readability-namespace-comments)
}  // namespace HWY_NAMESPACE
}  // namespace s2d::kernels::simd
HWY_AFTER_NAMESPACE();

#endif  // S2D_KERNELS_SIMD_MATH_INL_H_
