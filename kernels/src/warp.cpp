#include "s2d/kernels/warp.hpp"

namespace s2d::kernels {

std::array<float, 6> pixel_matrix_from_theta(const std::array<float, 6>& theta, int out_h, int out_w, int in_h,
                                             int in_w, bool align_corners) noexcept {
  // Output pixel -> normalised output coordinate: n = a p + b.
  const auto normalise = [align_corners](int size, float& a, float& b) {
    if (align_corners) {
      a = size > 1 ? 2.0F / static_cast<float>(size - 1) : 0.0F;
      b = -1.0F;
    } else {
      a = 2.0F / static_cast<float>(size);
      b = 1.0F / static_cast<float>(size) - 1.0F;
    }
  };
  // Normalised input coordinate -> input pixel (grid_sample's unnormalisation): p = c n + d.
  const auto unnormalise = [align_corners](int size, float& c, float& d) {
    c = align_corners ? static_cast<float>(size - 1) * 0.5F : static_cast<float>(size) * 0.5F;
    d = static_cast<float>(size - 1) * 0.5F;
  };
  float ax, bx, ay, by, cx, dx, cy, dy;
  normalise(out_w, ax, bx);
  normalise(out_h, ay, by);
  unnormalise(in_w, cx, dx);
  unnormalise(in_h, cy, dy);
  return {cx * theta[0] * ax, cx * theta[1] * ay, cx * (theta[0] * bx + theta[1] * by + theta[2]) + dx,
          cy * theta[3] * ax, cy * theta[4] * ay, cy * (theta[3] * bx + theta[4] * by + theta[5]) + dy};
}

}  // namespace s2d::kernels
