#include "s2d/kernels/warp.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "kernel_test_util.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/alloc_counter.hpp"

namespace s2d::kernels {
namespace {

using test::PoisonedMap;
using test::uniform;

void run_flow(const KernelTable& k, ConstHwc in, ConstHwc flow, Hwc out) {
  FlowWarpArgs a;
  a.input = in;
  a.flow = flow;
  a.output = out;
  a.row_begin = 0;
  a.row_end = static_cast<int>(out.shape(0));
  k.flow_warp(a);
}

void run_affine(const KernelTable& k, ConstHwc in, const std::array<float, 6>& m, Hwc out) {
  AffineWarpArgs a;
  a.input = in;
  a.matrix = m;
  a.output = out;
  a.row_begin = 0;
  a.row_end = static_cast<int>(out.shape(0));
  k.affine_warp(a);
}

// A map whose value encodes its position: v(y, x, c) = 100 y + x + 0.01 c, so bilinear
// samples can be computed by hand (the map is linear in x and y between pixel centres).
std::vector<float> ramp(int h, int w, int c) {
  std::vector<float> v(static_cast<std::size_t>(h * w * c));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int ch = 0; ch < c; ++ch) v[static_cast<std::size_t>((y * w + x) * c + ch)] = 100.0F * static_cast<float>(y) + static_cast<float>(x) + 0.01F * static_cast<float>(ch);
  return v;
}

TEST(FlowWarpReference, SamplesBilinearlyAndClampsToTheBorder) {
  const int h = 4, w = 6, c = 3;
  const auto in = ramp(h, w, c);
  std::vector<float> flow(static_cast<std::size_t>(h * w * 2), 0.0F);
  const auto set_flow = [&](int y, int x, float fx, float fy) {
    flow[static_cast<std::size_t>((y * w + x) * 2)] = fx;
    flow[static_cast<std::size_t>((y * w + x) * 2 + 1)] = fy;
  };
  set_flow(1, 1, 0.5F, 0.25F);    // inside: 100 * 1.25 + 1.5
  set_flow(0, 0, -3.0F, -7.0F);   // clamped to (0, 0)
  set_flow(3, 5, 10.0F, 0.0F);    // clamped to x = 5
  set_flow(2, 2, std::numeric_limits<float>::quiet_NaN(), 1.0F);  // non-finite: itself
  set_flow(2, 3, 1.75F, 0.5F);    // 100 * 2.5 + 4.75
  PoisonedMap out(h, w, c);
  run_flow(kernel_table(Variant::kScalar), channels_last(in.data(), h, w, c), channels_last(flow.data(), h, w, 2),
           out.view());
  const ConstHwc o = out.cview();
  EXPECT_NEAR(o(1, 1, 0), 126.5F, 1e-4);
  EXPECT_NEAR(o(1, 1, 2), 126.52F, 1e-4);
  EXPECT_NEAR(o(0, 0, 0), 0.0F, 1e-5);
  EXPECT_NEAR(o(3, 5, 1), 305.01F, 1e-4);
  EXPECT_NEAR(o(2, 2, 0), 202.0F, 1e-4);
  EXPECT_NEAR(o(2, 3, 0), 254.75F, 1e-4);
  EXPECT_NEAR(o(3, 0, 0), 300.0F, 1e-4);  // zero flow: identity
  EXPECT_EQ(out.poison_damage(), 0u);
  EXPECT_EQ(out.unwritten(), 0u);
}

TEST(AffineWarpReference, TranslationShiftsAndPadsWithZeros) {
  const int h = 5, w = 7, c = 2;
  const auto in = ramp(h, w, c);
  PoisonedMap out(h, w, c);
  // Output (x, y) reads input (x + 2, y - 1).
  run_affine(kernel_table(Variant::kScalar), channels_last(in.data(), h, w, c), {1, 0, 2, 0, 1, -1}, out.view());
  const ConstHwc o = out.cview();
  EXPECT_FLOAT_EQ(o(1, 0, 0), 2.0F);
  EXPECT_FLOAT_EQ(o(3, 4, 1), 206.01F);
  EXPECT_FLOAT_EQ(o(0, 3, 0), 0.0F);   // reads row -1
  EXPECT_FLOAT_EQ(o(2, 6, 0), 0.0F);   // reads column 8
  EXPECT_FLOAT_EQ(o(2, 4, 0), 106.0F);  // reads column 6, the last one
}

TEST(AffineWarpReference, HalfPixelOutsideBlendsWithZero) {
  const int h = 3, w = 3, c = 1;
  const std::vector<float> in(9, 1.0F);
  PoisonedMap out(h, w, c);
  run_affine(kernel_table(Variant::kScalar), channels_last(in.data(), h, w, c), {1, 0, -0.5F, 0, 1, 0}, out.view());
  EXPECT_FLOAT_EQ(out.cview()(1, 0, 0), 0.5F);  // halfway between column -1 (zero) and 0
  EXPECT_FLOAT_EQ(out.cview()(1, 1, 0), 1.0F);
}

TEST(AffineWarp, PixelMatrixFromTheta) {
  const auto identity = pixel_matrix_from_theta({1, 0, 0, 0, 1, 0}, 10, 20, 10, 20, false);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(identity[static_cast<std::size_t>(i)], (i == 0 || i == 4) ? 1.0F : 0.0F, 1e-6) << i;
  const auto aligned = pixel_matrix_from_theta({1, 0, 0, 0, 1, 0}, 10, 20, 10, 20, true);
  EXPECT_NEAR(aligned[0], 1.0F, 1e-6);
  EXPECT_NEAR(aligned[2], 0.0F, 1e-6);
  // Shifting by the whole normalised width (2) moves by the pixel width.
  const auto shifted = pixel_matrix_from_theta({1, 0, 1, 0, 1, 0}, 8, 8, 8, 8, false);
  EXPECT_NEAR(shifted[2], 4.0F, 1e-6);
  // Upsampling by two with align_corners: output pixel 2 samples input pixel 1.
  const auto up = pixel_matrix_from_theta({1, 0, 0, 0, 1, 0}, 9, 9, 5, 5, true);
  EXPECT_NEAR(up[0] * 2.0F + up[2], 1.0F, 1e-6);
}

class WarpSimd : public ::testing::TestWithParam<Variant> {};

TEST_P(WarpSimd, FlowWarpMatchesTheScalarReference) {
  std::uint32_t seed = 50;
  // 4 x 203 x 64 and 3 x 57 x 256 are wider than one pass over the rows (192 and 48 columns
  // there), so the output is written in passes with a partial group at the end of each row.
  for (auto [h, w, c] : {std::tuple{7, 13, 64}, std::tuple{9, 17, 3}, std::tuple{5, 33, 17}, std::tuple{1, 1, 5},
                         std::tuple{12, 40, 1}, std::tuple{4, 203, 64}, std::tuple{3, 57, 256}}) {
    const auto in = uniform(static_cast<std::size_t>(h * w * c), seed++);
    // Flows up to four times the image size in both directions: out of range on purpose.
    auto flow = uniform(static_cast<std::size_t>(h * w * 2), seed++, -4.0F * static_cast<float>(std::max(h, w)),
                        4.0F * static_cast<float>(std::max(h, w)));
    for (std::size_t i = 0; i < flow.size(); i += 7) flow[i] *= 0.01F;  // and many small ones
    flow[flow.size() - 1] = std::numeric_limits<float>::infinity();
    PoisonedMap expected(h, w, c), actual(h, w, c);
    run_flow(kernel_table(Variant::kScalar), channels_last(in.data(), h, w, c), channels_last(flow.data(), h, w, 2),
             expected.view());
    run_flow(kernel_table(GetParam()), channels_last(in.data(), h, w, c), channels_last(flow.data(), h, w, 2),
             actual.view());
    EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-6, 1e-5), 1.0) << h << "x" << w << "x" << c;
    EXPECT_EQ(actual.poison_damage(), 0u);
    EXPECT_EQ(actual.unwritten(), 0u);
  }
}

TEST_P(WarpSimd, FlowWarpReadsStridedFlow) {
  // A flow view that is two channels of a wider map (pixel stride 5), as after a head.
  const int h = 6, w = 19, c = 16;
  const auto in = uniform(static_cast<std::size_t>(h * w * c), 7);
  const auto wide = uniform(static_cast<std::size_t>(h * w * 5), 8, -3.0F, 3.0F);
  const ConstHwc flow(wide.data() + 1, {h, w, 2}, {w * 5, 5, 1});
  PoisonedMap expected(h, w, c), actual(h, w, c);
  run_flow(kernel_table(Variant::kScalar), channels_last(in.data(), h, w, c), flow, expected.view());
  run_flow(kernel_table(GetParam()), channels_last(in.data(), h, w, c), flow, actual.view());
  EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-6, 1e-5), 1.0);
}

TEST_P(WarpSimd, AffineWarpMatchesTheScalarReference) {
  std::uint32_t seed = 70;
  for (auto [h, w, c] : {std::tuple{11, 23, 64}, std::tuple{8, 8, 7}, std::tuple{3, 37, 1}}) {
    const auto in = uniform(static_cast<std::size_t>(h * w * c), seed++);
    for (float angle : {0.0F, 0.3F, -1.2F, 3.0F}) {
      const float ca = std::cos(angle), sa = std::sin(angle);
      const std::array<float, 6> m = {ca, -sa, 2.5F, sa, ca, -1.25F};
      PoisonedMap expected(h + 2, w - 1, c), actual(h + 2, w - 1, c);  // output size differs on purpose
      run_affine(kernel_table(Variant::kScalar), channels_last(in.data(), h, w, c), m, expected.view());
      run_affine(kernel_table(GetParam()), channels_last(in.data(), h, w, c), m, actual.view());
      EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-5, 1e-5), 1.0) << angle;
      EXPECT_EQ(actual.poison_damage(), 0u);
      EXPECT_EQ(actual.unwritten(), 0u);
    }
  }
}

TEST_P(WarpSimd, NoHeapAllocation) {
  ASSERT_TRUE(platform::counting_active());
  const auto in = uniform(16 * 16 * 8, 1);
  const auto flow = uniform(16 * 16 * 2, 2);
  std::vector<float> out(16 * 16 * 8);
  const KernelTable& k = kernel_table(GetParam());
  platform::AllocationScope scope;
  run_flow(k, channels_last(in.data(), 16, 16, 8), channels_last(flow.data(), 16, 16, 2), channels_last(out.data(), 16, 16, 8));
  run_affine(k, channels_last(in.data(), 16, 16, 8), {1, 0, 0.5F, 0, 1, 0.5F}, channels_last(out.data(), 16, 16, 8));
  EXPECT_EQ(scope.count(), 0u);
}

INSTANTIATE_TEST_SUITE_P(Variants, WarpSimd, ::testing::ValuesIn(test::simd_variants()), test::variant_param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(WarpSimd);

}  // namespace
}  // namespace s2d::kernels
