#include "s2d/kernels/pooling.hpp"

#include <gtest/gtest.h>

#include "kernel_test_util.hpp"
#include "s2d/kernels/conv.hpp"
#include "s2d/kernels/kernel_table.hpp"

namespace s2d::kernels {
namespace {

using test::PoisonedMap;
using test::uniform;

void run_pool(const KernelTable& k, ConstHwc in, Hwc out, PoolKind kind, int kernel, int stride, int padding) {
  PoolArgs a;
  a.input = in;
  a.output = out;
  a.kind = kind;
  a.kernel = kernel;
  a.stride = stride;
  a.padding = padding;
  a.row_begin = 0;
  a.row_end = static_cast<int>(out.shape(0));
  k.pool(a);
}

void run_resize(const KernelTable& k, ConstHwc in, Hwc out, bool align) {
  ResizeArgs a;
  a.input = in;
  a.output = out;
  a.align_corners = align;
  a.row_begin = 0;
  a.row_end = static_cast<int>(out.shape(0));
  k.resize(a);
}

TEST(PoolReference, MaxAndAverageByHand) {
  // 1 channel, 3 x 4: 0 1 2 3 / 4 5 6 7 / 8 9 10 11
  std::vector<float> in(12);
  for (int i = 0; i < 12; ++i) in[static_cast<std::size_t>(i)] = static_cast<float>(i);
  std::vector<float> out(2);
  run_pool(kernel_table(Variant::kScalar), channels_last(in.data(), 3, 4, 1), channels_last(out.data(), 1, 2, 1),
           PoolKind::kMax, 2, 2, 0);
  EXPECT_EQ(out[0], 5.0F);
  EXPECT_EQ(out[1], 7.0F);
  run_pool(kernel_table(Variant::kScalar), channels_last(in.data(), 3, 4, 1), channels_last(out.data(), 1, 2, 1),
           PoolKind::kAverage, 2, 2, 0);
  EXPECT_EQ(out[0], 2.5F);
  EXPECT_EQ(out[1], 4.5F);
  // 3x3 stride 1 padding 1 at the corner: max ignores the padding, average counts it.
  std::vector<float> corner(12);
  run_pool(kernel_table(Variant::kScalar), channels_last(in.data(), 3, 4, 1), channels_last(corner.data(), 3, 4, 1),
           PoolKind::kMax, 3, 1, 1);
  EXPECT_EQ(corner[0], 5.0F);
  run_pool(kernel_table(Variant::kScalar), channels_last(in.data(), 3, 4, 1), channels_last(corner.data(), 3, 4, 1),
           PoolKind::kAverage, 3, 1, 1);
  EXPECT_FLOAT_EQ(corner[0], (0 + 1 + 4 + 5) / 9.0F);
}

TEST(ResizeReference, BilinearByHand) {
  const std::vector<float> in = {0, 10, 20, 30};  // 1 x 4 x 1
  std::vector<float> out(8);
  run_resize(kernel_table(Variant::kScalar), channels_last(in.data(), 1, 4, 1), channels_last(out.data(), 1, 8, 1), false);
  // align_corners=False: source = (dst + 0.5) / 2 - 0.5, clamped at 0.
  EXPECT_FLOAT_EQ(out[0], 0.0F);
  EXPECT_FLOAT_EQ(out[1], 2.5F);
  EXPECT_FLOAT_EQ(out[2], 7.5F);
  EXPECT_FLOAT_EQ(out[7], 30.0F);
  std::vector<float> aligned(7);
  run_resize(kernel_table(Variant::kScalar), channels_last(in.data(), 1, 4, 1), channels_last(aligned.data(), 1, 7, 1), true);
  EXPECT_FLOAT_EQ(aligned[1], 5.0F);  // source 0.5
  EXPECT_FLOAT_EQ(aligned[6], 30.0F);
}

class PoolingSimd : public ::testing::TestWithParam<Variant> {};

TEST_P(PoolingSimd, PoolMatchesTheScalarReference) {
  for (auto [h, w, c, k, s, p] : {std::tuple{8, 10, 64, 2, 2, 0}, std::tuple{9, 7, 5, 3, 2, 1}, std::tuple{5, 5, 17, 3, 1, 1},
                                  std::tuple{6, 13, 3, 2, 1, 0}}) {
    const auto in = uniform(static_cast<std::size_t>(h * w * c), 3);
    const int oh = conv_out_size(h, k, s, p), ow = conv_out_size(w, k, s, p);
    for (PoolKind kind : {PoolKind::kMax, PoolKind::kAverage}) {
      PoisonedMap expected(oh, ow, c), actual(oh, ow, c);
      run_pool(kernel_table(Variant::kScalar), channels_last(in.data(), h, w, c), expected.view(), kind, k, s, p);
      run_pool(kernel_table(GetParam()), channels_last(in.data(), h, w, c), actual.view(), kind, k, s, p);
      EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-6, 1e-6), 1.0);
      EXPECT_EQ(actual.poison_damage(), 0u);
      EXPECT_EQ(actual.unwritten(), 0u);
    }
  }
}

TEST_P(PoolingSimd, ResizeMatchesTheScalarReference) {
  for (auto [h, w, c, oh, ow] : {std::tuple{6, 9, 64, 12, 18}, std::tuple{7, 5, 3, 3, 11}, std::tuple{1, 4, 17, 2, 8}}) {
    const auto in = uniform(static_cast<std::size_t>(h * w * c), 5);
    for (bool align : {false, true}) {
      PoisonedMap expected(oh, ow, c), actual(oh, ow, c);
      run_resize(kernel_table(Variant::kScalar), channels_last(in.data(), h, w, c), expected.view(), align);
      run_resize(kernel_table(GetParam()), channels_last(in.data(), h, w, c), actual.view(), align);
      EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-6, 1e-5), 1.0);
      EXPECT_EQ(actual.poison_damage(), 0u);
      EXPECT_EQ(actual.unwritten(), 0u);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Variants, PoolingSimd, ::testing::ValuesIn(test::simd_variants()), test::variant_param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(PoolingSimd);

}  // namespace
}  // namespace s2d::kernels
