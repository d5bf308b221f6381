#include "s2d/platform/random.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace s2d::platform {
namespace {

TEST(Rng, SameSeedSameSequence) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 1000; ++i) {
    const std::uint64_t x = a.next();
    EXPECT_EQ(x, b.next());
    differs = differs || x != c.next();
  }
  EXPECT_TRUE(differs);
}

TEST(Rng, KnownValuesPinTheAlgorithm) {
  // The streams must never change silently: datasets, scenarios and their JSON depend on
  // them. Values computed once with this implementation (SplitMix64-seeded xoshiro256**).
  Rng r(0);
  EXPECT_EQ(r.next(), 11091344671253066420ULL);
  EXPECT_EQ(r.next(), 13793997310169335082ULL);
  EXPECT_EQ(Rng(0).stream("traffic").next(), 3645672521803970042ULL);
}

TEST(Rng, NamedStreamsAreIndependentAndStable) {
  const Rng root(7);
  Rng lidar = root.stream("lidar/ego"), traffic = root.stream("traffic");
  Rng lidar_again = root.stream("lidar/ego");
  EXPECT_EQ(lidar.next(), lidar_again.next());
  EXPECT_NE(Rng(7).stream("lidar/ego").next(), traffic.next());
}

TEST(Rng, UniformAndIntegerRanges) {
  Rng r(1);
  std::vector<int> counts(6, 0);
  for (int i = 0; i < 60000; ++i) {
    const double u = r.uniform(-2.0, 3.0);
    ASSERT_GE(u, -2.0);
    ASSERT_LT(u, 3.0);
    const int k = r.integer(1, 6);
    ASSERT_GE(k, 1);
    ASSERT_LE(k, 6);
    counts[static_cast<std::size_t>(k - 1)] += 1;
  }
  for (int c : counts) EXPECT_NEAR(c, 10000, 400);  // ~4 sigma
}

TEST(Rng, NormalMoments) {
  Rng r(3);
  double sum = 0.0, sq = 0.0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = r.normal(1.5, 2.0);
    sum += x;
    sq += x * x;
  }
  const double mean = sum / n, var = sq / n - mean * mean;
  EXPECT_NEAR(mean, 1.5, 0.02);
  EXPECT_NEAR(std::sqrt(var), 2.0, 0.02);
}

TEST(Rng, VonMisesConcentrationMatchesThePapersSigma) {
  // kappa = (180 / (pi sigma_deg))^2 makes the yaw noise about sigma_deg degrees.
  Rng r(5);
  const double sigma_deg = 2.0;
  const double kappa = std::pow(180.0 / (std::numbers::pi * sigma_deg), 2.0);
  double sq = 0.0, mean = 0.0;
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    const double x = r.von_mises(0.3, kappa) - 0.3;
    mean += x;
    sq += x * x;
  }
  EXPECT_NEAR(mean / n, 0.0, 0.001);
  EXPECT_NEAR(std::sqrt(sq / n) * 180.0 / std::numbers::pi, sigma_deg, 0.05);
}

TEST(Rng, VonMisesWithoutConcentrationIsUniformOnTheCircle) {
  Rng r(9);
  double c = 0.0, s = 0.0;
  for (int i = 0; i < 100000; ++i) {
    const double x = r.von_mises(1.0, 0.0);
    c += std::cos(x);
    s += std::sin(x);
  }
  EXPECT_NEAR(std::hypot(c, s) / 100000.0, 0.0, 0.01);
}

}  // namespace
}  // namespace s2d::platform
