#include "s2d/sim_harness/geometry.hpp"

namespace s2d::sim {

namespace {

// Projection of a rectangle's corners onto an axis: [min, max].
void project(const std::array<Vec2, 4>& corners, Vec2 axis, double& lo, double& hi) noexcept {
  lo = hi = dot(corners[0], axis);
  for (int i = 1; i < 4; ++i) {
    const double p = dot(corners[static_cast<std::size_t>(i)], axis);
    lo = p < lo ? p : lo;
    hi = p > hi ? p : hi;
  }
}

}  // namespace

bool footprints_overlap(const Box3& a, const Box3& b) noexcept {
  const auto ca = a.corners();
  const auto cb = b.corners();
  for (const Box3* box : {&a, &b}) {
    for (double angle : {box->pose.yaw, box->pose.yaw + 0.5 * std::numbers::pi}) {
      const Vec2 axis{std::cos(angle), std::sin(angle)};
      double a_lo, a_hi, b_lo, b_hi;
      project(ca, axis, a_lo, a_hi);
      project(cb, axis, b_lo, b_hi);
      if (a_hi < b_lo || b_hi < a_lo) return false;
    }
  }
  return true;
}

}  // namespace s2d::sim
