#pragma once
// Per-location multi-head scaled-dot-product attention across agents (the fusion of the
// paper's Eq. 9, as Where2Comm's AttentionFusion): at every BEV cell, the ego's feature
// vector queries the N agents' vectors at that cell (the ego's own included, as agent 0):
//   q = Wq f_0 + bq,  k_j = Wk f_j + bk,  v_j = Wv f_j + bv   (q = f_0, k_j = v_j = f_j without
//                                                              projections; k_j = v_j = f_j
//                                                              with the query's alone)
//   a_jh = softmax_j(q_h . k_jh / sqrt(C / heads))            per head h
//   out  = Wo concat_h(sum_j a_jh w_j v_jh) + bo               (no Wo unless all projections)
// where w_j is agent j's confidence at the cell (1 without confidence maps). An agent that
// sent nothing for a cell carries zero features there, as after message packing.
//
// The kernel is the attention core (given q, k, v maps). With projections, fuse_attention()
// runs the core a row at a time between 1x1 convolutions (conv.hpp) that compute q, k, v and
// the output projection into caller scratch, so no full-size q/k/v maps are ever stored.

#include <array>
#include <cstdint>
#include <span>

#include "s2d/kernels/conv.hpp"
#include "s2d/kernels/tensor.hpp"
#include "s2d/platform/arena.hpp"
#include "s2d/platform/status.hpp"

namespace s2d::kernels {

inline constexpr int kMaxAgents = 6;
inline constexpr int kMaxAttentionChannels = 256;

struct AttentionCoreArgs {
  int agents = 1;
  int heads = 1;  // divides C; C / heads a power of two from 4 to 256
  ConstHwc query;                                 // H x W x C
  std::array<ConstHwc, kMaxAgents> keys{};        // H x W x C each
  std::array<ConstHwc, kMaxAgents> values{};      // H x W x C each
  std::array<ConstHwc, kMaxAgents> confidence{};  // H x W x 1 each, or empty for w = 1
  Hwc output;                                     // H x W x C
  int row_begin = 0;
  int row_end = 0;
};
using AttentionFn = void (*)(const AttentionCoreArgs& args) noexcept;

// Which learned projections the attention has. kQuery projects the ego's query only: the
// score of agent j becomes (Wq f_0 + bq) . f_j, so bq . f_j scores how much agent j's vector
// looks like something worth attending to, whatever the ego holds at the cell, for one
// C x C convolution over one map instead of four (docs/architecture.md, "Perception").
enum class AttentionProjections : std::uint8_t { kNone, kQuery, kAll };

// nn.MultiheadAttention(C, heads)'s projections as 1x1 convolutions.
struct PackedAttention {
  int channels = 0;
  int heads = 1;
  AttentionProjections projections = AttentionProjections::kNone;
  PackedConv query;      // C -> C       (in_proj rows [0, C))
  PackedConv key_value;  // C -> 2C      (in_proj rows [C, 3C): keys, then values; kAll only)
  PackedConv out;        // C -> C       (out_proj; kAll only)
};

// From PyTorch's in_proj_weight [3C][C], in_proj_bias [3C], out_proj.weight [C][C] and
// out_proj.bias [C].
[[nodiscard]] platform::Expected<PackedAttention, platform::InitError> pack_attention(
    int channels, int heads, std::span<const float> in_proj_weight, std::span<const float> in_proj_bias,
    std::span<const float> out_proj_weight, std::span<const float> out_proj_bias, platform::Arena& arena);
// Attention on the features themselves (no projections).
[[nodiscard]] platform::Expected<PackedAttention, platform::InitError> plain_attention(int channels, int heads);
// The query's projection alone: weight [C][C] (a 1x1 convolution's [C][C][1][1]), bias [C] or empty.
[[nodiscard]] platform::Expected<PackedAttention, platform::InitError> pack_query_attention(
    int channels, int heads, std::span<const float> query_weight, std::span<const float> query_bias,
    platform::Arena& arena);

struct FuseAttentionArgs {
  const PackedAttention* plan = nullptr;
  int agents = 1;
  std::array<ConstHwc, kMaxAgents> features{};    // H x W x C each; agent 0 is the ego
  std::array<ConstHwc, kMaxAgents> confidence{};  // H x W x 1 each, or empty
  Hwc output;                                     // H x W x C
  int row_begin = 0;
  int row_end = 0;
  std::span<float> scratch;  // fuse_attention_scratch() floats, per concurrent call
};
[[nodiscard]] std::size_t fuse_attention_scratch(int width, int channels, int agents) noexcept;

struct KernelTable;
void fuse_attention(const KernelTable& kernels, const FuseAttentionArgs& args) noexcept;

}  // namespace s2d::kernels
