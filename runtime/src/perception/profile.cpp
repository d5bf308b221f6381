#include "s2d/runtime/perception/profile.hpp"

#include <cstddef>
#include <cstdio>
#include <string>

#include "s2d/kernels/attention.hpp"
#include "s2d/kernels/conv.hpp"
#include "s2d/kernels/detection.hpp"

namespace s2d::runtime::perception {
namespace {

using platform::InitError;
using platform::unexpected;

// The real-time profile; docs/architecture.md "Perception" gives the measurements behind
// each number. Same box as the paper, cells twice as large (0.25 m: a pedestrian still
// covers 2 x 2 cells), so the maps have a quarter of the cells.
constexpr PerceptionProfile make_default() {
  PerceptionProfile p;
  p.name = "default";
  p.grid.x_min = -36.0F;
  p.grid.x_max = 36.0F;
  p.grid.y_min = -12.0F;
  p.grid.y_max = 12.0F;
  p.grid.z_min = -3.0F;
  p.grid.z_max = 1.0F;
  p.grid.cell = 0.25F;
  p.grid.max_points_per_pillar = 32;
  p.grid.max_pillars = 12000;
  p.pillar_channels = 32;
  p.feature_channels = 32;
  p.down_channels = 64;
  p.down_blocks = 2;
  p.deep_channels = 64;
  p.deep_blocks = 3;
  p.head_channels = 32;
  p.attention_heads = 1;
  p.attention_projections = kernels::AttentionProjections::kQuery;
  p.attention_confidence = false;
  p.ffn_channels = 64;
  return p;
}

// The paper's geometry (V2Xverse: 192 x 576 x 64, 0.125 m cells) with PointPillars' 64
// pillar channels; untrained weights only, for timing.
constexpr PerceptionProfile make_paper() {
  PerceptionProfile p = make_default();
  p.name = "paper";
  p.grid.cell = 0.125F;
  p.grid.max_pillars = 40000;
  p.pillar_channels = 64;
  p.feature_channels = 64;
  p.down_channels = 128;
  p.down_blocks = 1;
  p.deep_blocks = 0;
  p.head_channels = 64;
  p.attention_heads = 1;
  p.attention_projections = kernels::AttentionProjections::kAll;
  p.attention_confidence = true;  // Eq. 9 as written
  p.ffn_channels = 128;
  return p;
}

constexpr PerceptionProfile kDefault = make_default();
constexpr PerceptionProfile kPaper = make_paper();

}  // namespace

const PerceptionProfile& paper_profile() noexcept { return kPaper; }
const PerceptionProfile& default_profile() noexcept { return kDefault; }

platform::Expected<PerceptionProfile, InitError> find_profile(std::string_view name) {
  if (name == kDefault.name) return kDefault;
  if (name == kPaper.name) return kPaper;
  return unexpected(InitError{"perception profile '" + std::string(name) + "' is not known (default, paper)"});
}

// "0" and "1" keep the codes the signature had before the query-only projection existed.
const char* projections_code(kernels::AttentionProjections p) noexcept {
  switch (p) {
    case kernels::AttentionProjections::kNone:
      return "0";
    case kernels::AttentionProjections::kQuery:
      return "q";
    case kernels::AttentionProjections::kAll:
      return "1";
  }
  return "?";
}

std::string profile_signature(const PerceptionProfile& p) {
  char line[288];
  const auto g = [](float v) { return static_cast<double>(v); };
  std::snprintf(line, sizeof line,
                "grid %g %g %g %g %g %g %g P %d D %d B %d blocks %d Hc %d heads %d proj %s conf %d F %d h %g",
                g(p.grid.x_min), g(p.grid.x_max), g(p.grid.y_min), g(p.grid.y_max), g(p.grid.z_min), g(p.grid.z_max),
                g(p.grid.cell), p.pillar_channels, p.feature_channels, p.down_channels, p.down_blocks, p.head_channels,
                p.attention_heads, projections_code(p.attention_projections), p.attention_confidence ? 1 : 0,
                p.ffn_channels, g(p.sensor_height_m));
  std::string signature = line;
  if (p.deep_blocks > 0) signature += " deep " + std::to_string(p.deep_blocks) + " B4 " + std::to_string(p.deep_channels);
  return signature;
}

platform::Expected<void, InitError> validate(const PerceptionProfile& p) {
  const auto fail = [&](const std::string& what) {
    return unexpected(InitError{"perception profile '" + std::string(p.name) + "': " + what});
  };
  if (!p.grid.valid()) return fail("invalid pillar grid");
  if (!(p.sensor_height_m >= 0.0F && p.sensor_height_m < 20.0F)) return fail("sensor_height_m must be in [0, 20) m");
  if (p.rows() % 2 != 0 || p.cols() % 2 != 0) return fail("H and W must be even (one stride-2 stage)");
  if (p.deep_blocks > 0 && (p.rows() % 4 != 0 || p.cols() % 4 != 0)) {
    return fail("H and W must be divisible by 4 with a stride-4 stage");
  }
  const auto channels_ok = [](int c, int max) { return c >= 1 && c <= max; };
  if (!channels_ok(p.pillar_channels, kernels::kMaxPillarChannels)) return fail("pillar_channels out of range");
  if (!channels_ok(p.feature_channels, kernels::kMaxAttentionChannels)) return fail("feature_channels out of range");
  if (!channels_ok(p.down_channels, kernels::kMaxConvChannels) || !channels_ok(p.head_channels, kernels::kMaxConvChannels) ||
      !channels_ok(p.ffn_channels, kernels::kMaxConvChannels)) {
    return fail("channel counts out of range");
  }
  if (p.down_blocks < 0 || p.down_blocks > 7) return fail("down_blocks must be 0..7");
  if (p.deep_blocks < 0 || p.deep_blocks > 8) return fail("deep_blocks must be 0..8");
  if (p.deep_blocks > 0 && !channels_ok(p.deep_channels, kernels::kMaxConvChannels)) return fail("deep_channels out of range");
  const int d = p.attention_heads > 0 ? p.feature_channels / p.attention_heads : 0;
  if (d == 0 || p.feature_channels % p.attention_heads != 0 || d < 4 || (d & (d - 1)) != 0) {
    return fail("attention_heads must divide D into powers of two >= 4");
  }
  if (p.max_candidates < 1 || p.max_candidates > static_cast<int>(kernels::kMaxNmsBoxes)) {
    return fail("max_candidates must be 1.." + std::to_string(kernels::kMaxNmsBoxes));
  }
  if (p.max_detections < 1 || p.max_detections > p.max_candidates) return fail("max_detections must be 1..max_candidates");
  if (!(p.min_score > 0.0F && p.min_score < 1.0F)) return fail("min_score must be in (0, 1)");
  return {};
}

void to_reference_height(std::span<float> xyzi, float sensor_height_m, const PerceptionProfile& profile) noexcept {
  const float shift = sensor_height_m - profile.sensor_height_m;
  for (std::size_t i = 2; i < xyzi.size(); i += 4) xyzi[i] += shift;
}

}  // namespace s2d::runtime::perception
