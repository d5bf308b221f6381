#include "s2d/kernels/confidence.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>

#include "kernel_test_util.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/alloc_counter.hpp"

namespace s2d::kernels {
namespace {

using test::PoisonedMap;
using test::uniform;

float k_at(const GaussianKernel& k, int dy, int dx) { return k[static_cast<std::size_t>((dy + 2) * 5 + dx + 2)]; }

TEST(Where2CommGaussian, ValuesAndSum) {
  const GaussianKernel k = where2comm_gaussian(1.0F);
  const double norm = 1.0 / (2.0 * std::numbers::pi);  // 1 / (2 pi sigma), sigma = 1
  EXPECT_NEAR(k_at(k, 0, 0), norm, 1e-7);
  EXPECT_NEAR(k_at(k, 0, 1), norm * std::exp(-0.5), 1e-7);
  EXPECT_NEAR(k_at(k, 1, 1), norm * std::exp(-1.0), 1e-7);
  EXPECT_NEAR(k_at(k, -2, 1), norm * std::exp(-2.5), 1e-7);
  EXPECT_NEAR(k_at(k, 2, 2), norm * std::exp(-4.0), 1e-7);
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx) {
      EXPECT_EQ(k_at(k, dy, dx), k_at(k, -dy, dx));
      EXPECT_EQ(k_at(k, dy, dx), k_at(k, dx, dy));
    }
  const double sum = std::accumulate(k.begin(), k.end(), 0.0);
  EXPECT_NEAR(sum, 0.982, 5e-4);  // Where2Comm's kernel is not renormalised
  EXPECT_NEAR(sum, std::pow(1.0 + 2.0 * std::exp(-0.5) + 2.0 * std::exp(-2.0), 2.0) * norm, 1e-6);
  const GaussianKernel k2 = where2comm_gaussian(2.0F);
  EXPECT_NEAR(k_at(k2, 0, 0), 1.0 / (4.0 * std::numbers::pi), 1e-7);
  EXPECT_NEAR(k_at(k2, 2, 0), std::exp(-0.5) / (4.0 * std::numbers::pi), 1e-7);
}

// A kernel whose taps are all different, so orientation mistakes show.
GaussianKernel ramp_kernel() {
  GaussianKernel k{};
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = 0.01F * static_cast<float>(i + 1);
  return k;
}

void run_gaussian(const KernelTable& t, ConstHwc in, Hwc out, const GaussianKernel& k, int begin = 0, int end = -1) {
  Gaussian5Args args;
  args.in = in;
  args.out = out;
  args.kernel = &k;
  args.row_begin = begin;
  args.row_end = end;
  t.gaussian5(args);
}

class Confidence : public ::testing::TestWithParam<Variant> {};

TEST_P(Confidence, GaussianIsACorrelationWithZeroPadding) {
  const KernelTable& t = kernel_table(GetParam());
  const GaussianKernel k = ramp_kernel();
  // An impulse in the middle: out(y, x) = k(dy, dx) in(y + dy, x + dx) picks the tap
  // (3 - y, 3 - x): the impulse response is the kernel mirrored.
  std::vector<float> impulse(49, 0.0F);
  impulse[3 * 7 + 3] = 1.0F;
  PoisonedMap out(7, 7, 1);
  run_gaussian(t, channels_last<const float>(impulse.data(), 7, 7, 1), out.view(), k);
  for (int y = 0; y < 7; ++y)
    for (int x = 0; x < 7; ++x) {
      const int dy = 3 - y, dx = 3 - x;
      const float expected = (std::abs(dy) <= 2 && std::abs(dx) <= 2) ? k_at(k, dy, dx) : 0.0F;
      EXPECT_FLOAT_EQ(out.cview()(y, x, 0), expected) << y << "," << x;
    }
  EXPECT_EQ(out.poison_damage(), 0u);
  // Ones: the interior sums the kernel; a corner sums only the taps inside the map.
  std::vector<float> ones(6 * 5, 1.0F);
  PoisonedMap out1(6, 5, 1);
  run_gaussian(t, channels_last<const float>(ones.data(), 6, 5, 1), out1.view(), k);
  double corner = 0.0, all = 0.0;
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx) {
      all += static_cast<double>(k_at(k, dy, dx));
      if (dy >= 0 && dx >= 0) corner += static_cast<double>(k_at(k, dy, dx));
    }
  EXPECT_NEAR(out1.cview()(2, 2, 0), all, 1e-5);
  EXPECT_NEAR(out1.cview()(0, 0, 0), corner, 1e-5);
  EXPECT_EQ(out1.unwritten(), 0u);
}

TEST_P(Confidence, ChannelMaxSigmoidAndSigmoidByHand) {
  const KernelTable& t = kernel_table(GetParam());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float> logits = {-1.0F, 2.0F, 0.5F, -300.0F, -200.0F, -100.0F, 40.0F, nan, 1.0F, 0.0F, 0.0F, 0.0F};
  PoisonedMap out(1, 4, 1);
  t.channel_max_sigmoid({channels_last<const float>(logits.data(), 1, 4, 3), out.view()});
  EXPECT_NEAR(out.cview()(0, 0, 0), 1.0 / (1.0 + std::exp(-2.0)), 1e-6);
  EXPECT_NEAR(out.cview()(0, 1, 0), 0.0, 1e-30);
  EXPECT_TRUE(std::isnan(out.cview()(0, 2, 0)));
  EXPECT_FLOAT_EQ(out.cview()(0, 3, 0), 0.5F);
  EXPECT_EQ(out.poison_damage(), 0u);

  PoisonedMap s(1, 4, 3);
  t.sigmoid({channels_last<const float>(logits.data(), 1, 4, 3), s.view()});
  EXPECT_NEAR(s.cview()(0, 0, 1), 1.0 / (1.0 + std::exp(-2.0)), 1e-6);
  EXPECT_NEAR(s.cview()(0, 1, 0), 0.0, 1e-30);
  EXPECT_FLOAT_EQ(s.cview()(0, 2, 0), 1.0F);
  EXPECT_TRUE(std::isnan(s.cview()(0, 2, 1)));
  EXPECT_FLOAT_EQ(s.cview()(0, 3, 2), 0.5F);
  EXPECT_EQ(s.poison_damage(), 0u);
}

struct Shape {
  int h, w;
};
const std::vector<Shape>& shapes() {
  static const std::vector<Shape> all = {{192, 576}, {1, 1}, {1, 37}, {41, 1}, {2, 2}, {7, 33}, {5, 600}, {3, 513}, {31, 257}};
  return all;
}

TEST_P(Confidence, ChannelMaxSigmoidMatchesTheReference) {
  const KernelTable& simd = kernel_table(GetParam());
  const KernelTable& scalar = kernel_table(Variant::kScalar);
  std::uint32_t seed = 10;
  for (const Shape s : shapes()) {
    for (const int c : {3, 1, 5}) {
      auto logits = uniform(static_cast<std::size_t>(s.h * s.w * c), seed++, -12.0F, 12.0F);
      logits[logits.size() / 2] = 150.0F;
      logits[0] = -150.0F;
      const ConstHwc flat = channels_last<const float>(logits.data(), s.h, s.w, c);
      PoisonedMap strided_in(s.h, s.w, c);
      strided_in.fill(logits);
      PoisonedMap expected(s.h, s.w, 1), padded(s.h, s.w, 1), dense(s.h, s.w, 1, 0, 0);
      scalar.channel_max_sigmoid({flat, expected.view()});
      simd.channel_max_sigmoid({flat, padded.view()});
      simd.channel_max_sigmoid({strided_in.cview(), dense.view()});
      for (const PoisonedMap* actual : {&padded, &dense}) {
        EXPECT_LE(test::worst_ratio(actual->cview(), expected.cview(), 1e-6, 1e-6), 1.0) << s.h << "x" << s.w << "x" << c;
        EXPECT_EQ(actual->poison_damage(), 0u);
        EXPECT_EQ(actual->unwritten(), 0u);
      }
    }
  }
}

TEST_P(Confidence, ChannelMaxSigmoidPropagatesNaN) {
  auto logits = uniform(3 * 40 * 3, 4);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i : {std::size_t{0}, std::size_t{4}, std::size_t{50}, std::size_t{359}}) logits[i] = nan;
  PoisonedMap out(3, 40, 1);
  kernel_table(GetParam()).channel_max_sigmoid({channels_last<const float>(logits.data(), 3, 40, 3), out.view()});
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 40; ++x) {
      const std::size_t cell = static_cast<std::size_t>(y * 40 + x);
      const bool has_nan = cell == 0 || cell == 1 || cell == 16 || cell == 119;
      EXPECT_EQ(std::isnan(out.cview()(y, x, 0)), has_nan) << cell;
    }
}

TEST_P(Confidence, GaussianMatchesTheReference) {
  const KernelTable& simd = kernel_table(GetParam());
  const KernelTable& scalar = kernel_table(Variant::kScalar);
  const GaussianKernel where2comm = where2comm_gaussian(1.0F), ramp = ramp_kernel();
  std::uint32_t seed = 20;
  for (const Shape s : shapes()) {
    const auto values = uniform(static_cast<std::size_t>(s.h * s.w), seed++, 0.0F, 1.0F);
    PoisonedMap strided_in(s.h, s.w, 1);
    strided_in.fill(values);
    for (const GaussianKernel* k : {&where2comm, &ramp}) {
      PoisonedMap expected(s.h, s.w, 1), padded(s.h, s.w, 1), dense(s.h, s.w, 1, 0, 0);
      scalar.gaussian5({channels_last<const float>(values.data(), s.h, s.w, 1), expected.view(), k});
      simd.gaussian5({channels_last<const float>(values.data(), s.h, s.w, 1), padded.view(), k});
      simd.gaussian5({strided_in.cview(), dense.view(), k});
      for (const PoisonedMap* actual : {&padded, &dense}) {
        EXPECT_LE(test::worst_ratio(actual->cview(), expected.cview(), 1e-6, 1e-6), 1.0) << s.h << "x" << s.w;
        EXPECT_EQ(actual->poison_damage(), 0u);
        EXPECT_EQ(actual->unwritten(), 0u);
      }
    }
  }
}

TEST_P(Confidence, GaussianRowRangesComposeToTheWholeMap) {
  const KernelTable& t = kernel_table(GetParam());
  const GaussianKernel k = where2comm_gaussian();
  const auto values = uniform(23 * 300, 5, 0.0F, 1.0F);
  const ConstHwc in = channels_last<const float>(values.data(), 23, 300, 1);
  PoisonedMap whole(23, 300, 1), parts(23, 300, 1), middle(23, 300, 1);
  run_gaussian(t, in, whole.view(), k);
  for (auto [begin, end] : {std::pair{0, 1}, std::pair{1, 9}, std::pair{9, 10}, std::pair{10, 23}}) {
    run_gaussian(t, in, parts.view(), k, begin, end);
  }
  EXPECT_EQ(test::worst_ratio(parts.cview(), whole.cview(), 0.0, 1e-30), 0.0);  // bit-identical
  EXPECT_EQ(parts.unwritten(), 0u);
  run_gaussian(t, in, middle.view(), k, 5, 8);
  EXPECT_EQ(middle.unwritten(), 20u * 300u);  // rows outside the range are left alone
  EXPECT_EQ(middle.poison_damage(), 0u);
}

TEST_P(Confidence, SigmoidMatchesTheReferenceAndWorksInPlace) {
  const KernelTable& simd = kernel_table(GetParam());
  const KernelTable& scalar = kernel_table(Variant::kScalar);
  std::uint32_t seed = 30;
  for (const Shape s : shapes()) {
    for (const int c : {1, 3, 64, 7}) {
      if (static_cast<long>(s.h) * s.w * c > 400000) continue;
      auto values = uniform(static_cast<std::size_t>(s.h * s.w * c), seed++, -20.0F, 20.0F);
      values[0] = -200.0F;
      values[values.size() - 1] = 200.0F;
      const ConstHwc flat = channels_last<const float>(values.data(), s.h, s.w, c);
      PoisonedMap expected(s.h, s.w, c), padded(s.h, s.w, c), rows(s.h, s.w, c, 0, 3), dense(s.h, s.w, c, 0, 0);
      scalar.sigmoid({flat, expected.view()});
      simd.sigmoid({flat, padded.view()});  // pixels apart: per pixel
      simd.sigmoid({flat, rows.view()});    // rows apart: per row
      simd.sigmoid({flat, dense.view()});   // no gaps: one run
      for (const PoisonedMap* actual : {&padded, &rows, &dense}) {
        EXPECT_LE(test::worst_ratio(actual->cview(), expected.cview(), 1e-6, 1e-6), 1.0) << s.h << "x" << s.w << "x" << c;
        EXPECT_EQ(actual->poison_damage(), 0u);
        EXPECT_EQ(actual->unwritten(), 0u);
      }
      padded.fill(values);
      simd.sigmoid({padded.cview(), padded.view()});
      EXPECT_LE(test::worst_ratio(padded.cview(), expected.cview(), 1e-6, 1e-6), 1.0);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Variants, Confidence, ::testing::ValuesIn(supported_variants()), test::variant_param_name);

TEST(ConfidenceKernels, CallsDoNotAllocate) {
  ASSERT_TRUE(platform::counting_active()) << "the allocation hooks are not linked: the counts below would be vacuous";
  const auto logits = uniform(48 * 144 * 3, 6, -6.0F, 6.0F);
  std::vector<float> conf(48 * 144), smooth(48 * 144), sig(48 * 144 * 3);
  const GaussianKernel k = where2comm_gaussian();
  for (Variant v : supported_variants()) {
    const KernelTable& t = kernel_table(v);
    const ConstHwc in = channels_last<const float>(logits.data(), 48, 144, 3);
    const platform::AllocationScope scope;
    t.channel_max_sigmoid({in, channels_last(conf.data(), 48, 144, 1)});
    t.gaussian5({channels_last<const float>(conf.data(), 48, 144, 1), channels_last(smooth.data(), 48, 144, 1), &k});
    t.sigmoid({in, channels_last(sig.data(), 48, 144, 3)});
    const GaussianKernel again = where2comm_gaussian(1.0F);
    const std::uint64_t allocations = scope.count();
    EXPECT_EQ(allocations, 0u) << variant_name(v);
    EXPECT_EQ(again, k);
    EXPECT_GT(smooth[48 * 72], 0.0F);
  }
}

}  // namespace
}  // namespace s2d::kernels
