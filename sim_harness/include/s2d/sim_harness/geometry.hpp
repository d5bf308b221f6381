#pragma once
// Plane geometry of the simulated world. World frame: x east, y north, z up, metres;
// yaw counter-clockwise from +x, radians. Double precision: a town is a few hundred metres
// across and a route runs for minutes, and the world must replay byte for byte.

#include <array>
#include <cmath>
#include <numbers>

namespace s2d::sim {

struct Vec2 {
  double x = 0.0;
  double y = 0.0;

  friend constexpr Vec2 operator+(Vec2 a, Vec2 b) noexcept { return {a.x + b.x, a.y + b.y}; }
  friend constexpr Vec2 operator-(Vec2 a, Vec2 b) noexcept { return {a.x - b.x, a.y - b.y}; }
  friend constexpr Vec2 operator*(double s, Vec2 a) noexcept { return {s * a.x, s * a.y}; }
  friend constexpr bool operator==(Vec2 a, Vec2 b) noexcept = default;
};

[[nodiscard]] constexpr double dot(Vec2 a, Vec2 b) noexcept { return a.x * b.x + a.y * b.y; }
[[nodiscard]] constexpr double cross(Vec2 a, Vec2 b) noexcept { return a.x * b.y - a.y * b.x; }
[[nodiscard]] inline double norm(Vec2 a) noexcept { return std::hypot(a.x, a.y); }
[[nodiscard]] inline Vec2 rotate(Vec2 a, double angle) noexcept {
  const double c = std::cos(angle), s = std::sin(angle);
  return {c * a.x - s * a.y, s * a.x + c * a.y};
}
// Into (-pi, pi].
[[nodiscard]] inline double wrap_angle(double a) noexcept {
  a = std::remainder(a, 2.0 * std::numbers::pi);
  return a <= -std::numbers::pi ? a + 2.0 * std::numbers::pi : a;
}

// A pose in the plane: where a body is and where it faces.
struct Pose2 {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;

  [[nodiscard]] Vec2 position() const noexcept { return {x, y}; }
  // A point given in this pose's frame (x forward, y left), in the parent frame.
  [[nodiscard]] Vec2 to_parent(Vec2 local) const noexcept { return position() + rotate(local, yaw); }
  // A point of the parent frame, in this pose's frame.
  [[nodiscard]] Vec2 to_local(Vec2 parent) const noexcept { return rotate(parent - position(), -yaw); }
  friend constexpr bool operator==(const Pose2& a, const Pose2& b) noexcept = default;
};

// An upright box: centre of its base at (x, y, z_base), extents along its own axes.
struct Box3 {
  Pose2 pose;             // centre of the footprint and heading
  double z_base = 0.0;    // height of the bottom face
  double length = 4.5;    // along the heading
  double width = 1.8;
  double height = 1.5;

  [[nodiscard]] std::array<Vec2, 4> corners() const noexcept {
    const double hl = 0.5 * length, hw = 0.5 * width;
    return {pose.to_parent({hl, hw}), pose.to_parent({-hl, hw}), pose.to_parent({-hl, -hw}), pose.to_parent({hl, -hw})};
  }
  [[nodiscard]] bool contains(Vec2 p) const noexcept {
    const Vec2 l = pose.to_local(p);
    return std::abs(l.x) <= 0.5 * length && std::abs(l.y) <= 0.5 * width;
  }
  friend constexpr bool operator==(const Box3& a, const Box3& b) noexcept = default;
};

// Footprints overlap (separating axis test on the two rectangles).
[[nodiscard]] bool footprints_overlap(const Box3& a, const Box3& b) noexcept;

}  // namespace s2d::sim
