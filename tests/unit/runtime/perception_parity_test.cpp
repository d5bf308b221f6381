// The C++ perception graph against its PyTorch mirror (tools/train/s2d_perception.py) on
// stored inputs: tools/parity/gen_perception.py (a CTest setup test) writes random,
// untrained weights of the default profile, a synthetic sweep and PyTorch's outputs into
// S2D_PERCEPTION_PARITY_DIR. Tolerance: 1e-3 absolute on every map (the aim for
// heatmaps; the differences are float summation order and Highway's exp vs libm).

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>

#include "s2d/kernels/kernel_table.hpp"
#include "s2d/runtime/perception/perception_model.hpp"

namespace s2d::runtime::perception {
namespace {

constexpr double kTolerance = 1e-3;

std::string parity_dir() {
  const char* dir = std::getenv("S2D_PERCEPTION_PARITY_DIR");
  return dir != nullptr ? dir : ".";
}

const SafetensorsFile& reference() {
  static const SafetensorsFile file = [] {
    auto opened = SafetensorsFile::open(parity_dir() + "/perception_reference.safetensors");
    if (!opened) {
      ADD_FAILURE() << opened.error().message;
      std::abort();
    }
    return std::move(opened).value();
  }();
  return file;
}

kernels::ConstHwc map(const std::string& name) {
  const TensorInfo* info = reference().find(name);
  if (info == nullptr || info->shape.size() != 3) {
    ADD_FAILURE() << "reference tensor " << name << " missing or not H x W x C";
    return {};
  }
  const auto* data = reinterpret_cast<const float*>(reference().bytes(*info).data());
  return kernels::channels_last(data, info->shape[0], info->shape[1], info->shape[2]);
}

// Largest |a - b| over the map; NaN anywhere counts as infinite.
double max_abs_error(kernels::ConstHwc a, kernels::ConstHwc b) {
  EXPECT_EQ(a.shape(), b.shape());
  if (a.shape() != b.shape()) return std::numeric_limits<double>::infinity();
  double worst = 0.0;
  for (std::int64_t y = 0; y < a.shape(0); ++y) {
    for (std::int64_t x = 0; x < a.shape(1); ++x) {
      for (std::int64_t c = 0; c < a.shape(2); ++c) {
        const double d = std::fabs(static_cast<double>(a(y, x, c)) - static_cast<double>(b(y, x, c)));
        worst = std::isnan(d) ? std::numeric_limits<double>::infinity() : std::max(worst, d);
      }
    }
  }
  return worst;
}

class PerceptionParity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto weights = SafetensorsFile::open(parity_dir() + "/perception_weights.safetensors");
    ASSERT_TRUE(weights.has_value()) << weights.error().message;
    auto a = platform::Arena::create(arena_bytes_for(default_profile()));
    ASSERT_TRUE(a.has_value()) << a.error().message;
    arena_ = new platform::Arena(std::move(a).value());
    auto m = PerceptionModel::create(default_profile(), *weights, kernels::kernel_table(kernels::best_variant()), *arena_);
    ASSERT_TRUE(m.has_value()) << m.error().message;
    model_ = new PerceptionModel(std::move(m).value());
    const TensorInfo* points = reference().find("points");
    ASSERT_NE(points, nullptr);
    const auto bytes = reference().bytes(*points);
    const std::span<const float> xyzi(reinterpret_cast<const float*>(bytes.data()), bytes.size() / sizeof(float));
    ASSERT_TRUE(model_->encode(xyzi, xyzi.size() / 4).is_ok());
    ASSERT_TRUE(model_->decode(model_->features()).is_ok());
  }
  static void TearDownTestSuite() {
    delete model_;
    delete arena_;
  }
  static platform::Arena* arena_;
  static PerceptionModel* model_;
};
platform::Arena* PerceptionParity::arena_ = nullptr;
PerceptionModel* PerceptionParity::model_ = nullptr;

TEST_F(PerceptionParity, EncoderFeatures) {
  ASSERT_NE(model_, nullptr);
  const double e = max_abs_error(model_->features(), map("features"));
  std::printf("perception parity: features max abs error %.3g\n", e);
  RecordProperty("max_abs_error", std::to_string(e));
  EXPECT_LE(e, kTolerance);
  EXPECT_GT(model_->pillar_stats().points_pillar_full, 0u);  // the sweep covers the capacity rule
  EXPECT_GT(model_->pillar_stats().points_outside, 0u);
}

TEST_F(PerceptionParity, HeatmapRegressionConfidence) {
  ASSERT_NE(model_, nullptr);
  for (const auto& [name, mine] : {std::pair{"heatmap", model_->heatmap()}, std::pair{"regression", model_->regression()},
                                   std::pair{"confidence", model_->confidence()}}) {
    const double e = max_abs_error(mine, map(name));
    std::printf("perception parity: %s max abs error %.3g\n", name, e);
    EXPECT_LE(e, kTolerance) << name;
  }
}

TEST_F(PerceptionParity, AttentionFusionThroughTheFusedDecoderAndMaxFusion) {
  ASSERT_NE(model_, nullptr);
  kernels::ConstHwc maps[5] = {map("features")}, confs[5] = {map("confidence")};
  for (int j = 1; j < 5; ++j) {
    maps[j] = map("supporter" + std::to_string(j) + ".features");
    confs[j] = map("supporter" + std::to_string(j) + ".confidence");
  }
  const FusionInputs inputs{5, maps, confs};
  ASSERT_TRUE(model_->fuse_attention(inputs).is_ok());
  const double attention = max_abs_error(model_->fused(), map("fused_attention"));
  ASSERT_TRUE(model_->has_fused_decoder());
  ASSERT_TRUE(model_->decode_fused().is_ok());
  for (const auto& [name, mine] :
       {std::pair{"fused_heatmap", model_->heatmap()}, std::pair{"fused_regression", model_->regression()}}) {
    const double e = max_abs_error(mine, map(name));
    std::printf("perception parity: %s max abs error %.3g\n", name, e);
    EXPECT_LE(e, kTolerance) << name;
  }
  ASSERT_TRUE(model_->fuse_max(inputs).is_ok());
  const double max = max_abs_error(model_->fused(), map("fused_max"));
  std::printf("perception parity: fused_attention %.3g, fused_max %.3g\n", attention, max);
  EXPECT_LE(attention, kTolerance);
  EXPECT_EQ(max, 0.0);  // a maximum of the same floats is exact
}

}  // namespace
}  // namespace s2d::runtime::perception
