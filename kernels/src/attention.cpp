// Packing of nn.MultiheadAttention projections and the row-wise fused attention.

#include <string>

#include "s2d/kernels/kernel_table.hpp"

namespace s2d::kernels {

namespace {

using platform::Expected;
using platform::InitError;
using platform::unexpected;

bool valid_heads(int channels, int heads) {
  if (channels < 1 || channels > kMaxAttentionChannels || heads < 1 || channels % heads != 0) return false;
  const int d = channels / heads;
  return d >= 4 && (d & (d - 1)) == 0;
}

Expected<PackedConv, InitError> pack_1x1(int channels, int out, std::span<const float> weight, std::span<const float> bias,
                                         platform::Arena& arena) {
  Conv2dSpec spec;
  spec.source_channels = {channels};
  spec.out_channels = out;
  spec.kernel_h = spec.kernel_w = 1;
  spec.pad_h = spec.pad_w = 0;
  return pack_conv2d(spec, {weight, bias, nullptr, {}}, arena);
}

}  // namespace

Expected<PackedAttention, InitError> plain_attention(int channels, int heads) {
  if (!valid_heads(channels, heads)) {
    return unexpected(InitError{"attention: " + std::to_string(channels) + " channels and " + std::to_string(heads) +
                                " heads: need C <= 256 divisible by heads with C / heads a power of two >= 4"});
  }
  PackedAttention p;
  p.channels = channels;
  p.heads = heads;
  return p;
}

Expected<PackedAttention, InitError> pack_attention(int channels, int heads, std::span<const float> in_proj_weight,
                                                    std::span<const float> in_proj_bias,
                                                    std::span<const float> out_proj_weight,
                                                    std::span<const float> out_proj_bias, platform::Arena& arena) {
  auto plain = plain_attention(channels, heads);
  if (!plain) return unexpected(plain.error());
  const auto c = static_cast<std::size_t>(channels);
  if (in_proj_weight.size() != 3 * c * c || out_proj_weight.size() != c * c ||
      (!in_proj_bias.empty() && in_proj_bias.size() != 3 * c) || (!out_proj_bias.empty() && out_proj_bias.size() != c)) {
    return unexpected(InitError{"attention: projections must be in_proj [3C][C] (+[3C]) and out_proj [C][C] (+[C])"});
  }
  PackedAttention p = *plain;
  p.projections = AttentionProjections::kAll;
  const auto bias_part = [&](std::size_t first, std::size_t n) {
    return in_proj_bias.empty() ? std::span<const float>() : in_proj_bias.subspan(first, n);
  };
  auto q = pack_1x1(channels, channels, in_proj_weight.first(c * c), bias_part(0, c), arena);
  auto kv = pack_1x1(channels, 2 * channels, in_proj_weight.subspan(c * c, 2 * c * c), bias_part(c, 2 * c), arena);
  auto o = pack_1x1(channels, channels, out_proj_weight, out_proj_bias, arena);
  if (!q) return unexpected(q.error());
  if (!kv) return unexpected(kv.error());
  if (!o) return unexpected(o.error());
  p.query = *q;
  p.key_value = *kv;
  p.out = *o;
  return p;
}

Expected<PackedAttention, InitError> pack_query_attention(int channels, int heads, std::span<const float> query_weight,
                                                          std::span<const float> query_bias, platform::Arena& arena) {
  auto plain = plain_attention(channels, heads);
  if (!plain) return unexpected(plain.error());
  const auto c = static_cast<std::size_t>(channels);
  if (query_weight.size() != c * c || (!query_bias.empty() && query_bias.size() != c)) {
    return unexpected(InitError{"attention: the query projection must be [C][C] (+[C])"});
  }
  auto q = pack_1x1(channels, channels, query_weight, query_bias, arena);
  if (!q) return unexpected(q.error());
  PackedAttention p = *plain;
  p.projections = AttentionProjections::kQuery;
  p.query = *q;
  return p;
}

std::size_t fuse_attention_scratch(int width, int channels, int agents) noexcept {
  // One row each of q, attention output, and keys+values per agent.
  return static_cast<std::size_t>(width) * static_cast<std::size_t>(channels) *
         (2 + 2 * static_cast<std::size_t>(agents));
}

namespace {

ConstHwc row_of(const ConstHwc& map, int y) {
  return ConstHwc(map.data() + y * map.stride(0), {1, map.shape(1), map.shape(2)}, map.strides());
}
Hwc row_of(const Hwc& map, int y) { return Hwc(map.data() + y * map.stride(0), {1, map.shape(1), map.shape(2)}, map.strides()); }

void conv_row(const KernelTable& k, const PackedConv& plan, ConstHwc in, Hwc out) {
  ConvArgs a;
  a.plan = &plan;
  a.sources[0] = in;
  a.output = out;
  a.row_begin = 0;
  a.row_end = 1;
  k.conv(a);
}

}  // namespace

void fuse_attention(const KernelTable& kernels, const FuseAttentionArgs& args) noexcept {
  const PackedAttention& plan = *args.plan;
  AttentionCoreArgs core;
  core.agents = args.agents;
  core.heads = plan.heads;
  if (plan.projections == AttentionProjections::kNone) {
    core.query = args.features[0];
    for (int j = 0; j < args.agents; ++j) {
      const auto uj = static_cast<std::size_t>(j);
      core.keys[uj] = core.values[uj] = args.features[uj];
      core.confidence[uj] = args.confidence[uj];
    }
    core.output = args.output;
    core.row_begin = args.row_begin;
    core.row_end = args.row_end;
    kernels.attention(core);
    return;
  }
  // Row by row through scratch. With the query's projection alone (kQuery), keys and values
  // are the agents' own rows and the attention writes the output row directly.
  const bool all = plan.projections == AttentionProjections::kAll;
  const std::int64_t w = args.output.shape(1);
  const std::int64_t c = plan.channels;
  float* q = args.scratch.data();
  float* attended = q + w * c;
  float* kv = attended + w * c;
  const Hwc q_row = channels_last(q, 1, w, c);
  const Hwc attended_row = channels_last(attended, 1, w, c);
  for (int y = args.row_begin; y < args.row_end; ++y) {
    conv_row(kernels, plan.query, row_of(args.features[0], y), q_row);
    for (int j = 0; j < args.agents; ++j) {
      const auto uj = static_cast<std::size_t>(j);
      if (all) {
        float* agent_kv = kv + static_cast<std::int64_t>(j) * w * 2 * c;
        conv_row(kernels, plan.key_value, row_of(args.features[uj], y), channels_last(agent_kv, 1, w, 2 * c));
        // Keys are channels [0, C) and values [C, 2C) of each pixel of the agent's row.
        core.keys[uj] = ConstHwc(agent_kv, {1, w, c}, {w * 2 * c, 2 * c, 1});
        core.values[uj] = ConstHwc(agent_kv + c, {1, w, c}, {w * 2 * c, 2 * c, 1});
      } else {
        core.keys[uj] = core.values[uj] = row_of(args.features[uj], y);
      }
      core.confidence[uj] = args.confidence[uj].empty() ? ConstHwc() : row_of(args.confidence[uj], y);
    }
    core.query = q_row;
    core.output = all ? attended_row : row_of(args.output, y);
    core.row_begin = 0;
    core.row_end = 1;
    kernels.attention(core);
    if (all) conv_row(kernels, plan.out, attended_row, row_of(args.output, y));
  }
}

}  // namespace s2d::kernels
