#include "s2d/kernels/conv.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "kernel_test_util.hpp"
#include "s2d/kernels/kernel_table.hpp"

namespace s2d::kernels {
namespace {

using test::PoisonedMap;
using test::uniform;

platform::Arena make_arena() { return std::move(platform::Arena::create(std::size_t{64} << 20)).value(); }

float apply(float v, Activation a, float slope) {
  switch (a) {
    case Activation::kNone: return v;
    case Activation::kRelu: return std::max(v, 0.0F);
    case Activation::kPrelu: return v > 0 ? v : v * slope;
    case Activation::kSigmoid: return 1.0F / (1.0F + std::exp(-v));
  }
  return v;
}

// Textbook PyTorch Conv2d over channel-concatenated inputs, NCHW arithmetic on HWC storage,
// in double precision.
std::vector<float> textbook_conv2d(const std::vector<std::vector<float>>& inputs, int h, int w, const Conv2dSpec& s,
                                   const std::vector<float>& weight, const std::vector<float>& bias, int& out_h,
                                   int& out_w, const std::vector<float>& slopes = {}) {
  const int in_c = std::accumulate(s.source_channels.begin(), s.source_channels.end(), 0);
  out_h = conv_out_size(h, s.kernel_h, s.stride, s.pad_h);
  out_w = conv_out_size(w, s.kernel_w, s.stride, s.pad_w);
  std::vector<float> out(static_cast<std::size_t>(out_h * out_w * s.out_channels));
  for (int oy = 0; oy < out_h; ++oy)
    for (int ox = 0; ox < out_w; ++ox)
      for (int co = 0; co < s.out_channels; ++co) {
        double acc = bias.empty() ? 0.0 : static_cast<double>(bias[static_cast<std::size_t>(co)]);
        int base = 0;
        for (std::size_t src = 0; src < inputs.size(); ++src) {
          const int c_src = s.source_channels[src];
          for (int ci = 0; ci < c_src; ++ci)
            for (int ky = 0; ky < s.kernel_h; ++ky)
              for (int kx = 0; kx < s.kernel_w; ++kx) {
                const int iy = oy * s.stride - s.pad_h + ky;
                const int ix = ox * s.stride - s.pad_w + kx;
                if (iy < 0 || iy >= h || ix < 0 || ix >= w) continue;
                const double x = inputs[src][static_cast<std::size_t>((iy * w + ix) * c_src + ci)];
                const double wt =
                    weight[static_cast<std::size_t>(((co * in_c + base + ci) * s.kernel_h + ky) * s.kernel_w + kx)];
                acc += x * wt;
              }
          base += c_src;
        }
        const float slope = slopes.empty() ? 0.0F : slopes[slopes.size() == 1 ? 0 : static_cast<std::size_t>(co)];
        out[static_cast<std::size_t>((oy * out_w + ox) * s.out_channels + co)] =
            apply(static_cast<float>(acc), s.activation, slope);
      }
  return out;
}

std::vector<float> textbook_conv_transpose(const std::vector<float>& in, int h, int w, int in_c, int out_c, int k,
                                           int p, const std::vector<float>& weight, const std::vector<float>& bias,
                                           int& out_h, int& out_w) {
  out_h = 2 * (h - 1) - 2 * p + k;
  out_w = 2 * (w - 1) - 2 * p + k;
  std::vector<double> acc(static_cast<std::size_t>(out_h * out_w * out_c), 0.0);
  for (int iy = 0; iy < h; ++iy)
    for (int ix = 0; ix < w; ++ix)
      for (int ci = 0; ci < in_c; ++ci)
        for (int co = 0; co < out_c; ++co)
          for (int ky = 0; ky < k; ++ky)
            for (int kx = 0; kx < k; ++kx) {
              const int oy = iy * 2 - p + ky;
              const int ox = ix * 2 - p + kx;
              if (oy < 0 || oy >= out_h || ox < 0 || ox >= out_w) continue;
              acc[static_cast<std::size_t>((oy * out_w + ox) * out_c + co)] +=
                  static_cast<double>(in[static_cast<std::size_t>((iy * w + ix) * in_c + ci)]) *
                  static_cast<double>(weight[static_cast<std::size_t>(((ci * out_c + co) * k + ky) * k + kx)]);
            }
  std::vector<float> out(acc.size());
  for (std::size_t i = 0; i < acc.size(); ++i) {
    out[i] = static_cast<float>(acc[i] + (bias.empty() ? 0.0 : static_cast<double>(bias[i % static_cast<std::size_t>(out_c)])));
  }
  return out;
}

ConstHwc view_of(const std::vector<float>& v, int h, int w, int c) { return channels_last(v.data(), h, w, c); }

void run_conv(const KernelTable& k, const PackedConv& plan, const std::vector<ConstHwc>& sources, Hwc out) {
  ConvArgs args;
  args.plan = &plan;
  for (std::size_t s = 0; s < sources.size(); ++s) args.sources[s] = sources[s];
  args.output = out;
  args.row_begin = 0;
  args.row_end = static_cast<int>(out.shape(0));
  k.conv(args);
}

struct Case {
  int h, w;
  std::vector<int> channels;
  int out_c, k, stride, pad;
  Activation act = Activation::kNone;
};

const std::vector<Case>& cases() {
  static const std::vector<Case> all = {
      {9, 11, {8}, 16, 3, 1, 1},                       // the common 3x3 / pad 1
      {7, 13, {5}, 24, 3, 2, 1, Activation::kRelu},    // stride 2, odd channel counts, tail block
      {6, 6, {16}, 3, 1, 1, 0},                        // 1x1 to few channels (a head)
      {10, 5, {3, 4}, 20, 3, 1, 1, Activation::kSigmoid},  // two concatenated sources
      {8, 9, {6}, 40, 5, 1, 2, Activation::kPrelu},    // 5x5, three blocks
      {5, 17, {64}, 64, 3, 1, 1, Activation::kRelu},   // the backbone shape, small
      {4, 4, {7}, 33, 3, 2, 0},                        // no padding, stride 2
      {1, 1, {2}, 5, 3, 1, 1},                         // a single pixel: every tap but the centre is padding
  };
  return all;
}

std::vector<std::vector<float>> random_inputs(const Case& c, std::uint32_t seed) {
  std::vector<std::vector<float>> inputs;
  for (int ch : c.channels) inputs.push_back(uniform(static_cast<std::size_t>(c.h * c.w * ch), seed++));
  return inputs;
}

Conv2dSpec spec_of(const Case& c) {
  Conv2dSpec s;
  s.source_channels = c.channels;
  s.out_channels = c.out_c;
  s.kernel_h = s.kernel_w = c.k;
  s.stride = c.stride;
  s.pad_h = s.pad_w = c.pad;
  s.activation = c.act;
  return s;
}

TEST(ConvReference, MatchesTextbookConv2d) {
  const KernelTable& scalar = kernel_table(Variant::kScalar);
  std::uint32_t seed = 1;
  for (const Case& c : cases()) {
    platform::Arena arena = make_arena();
    const Conv2dSpec spec = spec_of(c);
    const int in_c = std::accumulate(c.channels.begin(), c.channels.end(), 0);
    const auto weight = uniform(static_cast<std::size_t>(c.out_c * in_c * c.k * c.k), seed++, -0.3F, 0.3F);
    const auto bias = uniform(static_cast<std::size_t>(c.out_c), seed++);
    const auto slopes = uniform(static_cast<std::size_t>(c.out_c), seed++, 0.0F, 0.5F);
    ConvWeights w{weight, bias, nullptr, c.act == Activation::kPrelu ? std::span<const float>(slopes) : std::span<const float>()};
    auto plan = pack_conv2d(spec, w, arena);
    ASSERT_TRUE(plan.has_value()) << plan.error().message;
    const auto inputs = random_inputs(c, seed++);
    int oh = 0, ow = 0;
    const auto expected = textbook_conv2d(inputs, c.h, c.w, spec, weight, bias, oh, ow,
                                          c.act == Activation::kPrelu ? slopes : std::vector<float>{});
    PoisonedMap out(oh, ow, c.out_c);
    std::vector<ConstHwc> sources;
    for (std::size_t s = 0; s < inputs.size(); ++s) sources.push_back(view_of(inputs[s], c.h, c.w, c.channels[s]));
    run_conv(scalar, *plan, sources, out.view());
    EXPECT_LE(test::worst_ratio(out.cview(), view_of(expected, oh, ow, c.out_c), 1e-5, 1e-5), 1.0)
        << c.h << "x" << c.w << " k" << c.k << " s" << c.stride;
    EXPECT_EQ(out.poison_damage(), 0u);
    EXPECT_EQ(out.unwritten(), 0u);
  }
}

TEST(ConvReference, BatchNormIsFoldedIntoWeightsAndBias) {
  platform::Arena arena = make_arena();
  Conv2dSpec spec;
  spec.source_channels = {4};
  spec.out_channels = 6;
  const auto weight = uniform(6 * 4 * 9, 3);
  const auto bias = uniform(6, 4);
  const auto gamma = uniform(6, 5, 0.5F, 2.0F), beta = uniform(6, 6), mean = uniform(6, 7), var = uniform(6, 8, 0.1F, 2.0F);
  BatchNorm bn{gamma, beta, mean, var, 1e-5F};
  auto plan = pack_conv2d(spec, {weight, bias, &bn, {}}, arena);
  ASSERT_TRUE(plan.has_value());
  const auto input = uniform(5 * 5 * 4, 9);
  int oh = 0, ow = 0;
  auto expected = textbook_conv2d({input}, 5, 5, spec, weight, bias, oh, ow);
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const std::size_t c = i % 6;
    expected[i] = (expected[i] - mean[c]) / std::sqrt(var[c] + 1e-5F) * gamma[c] + beta[c];
  }
  PoisonedMap out(oh, ow, 6);
  run_conv(kernel_table(Variant::kScalar), *plan, {view_of(input, 5, 5, 4)}, out.view());
  EXPECT_LE(test::worst_ratio(out.cview(), view_of(expected, oh, ow, 6), 1e-5, 1e-5), 1.0);
}

TEST(ConvReference, TemporalConvolutionOverFrames) {
  platform::Arena arena = make_arena();
  const int frames = 5, c_in = 6, c_out = 10, h = 4, w = 7;
  const auto weight = uniform(static_cast<std::size_t>(c_out * c_in * frames), 11);
  const auto bias = uniform(static_cast<std::size_t>(c_out), 12);
  auto plan = pack_temporal_conv(frames, c_in, c_out, Activation::kRelu, {weight, bias, nullptr, {}}, arena);
  ASSERT_TRUE(plan.has_value()) << plan.error().message;
  std::vector<std::vector<float>> seq;
  std::vector<ConstHwc> sources;
  for (int t = 0; t < frames; ++t) seq.push_back(uniform(static_cast<std::size_t>(h * w * c_in), 20 + static_cast<std::uint32_t>(t)));
  for (const auto& f : seq) sources.push_back(view_of(f, h, w, c_in));
  PoisonedMap out(h, w, c_out);
  run_conv(kernel_table(Variant::kScalar), *plan, sources, out.view());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int co = 0; co < c_out; ++co) {
        double acc = static_cast<double>(bias[static_cast<std::size_t>(co)]);
        for (int t = 0; t < frames; ++t)
          for (int ci = 0; ci < c_in; ++ci)
            acc += static_cast<double>(seq[static_cast<std::size_t>(t)][static_cast<std::size_t>((y * w + x) * c_in + ci)]) *
                   static_cast<double>(weight[static_cast<std::size_t>((co * c_in + ci) * frames + t)]);
        EXPECT_NEAR(out.cview()(y, x, co), std::max(acc, 0.0), 1e-5);
      }
  EXPECT_EQ(out.poison_damage(), 0u);
}

void run_transpose(const KernelTable& k, const PackedConvTranspose& plan, ConstHwc in, Hwc out) {
  for (int py = 0; py < 2; ++py)
    for (int px = 0; px < 2; ++px)
      run_conv(k, plan.phases[static_cast<std::size_t>(2 * py + px)], {in}, conv_transpose_phase_view(out, py, px));
}

TEST(ConvReference, TransposedConvolutionByPhases) {
  struct T {
    int h, w, in_c, out_c, k, p;
  };
  for (const T& t : {T{5, 7, 8, 16, 4, 1}, T{3, 4, 5, 3, 2, 0}, T{6, 5, 16, 20, 4, 1}, T{1, 1, 3, 4, 4, 1}}) {
    platform::Arena arena = make_arena();
    const auto weight = uniform(static_cast<std::size_t>(t.in_c * t.out_c * t.k * t.k), 31);
    const auto bias = uniform(static_cast<std::size_t>(t.out_c), 32);
    auto plan = pack_conv_transpose2d(t.in_c, t.out_c, t.k, t.p, Activation::kNone, {weight, bias, nullptr, {}}, arena);
    ASSERT_TRUE(plan.has_value()) << plan.error().message;
    const auto input = uniform(static_cast<std::size_t>(t.h * t.w * t.in_c), 33);
    int oh = 0, ow = 0;
    const auto expected = textbook_conv_transpose(input, t.h, t.w, t.in_c, t.out_c, t.k, t.p, weight, bias, oh, ow);
    ASSERT_EQ(oh, plan->out_size(t.h));
    PoisonedMap out(oh, ow, t.out_c);
    run_transpose(kernel_table(Variant::kScalar), *plan, view_of(input, t.h, t.w, t.in_c), out.view());
    EXPECT_LE(test::worst_ratio(out.cview(), view_of(expected, oh, ow, t.out_c), 1e-5, 1e-5), 1.0) << t.k << " " << t.h;
    EXPECT_EQ(out.poison_damage(), 0u);
    EXPECT_EQ(out.unwritten(), 0u);
  }
}

TEST(ConvPack, RejectsInconsistentLayers) {
  platform::Arena arena = make_arena();
  Conv2dSpec spec;
  spec.source_channels = {4};
  spec.out_channels = 8;
  const auto weight = uniform(8 * 4 * 9, 1);
  const auto short_weight = uniform(10, 1);
  EXPECT_NE(pack_conv2d(spec, {short_weight, {}, nullptr, {}}, arena).error().message.find("[out][in][kh][kw] needs 288"),
            std::string::npos);
  const auto bad_bias = uniform(3, 1);
  EXPECT_NE(pack_conv2d(spec, {weight, bad_bias, nullptr, {}}, arena).error().message.find("bias has 3 values"),
            std::string::npos);
  spec.activation = Activation::kPrelu;
  EXPECT_NE(pack_conv2d(spec, {weight, {}, nullptr, {}}, arena).error().message.find("PReLU needs"), std::string::npos);
  spec.activation = Activation::kNone;
  spec.source_channels = {0};
  EXPECT_NE(pack_conv2d(spec, {{}, {}, nullptr, {}}, arena).error().message.find("channels"), std::string::npos);
  spec.source_channels = {1, 1, 1, 1, 1, 1, 1, 1};
  spec.kernel_h = spec.kernel_w = 3;
  const auto many = uniform(8 * 8 * 9, 1);
  EXPECT_NE(pack_conv2d(spec, {many, {}, nullptr, {}}, arena).error().message.find("taps"), std::string::npos);
  EXPECT_FALSE(pack_conv_transpose2d(4, 4, 4, 4, Activation::kNone, {weight, {}, nullptr, {}}, arena).has_value());
  platform::Arena tiny = std::move(platform::Arena::create(4096)).value();
  spec.source_channels = {4};
  spec.out_channels = 64;  // 4 blocks x 9 taps x 4 channels x 16 floats: 9 KiB
  const auto big = uniform(64 * 4 * 9, 1);
  EXPECT_NE(pack_conv2d(spec, {big, {}, nullptr, {}}, tiny).error().message.find("arena too small"), std::string::npos);
}

class ConvSimd : public ::testing::TestWithParam<Variant> {};

TEST_P(ConvSimd, MatchesTheScalarReference) {
  const KernelTable& simd = kernel_table(GetParam());
  const KernelTable& scalar = kernel_table(Variant::kScalar);
  std::uint32_t seed = 100;
  for (const Case& c : cases()) {
    platform::Arena arena = make_arena();
    const int in_c = std::accumulate(c.channels.begin(), c.channels.end(), 0);
    const auto weight = uniform(static_cast<std::size_t>(c.out_c * in_c * c.k * c.k), seed++, -0.3F, 0.3F);
    const auto bias = uniform(static_cast<std::size_t>(c.out_c), seed++);
    const auto slopes = uniform(static_cast<std::size_t>(c.out_c), seed++, 0.0F, 0.5F);
    auto plan = pack_conv2d(spec_of(c), {weight, bias, nullptr, c.act == Activation::kPrelu ? std::span<const float>(slopes) : std::span<const float>()},
                            arena);
    ASSERT_TRUE(plan.has_value());
    const auto inputs = random_inputs(c, seed++);
    std::vector<ConstHwc> sources;
    for (std::size_t s = 0; s < inputs.size(); ++s) sources.push_back(view_of(inputs[s], c.h, c.w, c.channels[s]));
    const int oh = conv_out_size(c.h, c.k, c.stride, c.pad), ow = conv_out_size(c.w, c.k, c.stride, c.pad);
    PoisonedMap expected(oh, ow, c.out_c), actual(oh, ow, c.out_c);
    run_conv(scalar, *plan, sources, expected.view());
    run_conv(simd, *plan, sources, actual.view());
    // FMA contraction and summation order differ from the scalar loops: relative 1e-5
    // on sums of up to 576 products of magnitude <= 0.3.
    EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-5, 1e-5), 1.0) << c.h << "x" << c.w << " k" << c.k;
    EXPECT_EQ(actual.poison_damage(), 0u);
    EXPECT_EQ(actual.unwritten(), 0u);
  }
}

TEST_P(ConvSimd, TransposedMatchesTheScalarReference) {
  platform::Arena arena = make_arena();
  const auto weight = uniform(16 * 24 * 16, 7);
  const auto bias = uniform(24, 8);
  auto plan = pack_conv_transpose2d(16, 24, 4, 1, Activation::kPrelu, {weight, bias, nullptr, bias}, arena);
  ASSERT_TRUE(plan.has_value());
  const auto input = uniform(7 * 9 * 16, 9);
  PoisonedMap expected(14, 18, 24), actual(14, 18, 24);
  run_transpose(kernel_table(Variant::kScalar), *plan, view_of(input, 7, 9, 16), expected.view());
  run_transpose(kernel_table(GetParam()), *plan, view_of(input, 7, 9, 16), actual.view());
  EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-5, 1e-5), 1.0);
  EXPECT_EQ(actual.poison_damage(), 0u);
}

TEST_P(ConvSimd, RowRangesComposeToTheWholeOutput) {
  platform::Arena arena = make_arena();
  Conv2dSpec spec;
  spec.source_channels = {12};
  spec.out_channels = 20;
  const auto weight = uniform(20 * 12 * 9, 3);
  auto plan = pack_conv2d(spec, {weight, {}, nullptr, {}}, arena);
  ASSERT_TRUE(plan.has_value());
  const auto input = uniform(11 * 10 * 12, 4);
  PoisonedMap whole(11, 10, 20), parts(11, 10, 20);
  const KernelTable& k = kernel_table(GetParam());
  run_conv(k, *plan, {view_of(input, 11, 10, 12)}, whole.view());
  for (auto [begin, end] : {std::pair{0, 4}, std::pair{4, 5}, std::pair{5, 11}}) {
    ConvArgs args;
    args.plan = &*plan;
    args.sources[0] = view_of(input, 11, 10, 12);
    args.output = parts.view();
    args.row_begin = begin;
    args.row_end = end;
    k.conv(args);
  }
  EXPECT_EQ(test::worst_ratio(parts.cview(), whole.cview(), 0.0, 0.0 + 1e-30), 0.0);  // bit-identical
}

INSTANTIATE_TEST_SUITE_P(Variants, ConvSimd, ::testing::ValuesIn(test::simd_variants()), test::variant_param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(ConvSimd);

TEST(Variants, EveryTableHasEveryKernel) {
  for (Variant v : supported_variants()) {
    EXPECT_TRUE(kernel_table(v).complete()) << variant_name(v);
    EXPECT_EQ(kernel_table(v).variant, v);
  }
}

TEST(Variants, ScalarIsAlwaysThereAndLast) {
  const auto variants = supported_variants();
  ASSERT_FALSE(variants.empty());
  EXPECT_EQ(variants.back(), Variant::kScalar);
  EXPECT_EQ(kernel_table(Variant::kScalar).variant, Variant::kScalar);
  EXPECT_EQ(*parse_variant("scalar"), Variant::kScalar);
  EXPECT_EQ(*parse_variant("auto"), best_variant());
  EXPECT_FALSE(parse_variant("sse9").has_value());
#if defined(__x86_64__)
  EXPECT_FALSE(parse_variant("neon").has_value());
#elif defined(__aarch64__)
  // Every AArch64 core has Advanced SIMD: the NEON tables must be there and chosen.
  EXPECT_EQ(best_variant(), Variant::kNeon);
#endif
}

}  // namespace
}  // namespace s2d::kernels
