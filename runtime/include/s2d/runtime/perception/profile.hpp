#pragma once
// Geometry and layer sizes of the perception model (encoder, decoder, fusion). One profile
// fixes every buffer size at init, the tensor shapes expected in the weights file, and the
// PyTorch mirror's shapes (tools/train/s2d_perception.py holds the same table; the weights
// file names its profile in its metadata and init refuses a mismatch).
//
// `paper` is the V2Xverse geometry the paper uses (192 x 576 x 64, 0.125 m cells over
// x in [-36, 36] m, y in [-12, 12] m); `default` is the real-time profile sized so that the
// encoder and decoder of one frame run in about 20 ms on one core (docs/architecture.md,
// "Perception").

#include <span>
#include <string>
#include <string_view>

#include "s2d/kernels/attention.hpp"
#include "s2d/kernels/pillars.hpp"
#include "s2d/platform/status.hpp"

namespace s2d::runtime::perception {

inline constexpr int kClasses = 3;       // vehicle, bicycle, pedestrian (the paper's C = 3)
inline constexpr int kBoxChannels = 8;   // per class: dx, dy, z, log l, log w, log h, sin 2yaw, cos 2yaw

struct PerceptionProfile {
  std::string_view name;
  kernels::PillarGrid grid;  // ranges, cell, pillar capacities; H = grid.rows(), W = grid.cols()
  // The grid's z range is relative to a sensor this high above the ground (the SIL's car
  // roof LiDAR). Sweeps from other heights (RSU poles, ~5.5 m) are shifted to it before
  // pillarisation (to_reference_height), so one encoder serves every agent.
  float sensor_height_m = 1.8F;
  int pillar_channels = 32;  // P: pillar feature net output (PointPillars: 64)
  int feature_channels = 64; // D: the BEV feature map F (Eq. 1), what supporters send
  int down_channels = 64;    // B: the stride-2 stage of the backbone
  int down_blocks = 1;       // extra 3x3 B -> B convolutions at stride 2
  // The stride-4 stage: deep_blocks 3x3 convolutions at H/4 x W/4 (the first of stride 2,
  // B -> B4, the rest B4 -> B4), brought back to stride 2 by a 2x2 transposed convolution
  // (B4 -> B) and merged with the stride-2 map by a 1x1 over [d, u4] -> B. 0: no such stage.
  // It widens what the heads see from 15 to 37 cells (docs/architecture.md, "Perception").
  int deep_channels = 64;    // B4
  int deep_blocks = 0;
  int head_channels = 32;    // the shared 3x3 convolution in front of the heads
  int attention_heads = 1;   // per-location MHA of the fusion (Eq. 9)
  // kAll: nn.MultiheadAttention's q/k/v/out projections; kNone: the attention runs on the
  // features themselves, as Where2Comm's AttentionFusion does; kQuery: the ego's query alone
  // is projected (kernels/attention.hpp), which is what lets the attention prefer a supporter.
  kernels::AttentionProjections attention_projections = kernels::AttentionProjections::kNone;
  // Eq. 9's "(.) C_j": each agent's attention weight times its confidence at the cell. The
  // default profile leaves it out: its smoothed confidence peaks near 0.25-0.3, so a
  // supporter would count for about a quarter of the ego even where only it sees something
  // (docs/architecture.md, "Perception").
  bool attention_confidence = true;
  int ffn_channels = 64;     // hidden width of the fusion's feed-forward layer
  int max_candidates = 256;  // top-k before NMS (<= kernels::kMaxNmsBoxes)
  int max_detections = 128;  // kept after NMS
  float min_score = 0.1F;
  float nms_iou = 0.1F;

  [[nodiscard]] int rows() const noexcept { return grid.rows(); }
  [[nodiscard]] int cols() const noexcept { return grid.cols(); }
};

[[nodiscard]] const PerceptionProfile& paper_profile() noexcept;
[[nodiscard]] const PerceptionProfile& default_profile() noexcept;

// "paper" or "default".
[[nodiscard]] platform::Expected<PerceptionProfile, platform::InitError> find_profile(std::string_view name);

// What a weights file must have been made for, as one line: the grid's box and cell and
// every layer size ("grid -36 36 -12 12 -3 1 0.25 P 32 D 32 B 64 blocks 1 Hc 32 heads 1
// proj q conf 0 F 64 h 1.8"; proj 0 / q / 1: none, the query's, all; conf: confidence
// weights; a stride-4 stage adds " deep 3 B4 64", so files made before it keep their
// line). The PyTorch mirror writes the same line (profile_signature() in
// tools/train/s2d_perception.py) into the metadata key `geometry`, so the two profile
// tables cannot drift apart unnoticed: equal shapes do not mean equal cells.
[[nodiscard]] std::string profile_signature(const PerceptionProfile& profile);

// Checks what the kernels and the graph need: a valid grid with even H and W (one stride-2
// stage and its transposed convolution must give back H x W; divisible by 4 with a stride-4
// stage), channel counts the kernels take, heads that divide D, capacities within the
// kernels' limits.
[[nodiscard]] platform::Expected<void, platform::InitError> validate(const PerceptionProfile& profile);

// Shifts a sweep (x, y, z, intensity per point) from a sensor `sensor_height_m` above the
// ground to the profile's reference height, in place.
void to_reference_height(std::span<float> xyzi, float sensor_height_m, const PerceptionProfile& profile) noexcept;

}  // namespace s2d::runtime::perception
