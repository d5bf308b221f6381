#pragma once
// Scalar functions that several variants must compute identically. Where a SIMD variant's
// result has to equal the reference bit for bit (top-k scores), both call these.

#include <cmath>

namespace s2d::kernels::detail {

[[nodiscard]] inline float sigmoid(float x) noexcept { return 1.0F / (1.0F + std::exp(-x)); }

}  // namespace s2d::kernels::detail
