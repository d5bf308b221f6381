#pragma once
// Per-location multi-head scaled-dot-product attention across agents (the fusion of the
// paper's Eq. 9, as Where2Comm's AttentionFusion): at every BEV cell, the ego's feature
// vector queries the N agents' vectors at that cell (the ego's own included, as agent 0),
//   q = Wq f_0 + bq,  k_j = Wk f_j + bk,  v_j = Wv f_j + bv     (identity without projections)
//   a_j = softmax_j(q_h . k_jh / sqrt(C / heads)) per head h
//   out = Wo concat_h(sum_j a_jh w_j v_jh) + bo
// where w_j is agent j's confidence at the cell (1 without confidence maps). Agents that
// sent nothing for a cell carry zero features there, as after message packing.

#include <array>
#include <span>

#include "s2d/kernels/tensor.hpp"
#include "s2d/platform/arena.hpp"
#include "s2d/platform/status.hpp"

namespace s2d::kernels {

inline constexpr int kMaxAgents = 6;
inline constexpr int kMaxAttentionChannels = 256;

// nn.MultiheadAttention's projections: in_proj [3C][C] (q, k, v) and out_proj [C][C], as
// PyTorch stores them, packed at init.
struct PackedAttention {
  int channels = 0;
  int heads = 1;
  bool projections = false;
  std::span<const float> wq, wk, wv, wo;  // [C][C] each, transposed to [in][out]
  std::span<const float> bq, bk, bv, bo;  // [C] each
};

[[nodiscard]] platform::Expected<PackedAttention, platform::InitError> pack_attention(
    int channels, int heads, std::span<const float> in_proj_weight, std::span<const float> in_proj_bias,
    std::span<const float> out_proj_weight, std::span<const float> out_proj_bias, platform::Arena& arena);
// Without projections (q = k = v = the features).
[[nodiscard]] platform::Expected<PackedAttention, platform::InitError> plain_attention(int channels, int heads);

struct AttentionArgs {
  const PackedAttention* plan = nullptr;
  int agents = 1;
  std::array<ConstHwc, kMaxAgents> features{};    // H x W x C each; agent 0 is the ego
  std::array<ConstHwc, kMaxAgents> confidence{};  // H x W x 1 each, or empty views for w = 1
  Hwc output;                                     // H x W x C
  int row_begin = 0;
  int row_end = 0;
};
using AttentionFn = void (*)(const AttentionArgs& args) noexcept;

}  // namespace s2d::kernels
