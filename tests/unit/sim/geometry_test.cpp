#include "s2d/sim_harness/geometry.hpp"

#include <gtest/gtest.h>

namespace s2d::sim {
namespace {

TEST(Pose2, FramesRoundTrip) {
  const Pose2 pose{10.0, -3.0, std::numbers::pi / 2};
  const Vec2 ahead = pose.to_parent({2.0, 0.0});  // facing north
  EXPECT_NEAR(ahead.x, 10.0, 1e-12);
  EXPECT_NEAR(ahead.y, -1.0, 1e-12);
  const Vec2 back = pose.to_local(ahead);
  EXPECT_NEAR(back.x, 2.0, 1e-12);
  EXPECT_NEAR(back.y, 0.0, 1e-12);
}

TEST(Geometry, WrapAngle) {
  EXPECT_NEAR(wrap_angle(3 * std::numbers::pi), std::numbers::pi, 1e-12);
  EXPECT_NEAR(wrap_angle(-std::numbers::pi), std::numbers::pi, 1e-12);
  EXPECT_NEAR(wrap_angle(0.5), 0.5, 1e-15);
  EXPECT_NEAR(wrap_angle(-7.0), -7.0 + 2 * std::numbers::pi, 1e-12);
}

TEST(Box3, ContainsAndOverlap) {
  const Box3 car{{0, 0, 0}, 0, 4.0, 2.0, 1.5};
  EXPECT_TRUE(car.contains({1.9, 0.9}));
  EXPECT_FALSE(car.contains({2.1, 0.0}));
  const Box3 beside{{0, 2.05, 0}, 0, 4.0, 2.0, 1.5};
  EXPECT_FALSE(footprints_overlap(car, beside));
  const Box3 touching{{0, 1.95, 0}, 0, 4.0, 2.0, 1.5};
  EXPECT_TRUE(footprints_overlap(car, touching));
  // Rotated 45 degrees, near the corner: the axis-aligned bounds overlap, the boxes do not.
  const Box3 diagonal{{3.3, 2.3, std::numbers::pi / 4}, 0, 2.0, 2.0, 1.5};
  EXPECT_FALSE(footprints_overlap(car, diagonal));
  const Box3 crossing{{0, 0, std::numbers::pi / 2}, 0, 6.0, 0.5, 1.0};
  EXPECT_TRUE(footprints_overlap(car, crossing));
}

}  // namespace
}  // namespace s2d::sim
