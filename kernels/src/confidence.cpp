// Where2Comm's smoothing kernel, as its code builds it:
//   1 / (2 pi sigma) * exp(-(x^2 + y^2) / (2 sigma^2)) over x, y in -2..2.
// The 1 / (2 pi sigma) (not sigma^2) and the missing renormalisation are Where2Comm's; the
// paper's thresholds (p_thre = 0.05) were tuned with this kernel, so it is kept as is.

#include <cassert>
#include <cmath>
#include <numbers>

#include "s2d/kernels/confidence.hpp"

namespace s2d::kernels {

GaussianKernel where2comm_gaussian(float sigma) noexcept {
  assert(sigma > 0.0F && std::isfinite(sigma) && "the Gaussian's sigma must be positive and finite");
  const double s = static_cast<double>(sigma);
  constexpr int kHalf = kGaussianSize / 2;
  GaussianKernel k{};
  for (int dy = -kHalf; dy <= kHalf; ++dy) {
    for (int dx = -kHalf; dx <= kHalf; ++dx) {
      const double r2 = static_cast<double>(dx * dx + dy * dy);
      const double value = std::exp(-r2 / (2.0 * s * s)) / (2.0 * std::numbers::pi * s);
      k[static_cast<std::size_t>((dy + kHalf) * kGaussianSize + (dx + kHalf))] = static_cast<float>(value);
    }
  }
  return k;
}

}  // namespace s2d::kernels
