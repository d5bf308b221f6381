#include "s2d/kernels/attention.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "kernel_test_util.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/alloc_counter.hpp"

namespace s2d::kernels {
namespace {

using test::PoisonedMap;
using test::uniform;

struct Scene {
  int h, w, c, agents;
  std::vector<std::vector<float>> features, confidence;
};

Scene make_scene(int h, int w, int c, int agents, std::uint32_t seed, bool with_confidence, float amplitude = 1.0F) {
  Scene s{h, w, c, agents, {}, {}};
  for (int j = 0; j < agents; ++j) {
    s.features.push_back(uniform(static_cast<std::size_t>(h * w * c), seed++, -amplitude, amplitude));
    if (with_confidence) s.confidence.push_back(uniform(static_cast<std::size_t>(h * w), seed++, 0.0F, 1.0F));
  }
  return s;
}

// Textbook attention in double precision, optionally with nn.MultiheadAttention projections.
std::vector<float> textbook(const Scene& s, int heads, const std::vector<float>* in_w = nullptr,
                            const std::vector<float>* in_b = nullptr, const std::vector<float>* out_w = nullptr,
                            const std::vector<float>* out_b = nullptr) {
  const int c = s.c, d = c / heads;
  std::vector<float> out(static_cast<std::size_t>(s.h * s.w * c));
  const auto project = [&](const float* f, int row0, std::vector<double>& dst) {
    dst.assign(static_cast<std::size_t>(c), 0.0);
    for (int o = 0; o < c; ++o) {
      double acc = in_w ? static_cast<double>((*in_b)[static_cast<std::size_t>(row0 + o)]) : 0.0;
      for (int i = 0; i < c; ++i) {
        acc += in_w ? static_cast<double>((*in_w)[static_cast<std::size_t>((row0 + o) * c + i)]) * static_cast<double>(f[i])
                    : (o == i ? static_cast<double>(f[i]) : 0.0);
      }
      dst[static_cast<std::size_t>(o)] = acc;
    }
  };
  for (int cell = 0; cell < s.h * s.w; ++cell) {
    std::vector<double> q, attended(static_cast<std::size_t>(c), 0.0);
    project(&s.features[0][static_cast<std::size_t>(cell * c)], 0, q);
    std::vector<std::vector<double>> k(static_cast<std::size_t>(s.agents)), v(static_cast<std::size_t>(s.agents));
    for (int j = 0; j < s.agents; ++j) {
      project(&s.features[static_cast<std::size_t>(j)][static_cast<std::size_t>(cell * c)], c, k[static_cast<std::size_t>(j)]);
      project(&s.features[static_cast<std::size_t>(j)][static_cast<std::size_t>(cell * c)], 2 * c, v[static_cast<std::size_t>(j)]);
    }
    for (int h = 0; h < heads; ++h) {
      std::vector<double> score(static_cast<std::size_t>(s.agents));
      double top = -1e300, sum = 0.0;
      for (int j = 0; j < s.agents; ++j) {
        double dot = 0.0;
        for (int i = h * d; i < (h + 1) * d; ++i) dot += q[static_cast<std::size_t>(i)] * k[static_cast<std::size_t>(j)][static_cast<std::size_t>(i)];
        score[static_cast<std::size_t>(j)] = dot / std::sqrt(static_cast<double>(d));
        top = std::max(top, score[static_cast<std::size_t>(j)]);
      }
      for (auto& x : score) sum += (x = std::exp(x - top));
      for (int j = 0; j < s.agents; ++j) {
        const double w = s.confidence.empty() ? 1.0 : static_cast<double>(s.confidence[static_cast<std::size_t>(j)][static_cast<std::size_t>(cell)]);
        for (int i = h * d; i < (h + 1) * d; ++i)
          attended[static_cast<std::size_t>(i)] += score[static_cast<std::size_t>(j)] / sum * w * v[static_cast<std::size_t>(j)][static_cast<std::size_t>(i)];
      }
    }
    for (int o = 0; o < c; ++o) {
      double acc = out_w ? static_cast<double>((*out_b)[static_cast<std::size_t>(o)]) : attended[static_cast<std::size_t>(o)];
      if (out_w)
        for (int i = 0; i < c; ++i) acc += static_cast<double>((*out_w)[static_cast<std::size_t>(o * c + i)]) * attended[static_cast<std::size_t>(i)];
      out[static_cast<std::size_t>(cell * c + o)] = static_cast<float>(acc);
    }
  }
  return out;
}

void run(const KernelTable& k, const PackedAttention& plan, const Scene& s, Hwc out, std::vector<float>& scratch) {
  FuseAttentionArgs a;
  a.plan = &plan;
  a.agents = s.agents;
  for (int j = 0; j < s.agents; ++j) {
    const auto uj = static_cast<std::size_t>(j);
    a.features[uj] = channels_last(s.features[uj].data(), s.h, s.w, s.c);
    if (!s.confidence.empty()) a.confidence[uj] = channels_last(s.confidence[uj].data(), s.h, s.w, 1);
  }
  a.output = out;
  a.row_begin = 0;
  a.row_end = s.h;
  scratch.assign(fuse_attention_scratch(s.w, s.c, s.agents), 0.0F);
  a.scratch = scratch;
  fuse_attention(k, a);
}

TEST(AttentionReference, MatchesTextbookWithoutProjections) {
  std::vector<float> scratch;
  for (auto [c, heads, agents, conf] : {std::tuple{16, 1, 3, false}, std::tuple{32, 4, 5, true}, std::tuple{64, 8, 6, true},
                                        std::tuple{8, 2, 1, false}}) {
    const Scene s = make_scene(3, 5, c, agents, 10, conf);
    auto plan = plain_attention(c, heads);
    ASSERT_TRUE(plan.has_value());
    PoisonedMap out(s.h, s.w, c);
    run(kernel_table(Variant::kScalar), *plan, s, out.view(), scratch);
    const auto expected = textbook(s, heads);
    EXPECT_LE(test::worst_ratio(out.cview(), channels_last(expected.data(), s.h, s.w, c), 1e-5, 1e-5), 1.0) << c << " " << heads;
    EXPECT_EQ(out.poison_damage(), 0u);
    EXPECT_EQ(out.unwritten(), 0u);
  }
}

TEST(AttentionReference, SingleAgentReturnsItsValueTimesConfidence) {
  const Scene s = make_scene(2, 2, 8, 1, 3, true);
  auto plan = plain_attention(8, 2);
  ASSERT_TRUE(plan.has_value());
  std::vector<float> out(32), scratch;
  run(kernel_table(Variant::kScalar), *plan, s, channels_last(out.data(), 2, 2, 8), scratch);
  for (std::size_t i = 0; i < out.size(); ++i) EXPECT_NEAR(out[i], s.features[0][i] * s.confidence[0][i / 8], 1e-6);
}

TEST(AttentionReference, MatchesTextbookMultiheadAttentionWithProjections) {
  const int c = 32, heads = 4;
  const Scene s = make_scene(4, 6, c, 4, 20, true);
  const auto in_w = uniform(3 * c * c, 1, -0.2F, 0.2F), in_b = uniform(3 * c, 2), out_w = uniform(c * c, 3, -0.2F, 0.2F),
             out_b = uniform(c, 4);
  platform::Arena arena = std::move(platform::Arena::create(std::size_t{4} << 20)).value();
  auto plan = pack_attention(c, heads, in_w, in_b, out_w, out_b, arena);
  ASSERT_TRUE(plan.has_value()) << plan.error().message;
  PoisonedMap out(s.h, s.w, c);
  std::vector<float> scratch;
  run(kernel_table(Variant::kScalar), *plan, s, out.view(), scratch);
  const auto expected = textbook(s, heads, &in_w, &in_b, &out_w, &out_b);
  EXPECT_LE(test::worst_ratio(out.cview(), channels_last(expected.data(), s.h, s.w, c), 1e-5, 1e-4), 1.0);
  EXPECT_EQ(out.poison_damage(), 0u);
}

// The query's projection alone is all projections with Wk = Wv = Wo = I and no biases but bq.
struct QueryOnly {
  std::vector<float> wq, bq, in_w, in_b, out_w, out_b;
  QueryOnly(int c, std::uint32_t seed)
      : wq(uniform(static_cast<std::size_t>(c * c), seed, -0.3F, 0.3F)),
        bq(uniform(static_cast<std::size_t>(c), seed + 1)),
        in_w(static_cast<std::size_t>(3 * c * c), 0.0F),
        in_b(static_cast<std::size_t>(3 * c), 0.0F),
        out_w(static_cast<std::size_t>(c * c), 0.0F),
        out_b(static_cast<std::size_t>(c), 0.0F) {
    std::copy(wq.begin(), wq.end(), in_w.begin());
    std::copy(bq.begin(), bq.end(), in_b.begin());
    for (int i = 0; i < c; ++i) {
      in_w[static_cast<std::size_t>((c + i) * c + i)] = in_w[static_cast<std::size_t>((2 * c + i) * c + i)] = 1.0F;
      out_w[static_cast<std::size_t>(i * c + i)] = 1.0F;
    }
  }
};

TEST(AttentionReference, MatchesTextbookWithTheQueryProjectionAlone) {
  std::vector<float> scratch;
  for (auto [c, heads, agents] : {std::tuple{32, 1, 5}, std::tuple{16, 4, 3}, std::tuple{8, 2, 1}}) {
    const Scene s = make_scene(3, 7, c, agents, 30, true);
    const QueryOnly p(c, 11);
    platform::Arena arena = std::move(platform::Arena::create(std::size_t{1} << 20)).value();
    auto plan = pack_query_attention(c, heads, p.wq, p.bq, arena);
    ASSERT_TRUE(plan.has_value()) << plan.error().message;
    PoisonedMap out(s.h, s.w, c);
    run(kernel_table(Variant::kScalar), *plan, s, out.view(), scratch);
    const auto expected = textbook(s, heads, &p.in_w, &p.in_b, &p.out_w, &p.out_b);
    EXPECT_LE(test::worst_ratio(out.cview(), channels_last(expected.data(), s.h, s.w, c), 1e-5, 1e-4), 1.0) << c;
    EXPECT_EQ(out.poison_damage(), 0u);
    EXPECT_EQ(out.unwritten(), 0u);
  }
}

TEST(AttentionPack, RejectsBadShapes) {
  EXPECT_FALSE(plain_attention(64, 3).has_value());    // 64 / 3 is not whole
  EXPECT_FALSE(plain_attention(24, 2).has_value());    // head size 12 is not a power of two
  EXPECT_FALSE(plain_attention(512, 8).has_value());   // wider than the kernel takes
  EXPECT_FALSE(plain_attention(64, 32).has_value());   // head size 2
  platform::Arena arena = std::move(platform::Arena::create(1 << 20)).value();
  const auto short_w = uniform(10, 1);
  EXPECT_FALSE(pack_attention(16, 2, short_w, {}, short_w, {}, arena).has_value());
  EXPECT_FALSE(pack_query_attention(16, 2, short_w, {}, arena).has_value());
  const auto square = uniform(16 * 16, 2);
  EXPECT_FALSE(pack_query_attention(16, 2, square, short_w, arena).has_value());  // bias of 10, not 16
  EXPECT_TRUE(pack_query_attention(16, 2, square, {}, arena).has_value());
}

class AttentionSimd : public ::testing::TestWithParam<Variant> {};

TEST_P(AttentionSimd, MatchesTheScalarReference) {
  std::vector<float> scratch;
  std::uint32_t seed = 40;
  for (auto [h, w, c, heads, agents, conf] :
       {std::tuple{3, 13, 64, 1, 5, false}, std::tuple{4, 7, 64, 8, 3, true}, std::tuple{2, 9, 32, 8, 6, true},
        std::tuple{5, 5, 256, 4, 2, false}, std::tuple{1, 17, 16, 4, 4, true}, std::tuple{2, 3, 64, 2, 1, true}}) {
    const Scene s = make_scene(h, w, c, agents, seed, conf);
    seed += 20;
    auto plan = plain_attention(c, heads);
    ASSERT_TRUE(plan.has_value());
    PoisonedMap expected(h, w, c), actual(h, w, c);
    run(kernel_table(Variant::kScalar), *plan, s, expected.view(), scratch);
    run(kernel_table(GetParam()), *plan, s, actual.view(), scratch);
    EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-5, 1e-4), 1.0) << c << " heads " << heads;
    EXPECT_EQ(actual.poison_damage(), 0u);
    EXPECT_EQ(actual.unwritten(), 0u);
  }
}

// One head of 64 channels has a compile-time path per agent count for whole groups of
// cells (a vector's lanes of them); 37 cells a row leave a partial group on every target
// (16, 8 and 4 lanes), which takes the general path.
TEST_P(AttentionSimd, OneHeadOf64ChannelsMatchesTheScalarReferenceForEveryAgentCount) {
  std::vector<float> scratch;
  std::uint32_t seed = 200;
  for (int agents = 1; agents <= kMaxAgents; ++agents) {
    for (const bool conf : {false, true}) {
      const Scene s = make_scene(2, 37, 64, agents, seed, conf);
      seed += 20;
      auto plan = plain_attention(64, 1);
      ASSERT_TRUE(plan.has_value());
      PoisonedMap expected(2, 37, 64), actual(2, 37, 64);
      run(kernel_table(Variant::kScalar), *plan, s, expected.view(), scratch);
      run(kernel_table(GetParam()), *plan, s, actual.view(), scratch);
      EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-5, 1e-4), 1.0) << agents << " agents, conf " << conf;
      EXPECT_EQ(actual.poison_damage(), 0u);
      EXPECT_EQ(actual.unwritten(), 0u);
    }
  }
}

// Heads narrower than a vector take the segmented path: on AVX-512 all four shapes (8 heads
// of 64 channels compile-time per agent count), on AVX2 8 heads of 32 and 4 of 16; the rest
// take the four-cell path there.
TEST_P(AttentionSimd, NarrowHeadsMatchTheScalarReferenceForEveryAgentCount) {
  std::vector<float> scratch;
  std::uint32_t seed = 400;
  for (auto [c, heads] : {std::pair{64, 8}, std::pair{64, 16}, std::pair{32, 8}, std::pair{16, 4}}) {
    for (int agents = 1; agents <= kMaxAgents; ++agents) {
      const Scene s = make_scene(2, 5, c, agents, seed, agents % 2 == 0);
      seed += 20;
      auto plan = plain_attention(c, heads);
      ASSERT_TRUE(plan.has_value());
      PoisonedMap expected(2, 5, c), actual(2, 5, c);
      run(kernel_table(Variant::kScalar), *plan, s, expected.view(), scratch);
      run(kernel_table(GetParam()), *plan, s, actual.view(), scratch);
      EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-5, 1e-4), 1.0)
          << c << " channels, " << heads << " heads, " << agents << " agents";
      EXPECT_EQ(actual.poison_damage(), 0u);
      EXPECT_EQ(actual.unwritten(), 0u);
    }
  }
}

// Outputs aligned to a head but not to a whole vector (a 32-byte offset from a 64-byte
// boundary; 16 bytes too): the segmented path streams whole vectors, so it must see that
// it cannot stream there (an unaligned streaming store faults). It once took the head-sized
// check of the other paths and crashed on scratch rows that happened to sit so.
TEST_P(AttentionSimd, NarrowHeadsWriteOutputsAlignedToLessThanAVector) {
  std::vector<float> scratch;
  for (const std::size_t offset : {std::size_t{8}, std::size_t{4}}) {
    const Scene s = make_scene(2, 5, 64, 5, 500, true);
    auto plan = plain_attention(64, 8);
    ASSERT_TRUE(plan.has_value());
    PoisonedMap expected(2, 5, 64);
    run(kernel_table(Variant::kScalar), *plan, s, expected.view(), scratch);
    std::vector<float> buffer(2 * 5 * 64 + 32, 0.0F);
    const auto address = reinterpret_cast<std::uintptr_t>(buffer.data());
    float* out = buffer.data() + ((64 - address % 64) % 64) / sizeof(float) + offset;
    run(kernel_table(GetParam()), *plan, s, channels_last(out, 2, 5, 64), scratch);
    EXPECT_LE(test::worst_ratio(channels_last<const float>(out, 2, 5, 64), expected.cview(), 1e-5, 1e-4), 1.0)
        << "offset " << offset << " floats";
  }
}

TEST_P(AttentionSimd, LargeScoresStayFinite) {
  const Scene s = make_scene(2, 8, 64, 5, 90, false, 100.0F);  // dot products ~1e4: exp overflows unshifted
  auto plan = plain_attention(64, 1);
  ASSERT_TRUE(plan.has_value());
  std::vector<float> out(2 * 8 * 64), expected(2 * 8 * 64), scratch;
  run(kernel_table(GetParam()), *plan, s, channels_last(out.data(), 2, 8, 64), scratch);
  run(kernel_table(Variant::kScalar), *plan, s, channels_last(expected.data(), 2, 8, 64), scratch);
  for (std::size_t i = 0; i < out.size(); ++i) {
    ASSERT_TRUE(std::isfinite(out[i]));
    EXPECT_NEAR(out[i], expected[i], 1e-3F * std::abs(expected[i]) + 1e-3F);
  }
}

TEST_P(AttentionSimd, WithProjectionsMatchesTheScalarReference) {
  const int c = 64;
  const Scene s = make_scene(3, 11, c, 5, 60, true);
  const auto in_w = uniform(3 * c * c, 5, -0.2F, 0.2F), in_b = uniform(3 * c, 6), out_w = uniform(c * c, 7, -0.2F, 0.2F),
             out_b = uniform(c, 8);
  platform::Arena arena = std::move(platform::Arena::create(std::size_t{4} << 20)).value();
  auto plan = pack_attention(c, 8, in_w, in_b, out_w, out_b, arena);
  ASSERT_TRUE(plan.has_value());
  PoisonedMap expected(s.h, s.w, c), actual(s.h, s.w, c);
  std::vector<float> scratch;
  run(kernel_table(Variant::kScalar), *plan, s, expected.view(), scratch);
  ASSERT_TRUE(platform::counting_active());
  platform::AllocationScope scope;
  FuseAttentionArgs a;
  a.plan = &*plan;
  a.agents = s.agents;
  for (int j = 0; j < s.agents; ++j) {
    const auto uj = static_cast<std::size_t>(j);
    a.features[uj] = channels_last(s.features[uj].data(), s.h, s.w, c);
    a.confidence[uj] = channels_last(s.confidence[uj].data(), s.h, s.w, 1);
  }
  a.output = actual.view();
  a.row_begin = 0;
  a.row_end = s.h;
  a.scratch = scratch;
  fuse_attention(kernel_table(GetParam()), a);
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-5, 1e-4), 1.0);
  EXPECT_EQ(actual.poison_damage(), 0u);
}

TEST_P(AttentionSimd, WithTheQueryProjectionMatchesTheScalarReference) {
  const int c = 32;
  const Scene s = make_scene(4, 13, c, 5, 70, true);
  const QueryOnly p(c, 9);
  platform::Arena arena = std::move(platform::Arena::create(std::size_t{1} << 20)).value();
  auto plan = pack_query_attention(c, 1, p.wq, p.bq, arena);
  ASSERT_TRUE(plan.has_value());
  PoisonedMap expected(s.h, s.w, c), actual(s.h, s.w, c);
  std::vector<float> scratch;
  run(kernel_table(Variant::kScalar), *plan, s, expected.view(), scratch);
  run(kernel_table(GetParam()), *plan, s, actual.view(), scratch);
  EXPECT_LE(test::worst_ratio(actual.cview(), expected.cview(), 1e-5, 1e-4), 1.0);
  EXPECT_EQ(actual.poison_damage(), 0u);
  EXPECT_EQ(actual.unwritten(), 0u);
}

INSTANTIATE_TEST_SUITE_P(Variants, AttentionSimd, ::testing::ValuesIn(test::simd_variants()), test::variant_param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(AttentionSimd);

}  // namespace
}  // namespace s2d::kernels
