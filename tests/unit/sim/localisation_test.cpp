#include "s2d/sim_harness/localisation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

namespace s2d::sim {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

TEST(Localisation, KappaFollowsThePaper) {
  EXPECT_NEAR(von_mises_kappa(1.0), (180.0 / std::numbers::pi) * (180.0 / std::numbers::pi), 1e-9);
  EXPECT_NEAR(von_mises_kappa(0.2), std::pow(180.0 / (std::numbers::pi * 0.2), 2.0), 1e-6);
  EXPECT_TRUE(std::isinf(von_mises_kappa(0.0)));
}

TEST(Localisation, ZeroNoiseIsExact) {
  const Rng root(5);
  Localiser exact(root, 3, {});
  Localiser bad(root, 4, {-1.0, std::numeric_limits<double>::quiet_NaN()});  // treated as 0
  for (int i = 0; i < 100; ++i) {
    const Pose2 truth{i * 1.5, -i * 0.25, wrap_angle(i * 0.1)};
    EXPECT_EQ(exact.report(truth), truth);
    EXPECT_EQ(bad.report(truth), truth);
  }
  EXPECT_EQ(bad.noise().sigma_p_m, 0.0);
}

TEST(Localisation, PositionNoiseIsGaussianPerAxis) {
  const double sigma = 0.5;
  Localiser loc(Rng(17), 0, {sigma, 0.0});
  const Pose2 truth{100.0, -40.0, 0.3};
  const int n = 200000;
  double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  int beyond_2sigma = 0;
  for (int i = 0; i < n; ++i) {
    const Pose2 r = loc.report(truth);
    ASSERT_EQ(r.yaw, truth.yaw);
    const double dx = r.x - truth.x, dy = r.y - truth.y;
    sx += dx, sy += dy, sxx += dx * dx, syy += dy * dy, sxy += dx * dy;
    beyond_2sigma += std::abs(dx) > 2.0 * sigma ? 1 : 0;
  }
  const double mx = sx / n, my = sy / n;
  const double vx = sxx / n - mx * mx, vy = syy / n - my * my;
  const double tol_mean = 4.0 * sigma / std::sqrt(n);  // 4 standard errors
  EXPECT_NEAR(mx, 0.0, tol_mean);
  EXPECT_NEAR(my, 0.0, tol_mean);
  EXPECT_NEAR(std::sqrt(vx), sigma, 0.01 * sigma);
  EXPECT_NEAR(std::sqrt(vy), sigma, 0.01 * sigma);
  EXPECT_NEAR((sxy / n - mx * my) / std::sqrt(vx * vy), 0.0, 0.01);  // axes independent
  EXPECT_NEAR(static_cast<double>(beyond_2sigma) / n, 0.0455, 0.003);  // normal tails, not uniform
}

TEST(Localisation, SmallYawNoiseHasStandardDeviationSigmaDegrees) {
  // Large kappa: von Mises ~ normal with sigma = sigma_r degrees (the paper's remark).
  for (double sigma_deg : {0.1, 0.5, 2.0}) {
    Localiser loc(Rng(23), 1, {0.0, sigma_deg});
    const Pose2 truth{0.0, 0.0, 1.0};
    const int n = 100000;
    double s = 0, ss = 0;
    for (int i = 0; i < n; ++i) {
      const Pose2 r = loc.report(truth);
      ASSERT_EQ(r.x, 0.0);
      const double d = wrap_angle(r.yaw - truth.yaw) / kDeg;
      s += d, ss += d * d;
    }
    const double mean = s / n, sd = std::sqrt(ss / n - mean * mean);
    EXPECT_NEAR(mean, 0.0, 4.0 * sigma_deg / std::sqrt(n)) << sigma_deg;
    EXPECT_NEAR(sd, sigma_deg, 0.015 * sigma_deg) << sigma_deg;
  }
}

TEST(Localisation, LargeYawNoiseHasTheVonMisesMeanResultantLength) {
  // E[cos(theta - mu)] = I1(kappa) / I0(kappa), E[sin(theta - mu)] = 0.
  const double sigma_deg = 40.0;
  const double kappa = von_mises_kappa(sigma_deg);
  Localiser loc(Rng(29), 2, {0.0, sigma_deg});
  const Pose2 truth{0.0, 0.0, 3.0};  // close to pi: the wrap is exercised
  const int n = 200000;
  double c = 0, s = 0;
  for (int i = 0; i < n; ++i) {
    const Pose2 r = loc.report(truth);
    ASSERT_GT(r.yaw, -std::numbers::pi);
    ASSERT_LE(r.yaw, std::numbers::pi);
    c += std::cos(r.yaw - truth.yaw);
    s += std::sin(r.yaw - truth.yaw);
  }
  const double expected = std::cyl_bessel_i(1.0, kappa) / std::cyl_bessel_i(0.0, kappa);
  EXPECT_NEAR(c / n, expected, 0.005);
  EXPECT_NEAR(s / n, 0.0, 0.005);
}

TEST(Localisation, OneStreamPerAgentAndPerNoise) {
  const Rng root(31);
  Localiser a(root, 7, {0.3, 0.5}), a_again(root, 7, {0.3, 0.5}), b(root, 8, {0.3, 0.5});
  Localiser a_no_yaw(root, 7, {0.3, 0.0});
  const Pose2 truth{1.0, 2.0, 0.5};
  bool differs = false;
  for (int i = 0; i < 1000; ++i) {
    const Pose2 ra = a.report(truth);
    EXPECT_EQ(ra, a_again.report(truth));
    const Pose2 rb = b.report(truth);
    differs = differs || ra.x != rb.x;
    // Switching the yaw noise off leaves the position draws as they were.
    const Pose2 rn = a_no_yaw.report(truth);
    EXPECT_EQ(rn.x, ra.x);
    EXPECT_EQ(rn.y, ra.y);
    EXPECT_EQ(rn.yaw, truth.yaw);
  }
  EXPECT_TRUE(differs);
}

}  // namespace
}  // namespace s2d::sim
