// Packing of PyTorch convolution weights into the tap-list layout of conv.hpp (init time).

#include <cmath>
#include <functional>
#include <string>

#include "s2d/kernels/conv.hpp"

namespace s2d::kernels {

namespace {

using platform::Expected;
using platform::InitError;
using platform::unexpected;

// The weight of output channel `co`, channel `ci` of the tap's source, for tap `t`.
using WeightAt = std::function<float(int co, int ci, int t)>;

InitError error(const std::string& what) { return InitError{"conv: " + what}; }

struct Fold {
  std::vector<float> scale;
  std::vector<float> bias;
};

// Folds eval-mode batch-norm into a per-channel scale of the weights and a new bias:
// bn(conv(x) + b) = gamma (conv(x) + b - mean) / sqrt(var + eps) + beta.
Expected<Fold, InitError> fold_bias(int out_channels, const ConvWeights& w) {
  const auto n = static_cast<std::size_t>(out_channels);
  Fold f{std::vector<float>(n, 1.0F), std::vector<float>(n, 0.0F)};
  if (!w.bias.empty()) {
    if (w.bias.size() != n) return unexpected(error("bias has " + std::to_string(w.bias.size()) + " values, expected " + std::to_string(n)));
    f.bias.assign(w.bias.begin(), w.bias.end());
  }
  if (w.bn != nullptr) {
    const BatchNorm& bn = *w.bn;
    if (bn.gamma.size() != n || bn.beta.size() != n || bn.mean.size() != n || bn.var.size() != n) {
      return unexpected(error("batch-norm parameters must have " + std::to_string(n) + " values each"));
    }
    for (std::size_t c = 0; c < n; ++c) {
      if (!(bn.var[c] + bn.eps > 0.0F)) return unexpected(error("batch-norm variance + eps must be positive"));
      const float s = bn.gamma[c] / std::sqrt(bn.var[c] + bn.eps);
      f.scale[c] = s;
      f.bias[c] = (f.bias[c] - bn.mean[c]) * s + bn.beta[c];
    }
  }
  return f;
}

Expected<PackedConv, InitError> pack(const std::vector<int>& source_channels, const std::vector<ConvTap>& taps,
                                     int out_channels, int stride, Activation activation, const ConvWeights& w,
                                     const WeightAt& weight_at, platform::Arena& arena) {
  if (out_channels < 1) return unexpected(error("out_channels must be positive"));
  if (source_channels.empty() || source_channels.size() > kMaxConvSources) {
    return unexpected(error("between 1 and " + std::to_string(kMaxConvSources) + " sources"));
  }
  if (taps.empty() || taps.size() > kMaxConvTaps) {
    return unexpected(error(std::to_string(taps.size()) + " taps; the kernel takes 1 to " + std::to_string(kMaxConvTaps)));
  }
  if (stride < 1) return unexpected(error("stride must be positive"));
  for (int c : source_channels) {
    if (c < 1 || c > kMaxConvChannels) {
      return unexpected(error("a source has " + std::to_string(c) + " channels; 1 to " + std::to_string(kMaxConvChannels)));
    }
  }
  auto fold = fold_bias(out_channels, w);
  if (!fold) return unexpected(fold.error());

  PackedConv p;
  p.out_channels = out_channels;
  p.stride = stride;
  p.activation = activation;
  p.source_count = static_cast<int>(source_channels.size());
  for (std::size_t s = 0; s < source_channels.size(); ++s) p.source_channels[s] = source_channels[s];
  p.tap_count = static_cast<int>(taps.size());
  std::int64_t offset = 0;
  for (std::size_t t = 0; t < taps.size(); ++t) {
    p.taps[t] = taps[t];
    p.tap_offset[t] = offset;
    offset += static_cast<std::int64_t>(source_channels[taps[t].source]) * kConvBlock;
  }

  const int blocks = p.blocks();
  const auto padded = static_cast<std::size_t>(blocks) * kConvBlock;
  std::span<float> weights = arena.allocate_array<float>(static_cast<std::size_t>(offset) * static_cast<std::size_t>(blocks));
  std::span<float> bias = arena.allocate_array<float>(padded);
  std::span<float> slopes;
  if (activation == Activation::kPrelu) slopes = arena.allocate_array<float>(padded);
  if (weights.empty() || bias.empty() || (activation == Activation::kPrelu && slopes.empty())) {
    return unexpected(error("arena too small for the packed weights"));
  }
  for (int b = 0; b < blocks; ++b) {
    float* block = weights.data() + static_cast<std::int64_t>(b) * offset;
    for (int t = 0; t < p.tap_count; ++t) {
      const auto ut = static_cast<std::size_t>(t);
      float* tap = block + p.tap_offset[ut];
      for (int ci = 0; ci < source_channels[p.taps[ut].source]; ++ci) {
        for (int l = 0; l < kConvBlock; ++l) {
          const int co = b * kConvBlock + l;
          tap[ci * kConvBlock + l] = co < out_channels ? weight_at(co, ci, t) * fold->scale[static_cast<std::size_t>(co)] : 0.0F;
        }
      }
    }
  }
  for (int co = 0; co < out_channels; ++co) bias[static_cast<std::size_t>(co)] = fold->bias[static_cast<std::size_t>(co)];
  if (activation == Activation::kPrelu) {
    if (w.slopes.size() != 1 && w.slopes.size() != static_cast<std::size_t>(out_channels)) {
      return unexpected(error("PReLU needs 1 or out_channels slopes, got " + std::to_string(w.slopes.size())));
    }
    for (int co = 0; co < out_channels; ++co) {
      slopes[static_cast<std::size_t>(co)] = w.slopes[w.slopes.size() == 1 ? 0 : static_cast<std::size_t>(co)];
    }
    p.slopes = slopes;
  }
  p.weights = weights;
  p.bias = bias;
  return p;
}

bool offset_fits(int v) { return v >= -128 && v <= 127; }

}  // namespace

std::int64_t PackedConv::block_floats() const noexcept {
  return tap_count == 0 ? 0
                        : tap_offset[static_cast<std::size_t>(tap_count - 1)] +
                              static_cast<std::int64_t>(source_channels[taps[static_cast<std::size_t>(tap_count - 1)].source]) *
                                  kConvBlock;
}

Expected<PackedConv, InitError> pack_conv2d(const Conv2dSpec& spec, const ConvWeights& weights, platform::Arena& arena) {
  int in_channels = 0;
  for (int c : spec.source_channels) in_channels += c;
  const std::size_t expected = static_cast<std::size_t>(spec.out_channels) * static_cast<std::size_t>(in_channels) *
                               static_cast<std::size_t>(spec.kernel_h) * static_cast<std::size_t>(spec.kernel_w);
  if (spec.kernel_h < 1 || spec.kernel_w < 1) return unexpected(error("kernel size must be positive"));
  if (weights.weight.size() != expected) {
    return unexpected(error("weight has " + std::to_string(weights.weight.size()) + " values, [out][in][kh][kw] needs " +
                            std::to_string(expected)));
  }
  std::vector<ConvTap> taps;
  std::vector<int> tap_channel_base;  // first input channel of the tap's source
  std::vector<int> tap_ky, tap_kx;
  int base = 0;
  for (std::size_t s = 0; s < spec.source_channels.size(); ++s) {
    for (int ky = 0; ky < spec.kernel_h; ++ky) {
      for (int kx = 0; kx < spec.kernel_w; ++kx) {
        const int dy = ky - spec.pad_h;
        const int dx = kx - spec.pad_w;
        if (!offset_fits(dy) || !offset_fits(dx)) return unexpected(error("kernel or padding too large"));
        taps.push_back({static_cast<std::uint8_t>(s), static_cast<std::int8_t>(dy), static_cast<std::int8_t>(dx)});
        tap_channel_base.push_back(base);
        tap_ky.push_back(ky);
        tap_kx.push_back(kx);
      }
    }
    base += spec.source_channels[s];
  }
  const WeightAt at = [&](int co, int ci, int t) {
    const auto ut = static_cast<std::size_t>(t);
    const std::size_t index =
        ((static_cast<std::size_t>(co) * static_cast<std::size_t>(in_channels) + static_cast<std::size_t>(tap_channel_base[ut] + ci)) *
             static_cast<std::size_t>(spec.kernel_h) + static_cast<std::size_t>(tap_ky[ut])) *
            static_cast<std::size_t>(spec.kernel_w) + static_cast<std::size_t>(tap_kx[ut]);
    return weights.weight[index];
  };
  return pack(spec.source_channels, taps, spec.out_channels, spec.stride, spec.activation, weights, at, arena);
}

Expected<PackedConv, InitError> pack_temporal_conv(int frames, int in_channels, int out_channels, Activation activation,
                                                   const ConvWeights& weights, platform::Arena& arena) {
  if (frames < 1 || frames > kMaxConvSources) {
    return unexpected(error("temporal convolution over 1 to " + std::to_string(kMaxConvSources) + " frames"));
  }
  const std::size_t expected = static_cast<std::size_t>(out_channels) * static_cast<std::size_t>(in_channels) * static_cast<std::size_t>(frames);
  if (weights.weight.size() != expected) {
    return unexpected(error("weight has " + std::to_string(weights.weight.size()) + " values, [out][in][T][1][1] needs " +
                            std::to_string(expected)));
  }
  std::vector<ConvTap> taps;
  for (int t = 0; t < frames; ++t) taps.push_back({static_cast<std::uint8_t>(t), 0, 0});
  const WeightAt at = [&](int co, int ci, int t) {
    return weights.weight[(static_cast<std::size_t>(co) * static_cast<std::size_t>(in_channels) + static_cast<std::size_t>(ci)) *
                              static_cast<std::size_t>(frames) + static_cast<std::size_t>(t)];
  };
  return pack(std::vector<int>(static_cast<std::size_t>(frames), in_channels), taps, out_channels, 1, activation, weights,
              at, arena);
}

Expected<PackedConvTranspose, InitError> pack_conv_transpose2d(int in_channels, int out_channels, int kernel,
                                                               int padding, Activation activation,
                                                               const ConvWeights& weights, platform::Arena& arena) {
  if (kernel < 2 || padding < 0 || padding >= kernel) return unexpected(error("transposed convolution needs kernel >= 2 and 0 <= padding < kernel"));
  const std::size_t expected = static_cast<std::size_t>(in_channels) * static_cast<std::size_t>(out_channels) *
                               static_cast<std::size_t>(kernel) * static_cast<std::size_t>(kernel);
  if (weights.weight.size() != expected) {
    return unexpected(error("weight has " + std::to_string(weights.weight.size()) + " values, [in][out][k][k] needs " +
                            std::to_string(expected)));
  }
  PackedConvTranspose result;
  result.kernel = kernel;
  result.padding = padding;
  for (int py = 0; py < 2; ++py) {
    for (int px = 0; px < 2; ++px) {
      // Output row 2m + py receives input row i through kernel row ky when
      // 2i - padding + ky = 2m + py, i.e. i = m + (py + padding - ky) / 2 for ky of the
      // right parity: each phase is an ordinary stride-1 convolution with those taps.
      std::vector<ConvTap> taps;
      std::vector<int> tap_ky, tap_kx;
      for (int ky = 0; ky < kernel; ++ky) {
        if ((py + padding - ky) % 2 != 0) continue;
        for (int kx = 0; kx < kernel; ++kx) {
          if ((px + padding - kx) % 2 != 0) continue;
          taps.push_back({0, static_cast<std::int8_t>((py + padding - ky) / 2), static_cast<std::int8_t>((px + padding - kx) / 2)});
          tap_ky.push_back(ky);
          tap_kx.push_back(kx);
        }
      }
      const WeightAt at = [&](int co, int ci, int t) {
        const auto ut = static_cast<std::size_t>(t);
        return weights.weight[((static_cast<std::size_t>(ci) * static_cast<std::size_t>(out_channels) + static_cast<std::size_t>(co)) *
                                   static_cast<std::size_t>(kernel) + static_cast<std::size_t>(tap_ky[ut])) *
                                  static_cast<std::size_t>(kernel) + static_cast<std::size_t>(tap_kx[ut])];
      };
      auto phase = pack({in_channels}, taps, out_channels, 1, activation, weights, at, arena);
      if (!phase) return unexpected(phase.error());
      result.phases[static_cast<std::size_t>(2 * py + px)] = *phase;
    }
  }
  return result;
}

Hwc conv_transpose_phase_view(Hwc output, int py, int px) noexcept {
  const std::int64_t h = (output.shape(0) - py + 1) / 2;
  const std::int64_t w = (output.shape(1) - px + 1) / 2;
  float* origin = output.data() + py * output.stride(0) + px * output.stride(1);
  return Hwc(origin, {h, w, output.shape(2)}, {2 * output.stride(0), 2 * output.stride(1), output.stride(2)});
}

}  // namespace s2d::kernels
