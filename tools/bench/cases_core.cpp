#include "bench/cases_core.hpp"

#include "bench/machine_limits.hpp"

#include <cmath>
#include <memory>
#include <tuple>
#include <random>
#include <string>

namespace s2d::tools::bench {

namespace {

using kernels::channels_last;
using kernels::ConstHwc;
using kernels::Hwc;

std::span<float> random_floats(platform::Arena& arena, std::size_t n, std::uint32_t seed, float lo, float hi) {
  std::span<float> v = arena.allocate_array<float>(n);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(lo, hi);
  for (float& f : v) f = dist(rng);
  return v;
}

std::string shape_of(int h, int w, int c) { return std::to_string(h) + "x" + std::to_string(w) + "x" + std::to_string(c); }

BenchCase conv3x3(const kernels::KernelTable& k, platform::Arena& arena, int h, int w, int c) {
  kernels::Conv2dSpec spec;
  spec.source_channels = {c};
  spec.out_channels = c;
  auto weights = random_floats(arena, static_cast<std::size_t>(c * c * 9), 1, -0.05F, 0.05F);
  auto bias = random_floats(arena, static_cast<std::size_t>(c), 2, -0.1F, 0.1F);
  auto plan = std::make_shared<kernels::PackedConv>(
      std::move(kernels::pack_conv2d(spec, {weights, bias, nullptr, {}}, arena)).value());
  const ConstHwc in = channels_last<const float>(random_floats(arena, static_cast<std::size_t>(h * w * c), 3, -1, 1).data(), h, w, c);
  const Hwc out = channels_last(arena.allocate_array<float>(static_cast<std::size_t>(h * w * c)).data(), h, w, c);
  BenchCase bc;
  bc.name = "conv3x3_" + std::to_string(c) + "_" + std::to_string(c);
  bc.shape = shape_of(h, w, c);
  bc.flops = 2.0 * h * w * c * c * 9;
  bc.limit = "fma";
  bc.run = [&k, plan, in, out, h](int part, int parts) {
    kernels::ConvArgs a;
    a.plan = plan.get();
    a.sources[0] = in;
    a.output = out;
    std::tie(a.row_begin, a.row_end) = share(h, part, parts);
    k.conv(a);
  };
  return bc;
}

BenchCase conv_transpose(const kernels::KernelTable& k, platform::Arena& arena, int h, int w, int c_in, int c_out) {
  auto weights = random_floats(arena, static_cast<std::size_t>(c_in * c_out * 16), 4, -0.05F, 0.05F);
  auto plan = std::make_shared<kernels::PackedConvTranspose>(std::move(
      kernels::pack_conv_transpose2d(c_in, c_out, 4, 1, kernels::Activation::kPrelu, {weights, {}, nullptr, weights.first(1)}, arena))
                                                             .value());
  const ConstHwc in = channels_last<const float>(random_floats(arena, static_cast<std::size_t>(h * w * c_in), 5, -1, 1).data(), h, w, c_in);
  const Hwc out = channels_last(arena.allocate_array<float>(static_cast<std::size_t>(4 * h * w * c_out)).data(), 2 * h, 2 * w, c_out);
  BenchCase bc;
  bc.name = "deconv4x4s2_" + std::to_string(c_in) + "_" + std::to_string(c_out);
  bc.shape = shape_of(h, w, c_in) + "->" + shape_of(2 * h, 2 * w, c_out);
  bc.flops = 2.0 * h * w * c_in * c_out * 16;  // every input pixel meets all 16 taps
  bc.limit = "fma";
  bc.run = [&k, plan, in, out](int part, int parts) {
    for (int phase = 0; phase < 4; ++phase) {
      const Hwc view = kernels::conv_transpose_phase_view(out, phase / 2, phase % 2);
      kernels::ConvArgs a;
      a.plan = &plan->phases[static_cast<std::size_t>(phase)];
      a.sources[0] = in;
      a.output = view;
      std::tie(a.row_begin, a.row_end) = share(static_cast<int>(view.shape(0)), part, parts);
      k.conv(a);
    }
  };
  return bc;
}

BenchCase flow_warp(const kernels::KernelTable& k, platform::Arena& arena, int h, int w, int c) {
  const ConstHwc in = channels_last<const float>(random_floats(arena, static_cast<std::size_t>(h * w * c), 6, -1, 1).data(), h, w, c);
  // Motion of a few cells per frame, as the heatmap flows DMVFN predicts.
  const ConstHwc flow = channels_last<const float>(random_floats(arena, static_cast<std::size_t>(h * w * 2), 7, -3, 3).data(), h, w, 2);
  const Hwc out = channels_last(arena.allocate_array<float>(static_cast<std::size_t>(h * w * c)).data(), h, w, c);
  BenchCase bc;
  bc.name = "flow_warp_" + std::to_string(c);
  bc.shape = shape_of(h, w, c);
  bc.bytes = 4.0 * h * w * (2.0 * c + 2);  // input and output once each, plus the flow
  bc.limit = "bandwidth";
  bc.run = [&k, in, flow, out, h](int part, int parts) {
    kernels::FlowWarpArgs a;
    a.input = in;
    a.flow = flow;
    a.output = out;
    std::tie(a.row_begin, a.row_end) = share(h, part, parts);
    k.flow_warp(a);
  };
  return bc;
}

BenchCase affine_warp(const kernels::KernelTable& k, platform::Arena& arena, int h, int w, int c) {
  const ConstHwc in = channels_last<const float>(random_floats(arena, static_cast<std::size_t>(h * w * c), 8, -1, 1).data(), h, w, c);
  const Hwc out = channels_last(arena.allocate_array<float>(static_cast<std::size_t>(h * w * c)).data(), h, w, c);
  BenchCase bc;
  bc.name = "affine_warp_" + std::to_string(c);
  bc.shape = shape_of(h, w, c);
  bc.bytes = 4.0 * h * w * 2.0 * c;
  bc.limit = "bandwidth";
  // A neighbour 8 m ahead and 2 m to the side, turned by 10 degrees (0.125 m cells).
  const float ca = std::cos(0.1745F), sa = std::sin(0.1745F);
  const std::array<float, 6> m = {ca, -sa, 64.0F, sa, ca, -16.0F};
  bc.run = [&k, in, out, h, m](int part, int parts) {
    kernels::AffineWarpArgs a;
    a.input = in;
    a.matrix = m;
    a.output = out;
    std::tie(a.row_begin, a.row_end) = share(h, part, parts);
    k.affine_warp(a);
  };
  return bc;
}

BenchCase attention(const kernels::KernelTable& k, platform::Arena& arena, int h, int w, int c, int agents, int heads,
                    bool projections) {
  auto plan = std::make_shared<kernels::PackedAttention>();
  if (projections) {
    const auto cc = static_cast<std::size_t>(c);
    *plan = std::move(kernels::pack_attention(c, heads, random_floats(arena, 3 * cc * cc, 9, -0.1F, 0.1F),
                                              random_floats(arena, 3 * cc, 10, -0.1F, 0.1F),
                                              random_floats(arena, cc * cc, 11, -0.1F, 0.1F),
                                              random_floats(arena, cc, 12, -0.1F, 0.1F), arena))
                .value();
  } else {
    *plan = std::move(kernels::plain_attention(c, heads)).value();
  }
  auto args = std::make_shared<kernels::FuseAttentionArgs>();
  args->plan = plan.get();
  args->agents = agents;
  for (int j = 0; j < agents; ++j) {
    args->features[static_cast<std::size_t>(j)] = channels_last<const float>(
        random_floats(arena, static_cast<std::size_t>(h * w * c), 20 + static_cast<std::uint32_t>(j), -1, 1).data(), h, w, c);
    args->confidence[static_cast<std::size_t>(j)] = channels_last<const float>(
        random_floats(arena, static_cast<std::size_t>(h * w), 40 + static_cast<std::uint32_t>(j), 0, 1).data(), h, w, 1);
  }
  args->output = channels_last(arena.allocate_array<float>(static_cast<std::size_t>(h * w * c)).data(), h, w, c);
  // Scratch for up to kMaxParts concurrent parts.
  constexpr std::size_t kMaxParts = 8;
  const std::size_t scratch = kernels::fuse_attention_scratch(w, c, agents);
  std::span<float> scratch_all = arena.allocate_array<float>(kMaxParts * scratch);
  BenchCase bc;
  bc.name = std::string("attention_") + std::to_string(agents) + "agents_" + std::to_string(heads) + "heads" +
            (projections ? "_proj" : "");
  bc.shape = shape_of(h, w, c);
  const double cells = static_cast<double>(h) * w;
  bc.bytes = 4.0 * cells * (static_cast<double>(agents) * (c + 1) + c);
  if (projections) {
    // q and the output projection once per cell, keys and values per agent; plus the core.
    bc.flops = cells * (2.0 * c * c * (2 + 2.0 * agents) + 4.0 * agents * c);
    bc.limit = "fma";
  } else {
    bc.limit = "bandwidth";
  }
  bc.run = [&k, args, plan, scratch_all, scratch, h, kMaxParts](int part, int parts) {
    kernels::FuseAttentionArgs a = *args;
    std::tie(a.row_begin, a.row_end) = share(h, part, parts);
    a.scratch = scratch_all.subspan(static_cast<std::size_t>(part) % kMaxParts * scratch, scratch);
    kernels::fuse_attention(k, a);
  };
  return bc;
}

// The memory floor of the attention case without projections: read the agents' maps, write
// one, no arithmetic beyond an add.
BenchCase attention_floor(platform::Arena& arena, int h, int w, int c, int agents) {
  const auto n = static_cast<std::size_t>(h) * static_cast<std::size_t>(w) * static_cast<std::size_t>(c);
  auto inputs = std::make_shared<std::vector<const float*>>();
  for (int j = 0; j < agents; ++j) inputs->push_back(random_floats(arena, n, 60 + static_cast<std::uint32_t>(j), -1, 1).data());
  float* out = arena.allocate_array<float>(n).data();
  BenchCase bc;
  bc.name = "stream_floor_" + std::to_string(agents) + "in_1out";
  bc.shape = shape_of(h, w, c);
  bc.bytes = 4.0 * static_cast<double>(n) * (agents + 1);
  bc.limit = "bandwidth";
  bc.run = [inputs, out, h, w, c](int part, int parts) {
    const auto [begin, end] = share(h, part, parts);
    const auto row = static_cast<std::size_t>(w) * static_cast<std::size_t>(c);
    std::array<const float*, kernels::kMaxAgents> from{};
    for (std::size_t j = 0; j < inputs->size(); ++j) from[j] = (*inputs)[j] + static_cast<std::size_t>(begin) * row;
    stream_sum(from.data(), static_cast<int>(inputs->size()), out + static_cast<std::size_t>(begin) * row,
               static_cast<std::size_t>(end - begin) * row);
  };
  return bc;
}

BenchCase max_pool(const kernels::KernelTable& k, platform::Arena& arena, int h, int w, int c) {
  const ConstHwc in = channels_last<const float>(random_floats(arena, static_cast<std::size_t>(h * w * c), 13, -1, 1).data(), h, w, c);
  const Hwc out = channels_last(arena.allocate_array<float>(static_cast<std::size_t>(h * w * c / 4)).data(), h / 2, w / 2, c);
  BenchCase bc;
  bc.name = "maxpool2x2_" + std::to_string(c);
  bc.shape = shape_of(h, w, c);
  bc.bytes = 4.0 * h * w * c * 1.25;
  bc.limit = "bandwidth";
  bc.run = [&k, in, out](int part, int parts) {
    kernels::PoolArgs a;
    a.input = in;
    a.output = out;
    std::tie(a.row_begin, a.row_end) = share(static_cast<int>(out.shape(0)), part, parts);
    k.pool(a);
  };
  return bc;
}

}  // namespace

std::vector<BenchCase> core_cases(const kernels::KernelTable& table, platform::Arena& arena, bool quick) {
  std::vector<BenchCase> cases;
  cases.push_back(conv3x3(table, arena, 96, 288, 64));
  if (!quick) cases.push_back(conv3x3(table, arena, 192, 576, 64));
  cases.push_back(conv_transpose(table, arena, 96, 288, 64, 32));
  cases.push_back(flow_warp(table, arena, quick ? 96 : 192, quick ? 288 : 576, 64));
  cases.push_back(affine_warp(table, arena, quick ? 96 : 192, quick ? 288 : 576, 64));
  cases.push_back(attention(table, arena, 96, 288, 64, 5, 8, true));
  // The core of the case above alone: its heads narrower than a vector.
  cases.push_back(attention(table, arena, 96, 288, 64, 5, 8, false));
  cases.push_back(attention(table, arena, quick ? 96 : 192, quick ? 288 : 576, 64, 5, 1, false));
  cases.push_back(attention_floor(arena, quick ? 96 : 192, quick ? 288 : 576, 64, 5));
  cases.push_back(max_pool(table, arena, quick ? 96 : 192, quick ? 288 : 576, 64));
  return cases;
}

}  // namespace s2d::tools::bench
