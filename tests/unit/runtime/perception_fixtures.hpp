#pragma once
// A small profile and seeded random weights for the perception graph's unit tests
// (perception_test.cpp, box_refinement_test.cpp): the plumbing, not the numbers, which
// perception_parity_test.cpp checks against PyTorch.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "s2d/kernels/kernel_table.hpp"
#include "s2d/runtime/perception/perception_model.hpp"
#include "test_paths.hpp"

namespace s2d::runtime::perception::test {

inline PerceptionProfile tiny_profile() {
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

inline std::string write_weights(const PerceptionProfile& profile, const Edit& edit = {}) {
  static int serial = 0;
  static const std::filesystem::path dir = s2d::test::scratch_dir("perception");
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

inline platform::Expected<PerceptionModel, platform::InitError> create(const PerceptionProfile& profile,
                                                                const std::string& weights_path,
                                                                platform::Arena& arena) {
  auto file = SafetensorsFile::open(weights_path);
  if (!file) return platform::unexpected(file.error());
  return PerceptionModel::create(profile, *file, kernels::kernel_table(kernels::best_variant()), arena);
}

inline std::vector<float> sweep(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> x(-5.0F, 5.0F), y(-2.5F, 2.5F), z(-2.0F, 0.5F), i(0.0F, 1.0F);
  std::vector<float> points;
  for (std::size_t k = 0; k < n; ++k) points.insert(points.end(), {x(rng), y(rng), z(rng), i(rng)});
  return points;
}

}  // namespace s2d::runtime::perception::test
