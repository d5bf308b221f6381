// The perception graph's plumbing on a small profile: the weights contract (names, shapes,
// profile), buffer ownership (no allocation in the forward passes) and input checks. The
// numbers themselves are checked against PyTorch in perception_parity_test.cpp.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "perception_fixtures.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/alloc_counter.hpp"
#include "s2d/runtime/perception/perception_model.hpp"

namespace s2d::runtime::perception {
namespace {

using test::create;
using test::Edit;
using test::sweep;
using test::tiny_profile;
using test::write_weights;

TEST(PerceptionProfile, PaperAndDefaultGeometry) {
  const PerceptionProfile& paper = paper_profile();
  EXPECT_EQ(paper.rows(), 192);
  EXPECT_EQ(paper.cols(), 576);
  EXPECT_EQ(paper.feature_channels, 64);
  EXPECT_TRUE(validate(paper).has_value());
  EXPECT_TRUE(validate(default_profile()).has_value());
  EXPECT_EQ(default_profile().rows(), 96);
  EXPECT_EQ(default_profile().cols(), 288);
  EXPECT_TRUE(find_profile("paper").has_value());
  ASSERT_FALSE(find_profile("huge").has_value());
  EXPECT_NE(find_profile("huge").error().message.find("huge"), std::string::npos);
  PerceptionProfile odd = default_profile();
  odd.grid.x_max = 36.25F;  // 289 columns
  EXPECT_FALSE(validate(odd).has_value());
  PerceptionProfile not_by_four = default_profile();
  not_by_four.grid.x_max = 36.5F;  // 290 columns: even, but H/4 x W/4 has no integer width
  EXPECT_FALSE(validate(not_by_four).has_value());
  not_by_four.deep_blocks = 0;
  EXPECT_TRUE(validate(not_by_four).has_value());
  EXPECT_EQ(profile_signature(default_profile()),
            "grid -36 36 -12 12 -3 1 0.25 P 32 D 32 B 64 blocks 2 Hc 32 heads 1 proj q conf 0 F 64 h 1.8 deep 3 B4 64");
  EXPECT_EQ(profile_signature(paper),
            "grid -36 36 -12 12 -3 1 0.125 P 64 D 64 B 128 blocks 1 Hc 64 heads 1 proj 1 conf 1 F 128 h 1.8");
}

TEST(PerceptionModel, LoadsExactlyTheSpecifiedWeights) {
  auto arena = platform::Arena::create(arena_bytes_for(tiny_profile()));
  ASSERT_TRUE(arena.has_value());
  auto model = create(tiny_profile(), write_weights(tiny_profile()), *arena);
  ASSERT_TRUE(model.has_value()) << model.error().message;
  EXPECT_EQ(model->features().shape(2), 16);
  EXPECT_EQ(model->heatmap().shape(2), kClasses);
  EXPECT_EQ(model->regression().shape(2), kBoxChannels * kClasses);
}

TEST(PerceptionModel, MissingMisShapedAndForeignWeightsAreNamedErrors) {
  const PerceptionProfile p = tiny_profile();
  // The extra tensor: a block one deeper than the profile's, as weights of a deeper backbone carry.
  const std::string deeper = "backbone.down" + std::to_string(p.down_blocks + 1) + ".conv.weight";
  const Edit edits[] = {{Edit::kDrop, "backbone.down1.bn.running_var"}, {Edit::kReshape, "decoder.heatmap.weight"},
                        {Edit::kPoison, "fusion.ffn1.weight"}, {Edit::kExtra, deeper},
                        // The stride-4 stage's tensors are read like the others'.
                        {Edit::kDrop, "backbone.mid.bn.running_mean"}, {Edit::kReshape, "backbone.deep_up.conv.weight"},
                        {Edit::kProfile, "paper"}, {Edit::kNoHeading, kHeadingKey},
                        // One tensor of the fused decoder means the file has one: all of it.
                        {Edit::kDrop, "fused_decoder.regression.bias", Decoders::kEgoAndFused}};
  for (const Edit& edit : edits) {
    auto arena = platform::Arena::create(arena_bytes_for(p));
    ASSERT_TRUE(arena.has_value());
    auto model = create(p, write_weights(p, edit), *arena);
    ASSERT_FALSE(model.has_value());
    const std::string& message = model.error().message;
    EXPECT_NE(message.find(".safetensors"), std::string::npos) << message;
    EXPECT_NE(message.find(edit.name), std::string::npos) << message;
  }
}

TEST(PerceptionModel, ArenaTooSmallIsAnError) {
  auto arena = platform::Arena::create(std::size_t{1} << 16);
  ASSERT_TRUE(arena.has_value());
  auto model = create(tiny_profile(), write_weights(tiny_profile()), *arena);
  ASSERT_FALSE(model.has_value());
  EXPECT_NE(model.error().message.find("arena"), std::string::npos) << model.error().message;
}

TEST(PerceptionModel, ForwardPassesAllocateNothing) {
  ASSERT_TRUE(platform::counting_active());
  const PerceptionProfile p = tiny_profile();
  auto arena = platform::Arena::create(arena_bytes_for(p));
  ASSERT_TRUE(arena.has_value());
  auto model = create(p, write_weights(p, {Edit::kNone, {}, Decoders::kEgoAndFused}), *arena);
  ASSERT_TRUE(model.has_value()) << model.error().message;
  arena->seal();
  const std::vector<float> points = sweep(3000, 1);
  // The supporters' maps are the caller's (the receive path's buffers); here one copy.
  std::vector<float> supporter(static_cast<std::size_t>(model->features().size()));
  std::vector<float> supporter_conf(static_cast<std::size_t>(model->confidence().size()));
  const std::int64_t h = p.rows(), w = p.cols(), d = p.feature_channels;
  kernels::ConstHwc maps[5], confs[5];
  for (int frame = 0; frame < 3; ++frame) {
    const platform::AllocationScope scope;
    ASSERT_TRUE(model->encode(points, points.size() / 4).is_ok());
    ASSERT_TRUE(model->decode(model->features()).is_ok());
    if (frame == 0) {
      std::memcpy(supporter.data(), model->features().data(), supporter.size() * sizeof(float));
      std::memcpy(supporter_conf.data(), model->confidence().data(), supporter_conf.size() * sizeof(float));
    }
    maps[0] = model->features();
    confs[0] = model->confidence();
    for (int j = 1; j < 5; ++j) {
      maps[j] = kernels::channels_last<const float>(supporter.data(), h, w, d);
      confs[j] = kernels::channels_last<const float>(supporter_conf.data(), h, w, 1);
    }
    const FusionInputs inputs{5, maps, confs};
    ASSERT_TRUE(model->fuse_attention(inputs).is_ok());
    ASSERT_TRUE(model->decode_fused().is_ok());
    ASSERT_TRUE(model->fuse_max(inputs).is_ok());
    ASSERT_TRUE(model->decode(model->fused()).is_ok());
    if (frame > 0) {
      EXPECT_EQ(scope.count(), 0u) << "frame " << frame;
    }
  }
  EXPECT_GT(model->pillar_stats().pillars, 0u);
  EXPECT_LE(model->detections().size(), static_cast<std::size_t>(p.max_detections));
  EXPECT_EQ(arena->failed_allocations(), 0u);
}

// The ego and four copies of its own map as supporters, at a confidence of 0.25: the fused
// map must change with the confidence maps exactly when the profile weights by them.
TEST(PerceptionModel, WeighsTheAttentionByConfidenceOnlyWhereTheProfileSaysSo) {
  for (const bool weighted : {true, false}) {
    PerceptionProfile p = tiny_profile();
    p.attention_confidence = weighted;
    auto arena = platform::Arena::create(arena_bytes_for(p));
    ASSERT_TRUE(arena.has_value());
    auto model = create(p, write_weights(p), *arena);
    ASSERT_TRUE(model.has_value()) << model.error().message;
    const std::vector<float> points = sweep(3000, 2);
    ASSERT_TRUE(model->encode(points, points.size() / 4).is_ok());
    const std::vector<float> features(model->features().data(), model->features().data() + model->features().size());
    const std::vector<float> quarter(static_cast<std::size_t>(p.rows() * p.cols()), 0.25F);
    kernels::ConstHwc maps[5], confs[5];
    for (int j = 0; j < 5; ++j) {
      maps[j] = kernels::channels_last<const float>(features.data(), p.rows(), p.cols(), p.feature_channels);
      if (j > 0) confs[j] = kernels::channels_last<const float>(quarter.data(), p.rows(), p.cols(), 1);
    }
    ASSERT_TRUE(model->fuse_attention(FusionInputs{5, maps, confs}).is_ok());
    const std::vector<float> with(model->fused().data(), model->fused().data() + model->fused().size());
    ASSERT_TRUE(model->fuse_attention(FusionInputs{5, maps, {}}).is_ok());
    const std::vector<float> without(model->fused().data(), model->fused().data() + model->fused().size());
    EXPECT_EQ(with == without, !weighted) << "attention_confidence " << weighted;
  }
}

// decode_fused() is decode(fused()) exactly when the weights have no decoder of the fused
// map's own.
TEST(PerceptionModel, DecodesTheFusedMapWithItsOwnDecoderWhereTheWeightsHaveOne) {
  const PerceptionProfile p = tiny_profile();
  for (const Decoders decoders : {Decoders::kEgoOnly, Decoders::kEgoAndFused}) {
    auto arena = platform::Arena::create(arena_bytes_for(p));
    ASSERT_TRUE(arena.has_value());
    auto model = create(p, write_weights(p, {Edit::kNone, {}, decoders}), *arena);
    ASSERT_TRUE(model.has_value()) << model.error().message;
    const bool own = decoders == Decoders::kEgoAndFused;
    EXPECT_EQ(model->has_fused_decoder(), own);
    const std::vector<float> points = sweep(3000, 3);
    ASSERT_TRUE(model->encode(points, points.size() / 4).is_ok());
    const std::vector<float> features(model->features().data(), model->features().data() + model->features().size());
    kernels::ConstHwc maps[2];
    for (auto& m : maps) m = kernels::channels_last<const float>(features.data(), p.rows(), p.cols(), p.feature_channels);
    ASSERT_TRUE(model->fuse_attention(FusionInputs{2, maps, {}}).is_ok());
    const auto heads = [&] {
      std::vector<float> out(model->heatmap().data(), model->heatmap().data() + model->heatmap().size());
      out.insert(out.end(), model->regression().data(), model->regression().data() + model->regression().size());
      return out;
    };
    ASSERT_TRUE(model->decode(model->fused()).is_ok());
    const std::vector<float> ego_heads = heads();
    ASSERT_TRUE(model->decode_fused().is_ok());
    EXPECT_EQ(heads() == ego_heads, !own) << "fused decoder " << own;
  }
}

// decode_near() finds the box the full decode has at the best of the 3 x 3 cells around a
// point, in the grid's interior and at its edges and corners, and leaves the model's
// outputs as they were.
TEST(PerceptionModel, DecodesNearAPointAsTheFullDecodeDoes) {
  const PerceptionProfile p = tiny_profile();
  auto arena = platform::Arena::create(arena_bytes_for(p));
  ASSERT_TRUE(arena.has_value());
  auto model = create(p, write_weights(p), *arena);
  ASSERT_TRUE(model.has_value()) << model.error().message;
  const std::vector<float> points = sweep(3000, 4);
  ASSERT_TRUE(model->encode(points, points.size() / 4).is_ok());
  ASSERT_TRUE(model->decode(model->features()).is_ok());
  const std::vector<float> heat(model->heatmap().data(), model->heatmap().data() + model->heatmap().size());
  const std::vector<float> reg(model->regression().data(), model->regression().data() + model->regression().size());
  const std::int64_t H = p.rows(), W = p.cols();
  const auto full_heat = kernels::channels_last<const float>(heat.data(), H, W, kClasses);
  const auto full_reg = kernels::channels_last<const float>(reg.data(), H, W, kBoxChannels * kClasses);
  const kernels::BoxGeometry geometry{p.grid.x_min, p.grid.y_min, p.grid.cell};
  const std::size_t detections = model->detections().size();
  int compared = 0;
  for (const auto& [row, col] : {std::pair<std::int64_t, std::int64_t>{H / 2, W / 2}, {0, 0}, {H - 1, W - 1}, {0, W / 3},
                                {H - 1, 1}, {H / 3, 0}, {2, W - 2}}) {
    for (int cls = 0; cls < kClasses; ++cls) {
      kernels::Candidate best{-1.0F, 0, cls};
      for (std::int64_t r = std::max<std::int64_t>(0, row - 1); r <= std::min(H - 1, row + 1); ++r) {
        for (std::int64_t c = std::max<std::int64_t>(0, col - 1); c <= std::min(W - 1, col + 1); ++c) {
          const float score = 1.0F / (1.0F + std::exp(-full_heat(r, c, cls)));
          if (score > best.score) best = {score, static_cast<std::int32_t>(r * W + c), cls};
        }
      }
      const float x = p.grid.x_min + (static_cast<float>(col) + 0.3F) * p.grid.cell;
      const float y = p.grid.y_min + (static_cast<float>(row) + 0.6F) * p.grid.cell;
      const auto near = model->decode_near(model->features(), x, y, cls);
      if (best.score < p.min_score) {
        EXPECT_FALSE(near.has_value()) << row << "," << col << " class " << cls;
        continue;
      }
      ASSERT_TRUE(near.has_value()) << row << "," << col << " class " << cls;
      kernels::Detection expected;
      kernels::decode_boxes(std::span(&best, 1), full_reg, geometry, std::span(&expected, 1));
      EXPECT_NEAR(near->x, expected.x, 1e-4F);
      EXPECT_NEAR(near->y, expected.y, 1e-4F);
      EXPECT_NEAR(near->yaw, expected.yaw, 1e-4F);
      EXPECT_NEAR(near->length, expected.length, 1e-4F);
      EXPECT_NEAR(near->score, expected.score, 1e-5F);
      EXPECT_EQ(near->cls, cls);
      ++compared;
    }
  }
  EXPECT_GT(compared, 10) << "random weights should score most cells above min_score";
  EXPECT_FALSE(model->decode_near(model->features(), p.grid.x_max + 0.1F, 0.0F, 0).has_value());
  EXPECT_FALSE(model->decode_near(model->features(), std::nanf(""), 0.0F, 0).has_value());
  EXPECT_FALSE(model->decode_near(model->features(), 0.0F, 0.0F, kClasses).has_value());
  EXPECT_TRUE(std::equal(heat.begin(), heat.end(), model->heatmap().data()));
  EXPECT_EQ(model->detections().size(), detections);
}

TEST(PerceptionModel, RejectsMisShapedInputs) {
  const PerceptionProfile p = tiny_profile();
  auto arena = platform::Arena::create(arena_bytes_for(p));
  ASSERT_TRUE(arena.has_value());
  auto model = create(p, write_weights(p), *arena);
  ASSERT_TRUE(model.has_value()) << model.error().message;
  std::vector<float> wrong(static_cast<std::size_t>(p.rows() * p.cols() * 8));
  EXPECT_EQ(model->decode(kernels::channels_last<const float>(wrong.data(), p.rows(), p.cols(), 8)).code(),
            platform::Errc::kInvalidArgument);
  const kernels::ConstHwc maps[1] = {kernels::channels_last<const float>(wrong.data(), p.rows(), p.cols(), 8)};
  EXPECT_EQ(model->fuse_attention({1, maps, {}}).code(), platform::Errc::kInvalidArgument);
  EXPECT_EQ(model->fuse_max({0, maps, {}}).code(), platform::Errc::kInvalidArgument);
  const std::vector<float> points(7);
  EXPECT_EQ(model->encode(points, 2).code(), platform::Errc::kInvalidArgument);
}

}  // namespace
}  // namespace s2d::runtime::perception
