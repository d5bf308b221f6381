// The perception graph's plumbing on a small profile: the weights contract (names, shapes,
// profile), buffer ownership (no allocation in the forward passes) and input checks. The
// numbers themselves are checked against PyTorch in perception_parity_test.cpp.

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/alloc_counter.hpp"
#include "s2d/runtime/perception/perception_model.hpp"
#include "test_paths.hpp"

namespace s2d::runtime::perception {
namespace {

PerceptionProfile tiny_profile() {
  PerceptionProfile p = default_profile();
  p.name = "tiny";
  p.grid.x_min = -4.0F;
  p.grid.x_max = 4.0F;
  p.grid.y_min = -2.0F;
  p.grid.y_max = 2.0F;
  p.grid.max_pillars = 300;
  p.pillar_channels = 8;
  p.feature_channels = 16;
  p.down_channels = 16;
  p.deep_channels = 16;
  p.head_channels = 8;
  p.ffn_channels = 16;
  p.attention_heads = 2;
  p.attention_projections = kernels::AttentionProjections::kAll;  // the default profile's parity test covers kQuery
  p.attention_confidence = true;                                  // and its fusion without confidence weights
  p.max_candidates = 32;
  p.max_detections = 16;
  return p;
}

// One thing wrong with a weights file, about the tensor (or profile) `name`.
struct Edit {
  enum Kind : std::uint8_t {
    kNone,
    kDrop,     // leave the tensor out
    kReshape,  // one more element along its first axis
    kPoison,   // a NaN in it
    kExtra,    // a tensor the graph does not read
    kProfile,    // metadata profile name
    kNoHeading,  // no metadata `heading`: a file that regresses the yaw itself
  };
  Kind kind = kNone;
  std::string name;
  Decoders decoders = Decoders::kEgoOnly;
};

std::string write_weights(const PerceptionProfile& profile, const Edit& edit = {}) {
  static int serial = 0;
  static const std::filesystem::path dir = test::scratch_dir("perception");
  std::string file = std::to_string(serial++);
  file.append(".safetensors");
  const std::string path = (dir / file).string();
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> uniform(-0.3F, 0.3F);
  std::vector<std::vector<float>> storage;
  std::vector<TensorToWrite> tensors;
  for (WeightSpec spec : weight_specs(profile, edit.decoders)) {
    if (edit.kind == Edit::kDrop && spec.name == edit.name) continue;
    if (edit.kind == Edit::kReshape && spec.name == edit.name) spec.shape[0] += 1;
    std::int64_t n = 1;
    for (std::int64_t e : spec.shape) n *= e;
    std::vector<float>& values = storage.emplace_back(static_cast<std::size_t>(n));
    const bool variance = spec.name.ends_with("running_var");
    for (float& v : values) v = variance ? 1.0F + uniform(rng) : uniform(rng);
    if (edit.kind == Edit::kPoison && spec.name == edit.name) values.back() = std::nanf("");
    tensors.push_back({spec.name, DType::kF32, spec.shape,
                       std::as_bytes(std::span<const float>(values.data(), values.size()))});
  }
  const std::string name = edit.kind == Edit::kProfile ? edit.name : std::string(profile.name);
  if (edit.kind == Edit::kExtra) tensors.push_back({edit.name, DType::kF32, {1}, tensors.back().data.first(4)});
  std::map<std::string, std::string> metadata = {{"profile", name}, {"geometry", profile_signature(profile)}};
  if (edit.kind != Edit::kNoHeading) metadata[kHeadingKey] = kHeadingCode;
  auto written = write_safetensors(path, tensors, metadata);
  EXPECT_TRUE(written.has_value()) << written.error().message;
  return path;
}

platform::Expected<PerceptionModel, platform::InitError> create(const PerceptionProfile& profile,
                                                                const std::string& weights_path,
                                                                platform::Arena& arena) {
  auto file = SafetensorsFile::open(weights_path);
  if (!file) return platform::unexpected(file.error());
  return PerceptionModel::create(profile, *file, kernels::kernel_table(kernels::best_variant()), arena);
}

std::vector<float> sweep(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> x(-5.0F, 5.0F), y(-2.5F, 2.5F), z(-2.0F, 0.5F), i(0.0F, 1.0F);
  std::vector<float> points;
  for (std::size_t k = 0; k < n; ++k) points.insert(points.end(), {x(rng), y(rng), z(rng), i(rng)});
  return points;
}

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
