#pragma once
// The perception graph of one agent over the kernels, every buffer taken from the arena at
// create() and the weights mapped from a safetensors file (layer names and layouts are the
// PyTorch mirror's, tools/train/s2d_perception.py):
//
//   encode: points -> PointPillars (Lang et al. 2019: pillar feature net, scatter) -> BEV
//           backbone -> F (H x W x D, channels-last; the paper's Eq. 1)
//             conv0  3x3 P -> D, BN, ReLU                      at H x W      (c0)
//             down0  3x3 stride 2 D -> B, BN, ReLU             at H/2 x W/2
//             down_k 3x3 B -> B, BN, ReLU (k = 1..down_blocks)            (d)
//             where the profile has a stride-4 stage (deep_blocks > 0):
//               deep0  3x3 stride 2 B -> B4, BN, ReLU          at H/4 x W/4
//               deep_k 3x3 B4 -> B4, BN, ReLU (k = 1..deep_blocks - 1)
//               deep_up ConvTranspose 2x2 stride 2 B4 -> B, BN, ReLU at H/2 x W/2 (u4)
//               mid    1x1 over [d, u4] -> B, BN, ReLU         replaces d
//             up     ConvTranspose 2x2 stride 2 B -> D, BN, ReLU  at H x W   (u)
//             merge  1x1 over [c0, u] -> D, BN, ReLU           = F
//   decode: CenterPoint-style heads (Yin et al. CVPR 2021; the paper's Eq. 2):
//             shared 3x3 D -> head_channels, BN, ReLU
//             heatmap 1x1 -> C logits, regression 1x1 -> 8C (detection.hpp's channels)
//           confidence = Gaussian5(max_c sigmoid(heatmap)) (Where2Comm; Eq. 3), then
//           top-k, box decoding and rotated-box NMS -> detections.
//   fuse:   per-location multi-head attention over the ego and its supporters, with their
//           confidence maps as weights where the profile says so, then a feed-forward
//           layer with a residual (the paper's Eq. 9):  A = MHA(F_0; F_j, w_j = Conf_j),
//                                 F~ = A + W2 relu(W1 A + b1) + b2;
//           or the Max-fusion ablation, F~ = max_j F_j (elementwise).
//   decode_fused: the attention-fused map through a decoder of its own where the weights
//           have one (`fused_decoder.*`, the same layers): the ego's decoder keeps the
//           statistics of one agent's features, which the ego alone and every supporter's
//           confidence map need (docs/architecture.md, "The fused decoder").
//
// Everything on the cycle path is noexcept and allocation-free; errors are Status values.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/arena.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/perception/profile.hpp"
#include "s2d/runtime/safetensors.hpp"

namespace s2d::runtime::perception {

// Whether a weights file carries the fused map's own decoder (tensors `fused_decoder.*`).
enum class Decoders { kEgoOnly, kEgoAndFused };
inline constexpr const char* kFusedDecoder = "fused_decoder";  // the prefix of its tensors

// How a file's regression codes the heading (kernels/detection.hpp): the sine and cosine of
// twice the yaw, metadata key `heading`. Files without it regress the yaw itself (made
// before 2026-12-24); decoded as twice the yaw their boxes would turn by half their angle,
// so create() refuses them.
inline constexpr const char* kHeadingKey = "heading";
inline constexpr const char* kHeadingCode = "sin 2yaw, cos 2yaw";

// The tensors a weights file for `profile` must hold: PyTorch's names and shapes (the
// mirror's state_dict without num_batches_tracked). Tools and tests use it to write
// random weights; create() reads exactly these, with the fused decoder's where the file
// has any tensor of it.
struct WeightSpec {
  std::string name;
  std::vector<std::int64_t> shape;
};
[[nodiscard]] std::vector<WeightSpec> weight_specs(const PerceptionProfile& profile,
                                                   Decoders decoders = Decoders::kEgoOnly);

// Writes untrained weights for `profile` (uniform in +-sqrt(3 / fan_in), batch-norm
// statistics near identity, seeded), with metadata profile = its name and a note saying they
// are untrained: for timing and tests, never for detection. Init-time and tools only.
[[nodiscard]] platform::Expected<void, platform::InitError> write_random_weights(const PerceptionProfile& profile,
                                                                               const std::string& path,
                                                                               unsigned seed);

// Arena bytes create() takes for a profile (buffers and packed weights), with margin.
[[nodiscard]] std::size_t arena_bytes_for(const PerceptionProfile& profile) noexcept;

struct FusionInputs {
  int agents = 1;  // agent 0 is the ego; at most kernels::kMaxAgents
  std::span<const kernels::ConstHwc> features;    // H x W x D each
  // H x W x 1 each, empty views for weight 1; read only when the profile's
  // attention_confidence is set (Max fusion never reads them)
  std::span<const kernels::ConstHwc> confidence;
};

class PerceptionModel {
 public:
  // Loads and packs every weight (an InitError names the file, the tensor and the expected
  // shape) and carves every buffer from `arena`. `weights` may be closed afterwards: packed
  // weights are copies in the arena.
  [[nodiscard]] static platform::Expected<PerceptionModel, platform::InitError> create(
      const PerceptionProfile& profile, const SafetensorsFile& weights, const kernels::KernelTable& kernels,
      platform::Arena& arena);

  // Points (x, y, z, intensity; 4 floats each) -> features(). Capacities are the profile's;
  // points beyond them are dropped and counted in pillar_stats().
  [[nodiscard]] platform::Status encode(std::span<const float> xyzi, std::size_t point_count) noexcept;
  // Any H x W x D map (features() or fused()) -> heatmap(), regression(), confidence(),
  // detections().
  [[nodiscard]] platform::Status decode(kernels::ConstHwc features) noexcept;
  // fused() after fuse_attention() -> the same outputs, through the fused decoder where the
  // weights have one (else as decode(fused())). Max fusion has nothing learned to adapt to,
  // so its map goes through decode().
  [[nodiscard]] platform::Status decode_fused() noexcept;
  // The ego decoder's best box of class `cls` among the 3 x 3 cells around the point (x, y)
  // of `features` (metres in the frame of that map, any agent's H x W x D): nullopt outside
  // the grid or below the profile's min_score. Decoded from a 5 x 5 window, so that those
  // cells see all of their 3 x 3 neighbourhood: 25 cells' work, not a map's. Leaves
  // detections() and the maps as they are (box_refinement.hpp asks it per fused box).
  [[nodiscard]] std::optional<kernels::Detection> decode_near(kernels::ConstHwc features, float x, float y,
                                                              int cls) noexcept;
  [[nodiscard]] bool has_fused_decoder() const noexcept { return has_fused_decoder_; }
  [[nodiscard]] platform::Status fuse_attention(const FusionInputs& inputs) noexcept;
  [[nodiscard]] platform::Status fuse_max(const FusionInputs& inputs) noexcept;

  [[nodiscard]] const PerceptionProfile& profile() const noexcept { return profile_; }
  [[nodiscard]] kernels::ConstHwc features() const noexcept { return features_; }
  [[nodiscard]] kernels::ConstHwc fused() const noexcept { return fused_; }
  [[nodiscard]] kernels::ConstHwc heatmap() const noexcept { return heatmap_; }        // logits, H x W x C
  [[nodiscard]] kernels::ConstHwc regression() const noexcept { return regression_; }  // H x W x 8C
  [[nodiscard]] kernels::ConstHwc confidence() const noexcept { return confidence_; }  // H x W x 1
  [[nodiscard]] std::span<const kernels::Detection> detections() const noexcept {
    return detections_.first(detection_count_);
  }
  [[nodiscard]] const kernels::PillarStats& pillar_stats() const noexcept { return pillar_stats_; }

 private:
  struct Layers;
  PerceptionModel() = default;
  [[nodiscard]] platform::Expected<void, platform::InitError> allocate(platform::Arena& arena);
  struct DecoderHeads {
    kernels::PackedConv shared, heatmap, regression;
  };
  [[nodiscard]] platform::Status check_fusion(const FusionInputs& inputs) const noexcept;
  [[nodiscard]] platform::Status decode_with(const DecoderHeads& heads, kernels::ConstHwc features) noexcept;
  void conv(const kernels::PackedConv& plan, kernels::ConstHwc source, kernels::Hwc out) const noexcept;
  void conv(const kernels::PackedConv& plan, kernels::ConstHwc first, kernels::ConstHwc second,
            kernels::Hwc out) const noexcept;
  void conv_transpose(const kernels::PackedConvTranspose& plan, kernels::ConstHwc source,
                      kernels::Hwc out) const noexcept;
  // A backbone stage's blocks, source -> out, then back and forth between out and spare;
  // the two are swapped so that `out` holds the result and `spare` is free.
  void run_stage(std::span<const kernels::PackedConv> blocks, kernels::ConstHwc source, kernels::Hwc& out,
                 kernels::Hwc& spare) const noexcept;
  [[nodiscard]] std::span<kernels::PackedConv> down_blocks() noexcept {
    return std::span(down_).first(static_cast<std::size_t>(1 + profile_.down_blocks));
  }
  [[nodiscard]] std::span<kernels::PackedConv> deep_blocks() noexcept {
    return std::span(deep_).first(static_cast<std::size_t>(profile_.deep_blocks));
  }

  PerceptionProfile profile_;
  const kernels::KernelTable* kernels_ = nullptr;

  // Packed weights.
  std::span<float> pfn_weight_, pfn_bias_;  // [P][10] and [P], batch-norm folded
  kernels::PackedConv conv0_, merge_, ffn1_, ffn2_;
  DecoderHeads decoder_, fused_decoder_;
  bool has_fused_decoder_ = false;
  kernels::PackedConv down_[8];        // the stride-2 stage, 1 + down_blocks of them
  kernels::PackedConv deep_[8], mid_;  // the stride-4 stage, deep_blocks of them (0: none)
  kernels::PackedConvTranspose up_, deep_up_;
  kernels::PackedAttention attention_;

  // Buffers.
  kernels::PillarBuffers pillars_;
  kernels::ScatterState scatter_;
  std::span<float> pillar_features_;
  kernels::Hwc canvas_, c0_, down_a_, down_b_, up_map_, features_, shared_map_, heatmap_, regression_;
  kernels::Hwc deep_a_, deep_b_, deep_up_map_;
  kernels::Hwc channel_max_, confidence_, attended_, hidden_, fused_;
  std::span<float> attention_scratch_;
  kernels::GaussianKernel gaussian_{};
  std::span<kernels::Candidate> candidates_;
  std::span<kernels::Detection> boxes_;
  std::span<std::int32_t> kept_;
  std::span<kernels::Detection> detections_;
  std::size_t detection_count_ = 0;
  kernels::Hwc window_shared_, window_heatmap_, window_regression_;  // decode_near's 5 x 5 maps
  kernels::PillarStats pillar_stats_;
};

}  // namespace s2d::runtime::perception
