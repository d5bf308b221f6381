#include "s2d/runtime/perception/perception_model.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <string>
#include <vector>

namespace s2d::runtime::perception {
namespace {

using kernels::Activation;
using kernels::ConstHwc;
using kernels::Hwc;
using platform::Expected;
using platform::InitError;
using platform::Errc;
using platform::Status;
using platform::unexpected;

constexpr float kBatchNormEps = 1e-3F;  // the mirror's nn.BatchNorm2d(eps=1e-3), PointPillars' value
constexpr std::int64_t kNear = 1;                // decode_near searches the cells within 1 of the point's
constexpr std::int64_t kWindow = 2 * kNear + 3;  // and decodes them with all of their 3 x 3 neighbours

std::size_t floats_of(std::int64_t h, std::int64_t w, std::int64_t c) { return static_cast<std::size_t>(h * w * c); }

// Loads weights by their PyTorch names; every error names the file and the tensor.
class WeightReader {
 public:
  explicit WeightReader(const SafetensorsFile& file) : file_(file) {}

  template <std::size_t Rank>
  Expected<std::span<const float>, InitError> get(const std::string& name, const std::array<std::int64_t, Rank>& shape) {
    auto view = file_.f32<Rank>(name, shape);
    if (!view) return unexpected(view.error());
    const std::span<const float> values(view->data(), static_cast<std::size_t>(view->size()));
    // A NaN weight would make every downstream map NaN without any error: refuse it here.
    for (float v : values) {
      if (!std::isfinite(v)) return unexpected(InitError{file_.path() + ": " + name + ": a value is not finite"});
    }
    return values;
  }

  // nn.BatchNorm2d's four tensors under `prefix`.
  Expected<kernels::BatchNorm, InitError> batch_norm(const std::string& prefix, int channels) {
    const std::array<std::int64_t, 1> shape{channels};
    auto gamma = get(prefix + ".weight", shape);
    auto beta = get(prefix + ".bias", shape);
    auto mean = get(prefix + ".running_mean", shape);
    auto var = get(prefix + ".running_var", shape);
    for (auto* part : {&gamma, &beta, &mean, &var}) {
      if (!*part) return unexpected(part->error());
    }
    return kernels::BatchNorm{*gamma, *beta, *mean, *var, kBatchNormEps};
  }

  const SafetensorsFile& file() const { return file_; }

 private:
  const SafetensorsFile& file_;
};

InitError in_file(const SafetensorsFile& file, const InitError& error) {
  return InitError{file.path() + ": " + error.message};
}

// Conv2d (no bias) -> BatchNorm2d -> ReLU, the block of the backbone and the shared head:
// weights `<prefix>.conv.weight` and `<prefix>.bn.*`.
Expected<kernels::PackedConv, InitError> conv_bn_relu(WeightReader& w, const std::string& prefix,
                                                       std::vector<int> sources, int out, int kernel, int stride,
                                                       platform::Arena& arena) {
  int in = 0;
  for (int c : sources) in += c;
  auto weight = w.get<4>(prefix + ".conv.weight", {out, in, kernel, kernel});
  if (!weight) return unexpected(weight.error());
  auto bn = w.batch_norm(prefix + ".bn", out);
  if (!bn) return unexpected(bn.error());
  kernels::Conv2dSpec spec;
  spec.source_channels = std::move(sources);
  spec.out_channels = out;
  spec.kernel_h = spec.kernel_w = kernel;
  spec.stride = stride;
  spec.pad_h = spec.pad_w = kernel / 2;
  spec.activation = Activation::kRelu;
  auto packed = kernels::pack_conv2d(spec, {*weight, {}, &*bn, {}}, arena);
  if (!packed) return unexpected(in_file(w.file(), InitError{prefix + ": " + packed.error().message}));
  return packed;
}

// One stage of the backbone: as many 3x3 blocks as `blocks` holds (`<prefix>0`, `<prefix>1`,
// ...), the first of stride 2 from `in` channels, the rest `channels` -> `channels`.
Expected<void, InitError> load_stage(WeightReader& w, const std::string& prefix, int in, int channels,
                                     std::span<kernels::PackedConv> blocks, platform::Arena& arena) {
  for (std::size_t k = 0; k < blocks.size(); ++k) {
    auto block = conv_bn_relu(w, prefix + std::to_string(k), {k == 0 ? in : channels}, channels, 3, k == 0 ? 2 : 1, arena);
    if (!block) return unexpected(block.error());
    blocks[k] = *block;
  }
  return {};
}

// ConvTranspose2d 2x2 stride 2 (no bias) -> BatchNorm2d -> ReLU: `<prefix>.conv.weight`
// ([in][out][2][2]) and `<prefix>.bn.*`.
Expected<kernels::PackedConvTranspose, InitError> deconv_bn_relu(WeightReader& w, const std::string& prefix, int in,
                                                                 int out, platform::Arena& arena) {
  auto weight = w.get<4>(prefix + ".conv.weight", {in, out, 2, 2});
  if (!weight) return unexpected(weight.error());
  auto bn = w.batch_norm(prefix + ".bn", out);
  if (!bn) return unexpected(bn.error());
  auto packed = kernels::pack_conv_transpose2d(in, out, 2, 0, Activation::kRelu, {*weight, {}, &*bn, {}}, arena);
  if (!packed) return unexpected(in_file(w.file(), InitError{prefix + ": " + packed.error().message}));
  return packed;
}

// A 1x1 Conv2d with bias: `<prefix>.weight`, `<prefix>.bias`.
Expected<kernels::PackedConv, InitError> conv1x1(WeightReader& w, const std::string& prefix, int in, int out,
                                                  Activation activation, platform::Arena& arena) {
  auto weight = w.get<4>(prefix + ".weight", {out, in, 1, 1});
  if (!weight) return unexpected(weight.error());
  auto bias = w.get<1>(prefix + ".bias", {out});
  if (!bias) return unexpected(bias.error());
  kernels::Conv2dSpec spec;
  spec.source_channels = {in};
  spec.out_channels = out;
  spec.kernel_h = spec.kernel_w = 1;
  spec.pad_h = spec.pad_w = 0;
  spec.activation = activation;
  auto packed = kernels::pack_conv2d(spec, {*weight, *bias, nullptr, {}}, arena);
  if (!packed) return unexpected(in_file(w.file(), InitError{prefix + ": " + packed.error().message}));
  return packed;
}

}  // namespace

struct PerceptionModel::Layers {
  // Loads every layer of `m`'s profile into `m`.
  static Expected<void, InitError> load(PerceptionModel& m, WeightReader& w, platform::Arena& arena) {
    const PerceptionProfile& p = m.profile_;
    const int P = p.pillar_channels, D = p.feature_channels, B = p.down_channels;
    if (auto s = load_pfn(m, w, arena); !s) return s;
    auto c0 = conv_bn_relu(w, "backbone.conv0", {P}, D, 3, 1, arena);
    if (!c0) return unexpected(c0.error());
    m.conv0_ = *c0;
    if (auto s = load_stage(w, "backbone.down", D, B, m.down_blocks(), arena); !s) return s;
    if (auto s = load_deep_stage(m, w, arena); !s) return s;
    auto up = deconv_bn_relu(w, "backbone.up", B, D, arena);
    if (!up) return unexpected(up.error());
    m.up_ = *up;
    auto merge = conv_bn_relu(w, "backbone.merge", {D, D}, D, 1, 1, arena);
    if (!merge) return unexpected(merge.error());
    m.merge_ = *merge;
    if (auto s = load_decoder(m.decoder_, "decoder", p, w, arena); !s) return s;
    if (m.has_fused_decoder_) {
      if (auto s = load_decoder(m.fused_decoder_, kFusedDecoder, p, w, arena); !s) return s;
    }
    return load_fusion(m, w, arena);
  }

  static Expected<void, InitError> load_deep_stage(PerceptionModel& m, WeightReader& w, platform::Arena& arena) {
    const PerceptionProfile& p = m.profile_;
    const int B = p.down_channels, B4 = p.deep_channels;
    if (p.deep_blocks == 0) return {};
    if (auto s = load_stage(w, "backbone.deep", B, B4, m.deep_blocks(), arena); !s) return s;
    auto up = deconv_bn_relu(w, "backbone.deep_up", B4, B, arena);
    if (!up) return unexpected(up.error());
    m.deep_up_ = *up;
    auto mid = conv_bn_relu(w, "backbone.mid", {B, B}, B, 1, 1, arena);
    if (!mid) return unexpected(mid.error());
    m.mid_ = *mid;
    return {};
  }

  // Folds the PFN's batch-norm into its linear layer (the kernel takes W x + b).
  static Expected<void, InitError> load_pfn(PerceptionModel& m, WeightReader& w, platform::Arena& arena) {
    const int P = m.profile_.pillar_channels;
    auto weight = w.get<2>("pfn.linear.weight", {P, kernels::kPillarFeatures});
    if (!weight) return unexpected(weight.error());
    auto bn = w.batch_norm("pfn.bn", P);
    if (!bn) return unexpected(bn.error());
    m.pfn_weight_ = arena.allocate_array<float>(weight->size());
    m.pfn_bias_ = arena.allocate_array<float>(static_cast<std::size_t>(P));
    if (m.pfn_weight_.size() != weight->size() || m.pfn_bias_.size() != static_cast<std::size_t>(P)) {
      return unexpected(InitError{"perception: arena too small for the pillar feature net"});
    }
    for (std::size_t c = 0; c < static_cast<std::size_t>(P); ++c) {
      if (!(bn->var[c] + bn->eps > 0.0F)) {
        return unexpected(InitError{w.file().path() + ": pfn.bn.running_var: variance + eps must be positive"});
      }
      const float s = bn->gamma[c] / std::sqrt(bn->var[c] + bn->eps);
      for (std::size_t i = 0; i < kernels::kPillarFeatures; ++i) {
        m.pfn_weight_[c * kernels::kPillarFeatures + i] = (*weight)[c * kernels::kPillarFeatures + i] * s;
      }
      m.pfn_bias_[c] = bn->beta[c] - bn->mean[c] * s;
    }
    return {};
  }

  static Expected<void, InitError> load_decoder(DecoderHeads& heads, const std::string& prefix,
                                                const PerceptionProfile& p, WeightReader& w, platform::Arena& arena) {
    auto shared = conv_bn_relu(w, prefix + ".shared", {p.feature_channels}, p.head_channels, 3, 1, arena);
    if (!shared) return unexpected(shared.error());
    heads.shared = *shared;
    auto heat = conv1x1(w, prefix + ".heatmap", p.head_channels, kClasses, Activation::kNone, arena);
    if (!heat) return unexpected(heat.error());
    heads.heatmap = *heat;
    auto reg = conv1x1(w, prefix + ".regression", p.head_channels, kBoxChannels * kClasses, Activation::kNone, arena);
    if (!reg) return unexpected(reg.error());
    heads.regression = *reg;
    return {};
  }

  static Expected<void, InitError> load_fusion(PerceptionModel& m, WeightReader& w, platform::Arena& arena) {
    const PerceptionProfile& p = m.profile_;
    const int D = p.feature_channels, F = p.ffn_channels;
    auto ffn1 = conv1x1(w, "fusion.ffn1", D, F, Activation::kRelu, arena);
    if (!ffn1) return unexpected(ffn1.error());
    m.ffn1_ = *ffn1;
    if (auto ffn2 = load_ffn2(w, D, F, arena); ffn2) {
      m.ffn2_ = *ffn2;
    } else {
      return unexpected(ffn2.error());
    }
    if (p.attention_projections == kernels::AttentionProjections::kNone) {
      auto plain = kernels::plain_attention(D, p.attention_heads);
      if (!plain) return unexpected(plain.error());
      m.attention_ = *plain;
      return {};
    }
    if (p.attention_projections == kernels::AttentionProjections::kQuery) {
      auto wq = w.get<4>("fusion.query.weight", {D, D, 1, 1});
      auto bq = w.get<1>("fusion.query.bias", {D});
      if (!wq) return unexpected(wq.error());
      if (!bq) return unexpected(bq.error());
      auto attention = kernels::pack_query_attention(D, p.attention_heads, *wq, *bq, arena);
      if (!attention) return unexpected(in_file(w.file(), attention.error()));
      m.attention_ = *attention;
      return {};
    }
    auto in_w = w.get<2>("fusion.attention.in_proj_weight", {3 * D, D});
    auto in_b = w.get<1>("fusion.attention.in_proj_bias", {3 * D});
    auto out_w = w.get<2>("fusion.attention.out_proj.weight", {D, D});
    auto out_b = w.get<1>("fusion.attention.out_proj.bias", {D});
    for (auto* part : {&in_w, &in_b, &out_w, &out_b}) {
      if (!*part) return unexpected(part->error());
    }
    auto attention = kernels::pack_attention(D, p.attention_heads, *in_w, *in_b, *out_w, *out_b, arena);
    if (!attention) return unexpected(in_file(w.file(), attention.error()));
    m.attention_ = *attention;
    return {};
  }

  static Expected<kernels::PackedConv, InitError> load_ffn2(WeightReader& w, int D, int F, platform::Arena& arena) {
    // The residual A + W2 h is one convolution over the sources [h, A] with the weights
    // [W2 | I]: the add costs D x D multiply-adds per cell instead of a kernel of its own.
    auto w2 = w.get<4>("fusion.ffn2.weight", {D, F, 1, 1});
    auto b2 = w.get<1>("fusion.ffn2.bias", {D});
    if (!w2) return unexpected(w2.error());
    if (!b2) return unexpected(b2.error());
    std::vector<float> joined(static_cast<std::size_t>(D * (F + D)), 0.0F);
    for (int o = 0; o < D; ++o) {
      std::copy_n(w2->data() + o * F, F, joined.data() + o * (F + D));
      joined[static_cast<std::size_t>(o * (F + D) + F + o)] = 1.0F;
    }
    kernels::Conv2dSpec spec;
    spec.source_channels = {F, D};
    spec.out_channels = D;
    spec.kernel_h = spec.kernel_w = 1;
    spec.pad_h = spec.pad_w = 0;
    auto ffn2 = kernels::pack_conv2d(spec, {joined, *b2, nullptr, {}}, arena);
    if (!ffn2) return unexpected(in_file(w.file(), InitError{"fusion.ffn2: " + ffn2.error().message}));
    return ffn2;
  }
};

std::vector<WeightSpec> weight_specs(const PerceptionProfile& p, Decoders decoders) {
  const std::int64_t P = p.pillar_channels, D = p.feature_channels, B = p.down_channels, Hc = p.head_channels;
  const std::int64_t F = p.ffn_channels, C = kClasses;
  std::vector<WeightSpec> specs;
  const auto bn = [&](const std::string& prefix, std::int64_t n) {
    for (const char* part : {".weight", ".bias", ".running_mean", ".running_var"}) specs.push_back({prefix + part, {n}});
  };
  const auto block = [&](const std::string& prefix, std::vector<std::int64_t> shape) {
    const std::int64_t out = shape[0];
    specs.push_back({prefix + ".conv.weight", std::move(shape)});
    bn(prefix + ".bn", out);
  };
  specs.push_back({"pfn.linear.weight", {P, kernels::kPillarFeatures}});
  bn("pfn.bn", P);
  block("backbone.conv0", {D, P, 3, 3});
  for (int k = 0; k <= p.down_blocks; ++k) block("backbone.down" + std::to_string(k), {B, k == 0 ? D : B, 3, 3});
  const std::int64_t B4 = p.deep_channels;
  for (int k = 0; k < p.deep_blocks; ++k) block("backbone.deep" + std::to_string(k), {B4, k == 0 ? B : B4, 3, 3});
  if (p.deep_blocks > 0) {
    specs.push_back({"backbone.deep_up.conv.weight", {B4, B, 2, 2}});  // transposed: [in][out][k][k]
    bn("backbone.deep_up.bn", B);
    block("backbone.mid", {B, 2 * B, 1, 1});
  }
  specs.push_back({"backbone.up.conv.weight", {B, D, 2, 2}});
  bn("backbone.up.bn", D);
  block("backbone.merge", {D, 2 * D, 1, 1});
  const auto decoder = [&](const std::string& prefix) {
    block(prefix + ".shared", {Hc, D, 3, 3});
    specs.push_back({prefix + ".heatmap.weight", {C, Hc, 1, 1}});
    specs.push_back({prefix + ".heatmap.bias", {C}});
    specs.push_back({prefix + ".regression.weight", {kBoxChannels * C, Hc, 1, 1}});
    specs.push_back({prefix + ".regression.bias", {kBoxChannels * C}});
  };
  decoder("decoder");
  if (p.attention_projections == kernels::AttentionProjections::kQuery) {
    specs.push_back({"fusion.query.weight", {D, D, 1, 1}});
    specs.push_back({"fusion.query.bias", {D}});
  }
  if (p.attention_projections == kernels::AttentionProjections::kAll) {
    specs.push_back({"fusion.attention.in_proj_weight", {3 * D, D}});
    specs.push_back({"fusion.attention.in_proj_bias", {3 * D}});
    specs.push_back({"fusion.attention.out_proj.weight", {D, D}});
    specs.push_back({"fusion.attention.out_proj.bias", {D}});
  }
  specs.push_back({"fusion.ffn1.weight", {F, D, 1, 1}});
  specs.push_back({"fusion.ffn1.bias", {F}});
  specs.push_back({"fusion.ffn2.weight", {D, F, 1, 1}});
  specs.push_back({"fusion.ffn2.bias", {D}});
  if (decoders == Decoders::kEgoAndFused) decoder(kFusedDecoder);
  return specs;
}

Expected<void, InitError> write_random_weights(const PerceptionProfile& profile, const std::string& path,
                                               unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> unit(-1.0F, 1.0F);
  std::vector<std::vector<float>> storage;
  std::vector<TensorToWrite> tensors;
  for (const WeightSpec& spec : weight_specs(profile)) {
    std::int64_t n = 1;
    for (std::int64_t e : spec.shape) n *= e;
    std::vector<float>& values = storage.emplace_back(static_cast<std::size_t>(n));
    const std::string& name = spec.name;
    // ConvTranspose2d weights are [in][out][k][k]: the fan-in is in * k * k / 4 per output.
    const bool transposed = name.find("up.conv.weight") != std::string::npos;  // backbone.up, backbone.deep_up
    const std::int64_t fan_in = transposed                                    ? spec.shape[0]
                                : spec.shape.size() > 1                 ? n / spec.shape[0]
                                                                        : 1;
    const float bound = std::sqrt(3.0F / static_cast<float>(fan_in));
    for (float& v : values) {
      const float u = unit(rng);
      if (name.ends_with("running_var")) {
        v = 1.0F + 0.25F * u;
      } else if (name.ends_with("bn.weight")) {
        v = 1.0F + 0.25F * u;
      } else if (spec.shape.size() == 1) {
        v = 0.1F * u;
      } else {
        v = bound * u;
      }
    }
    tensors.push_back({spec.name, DType::kF32, spec.shape, std::as_bytes(std::span<const float>(values))});
  }
  return write_safetensors(path, tensors,
                           {{"profile", std::string(profile.name)},
                            {"geometry", profile_signature(profile)},
                            {kHeadingKey, kHeadingCode},
                            {"note", "untrained: random weights (write_random_weights), for timing and tests only"},
                            {"seed", std::to_string(seed)}});
}

std::size_t arena_bytes_for(const PerceptionProfile& p) noexcept {
  const std::size_t h = static_cast<std::size_t>(p.rows()), w = static_cast<std::size_t>(p.cols());
  const std::size_t cells = h * w;
  const std::size_t P = static_cast<std::size_t>(p.pillar_channels), D = static_cast<std::size_t>(p.feature_channels);
  const std::size_t B = static_cast<std::size_t>(p.down_channels), Hc = static_cast<std::size_t>(p.head_channels);
  const std::size_t F = static_cast<std::size_t>(p.ffn_channels);
  const auto pad16 = [](std::size_t c) { return (c + 15) / 16 * 16; };
  const std::size_t B4 = static_cast<std::size_t>(p.deep_channels), deep = static_cast<std::size_t>(p.deep_blocks);
  const std::size_t maps = cells * (P + 3 * D + Hc + kClasses + kBoxChannels * kClasses + 2 + 2 * D + F) +
                           2 * cells / 4 * B + (deep > 0 ? 2 * cells / 16 * B4 + cells / 4 * B : 0);
  const std::size_t pillar = static_cast<std::size_t>(p.grid.max_pillars) *
                             (static_cast<std::size_t>(p.grid.max_points_per_pillar) * 4 + P + 3);
  const std::size_t weights = 9 * pad16(D) * P + 9 * pad16(B) * (D + B * static_cast<std::size_t>(p.down_blocks)) +
                              4 * pad16(D) * B + pad16(D) * 2 * D + 2 * (9 * pad16(Hc) * D + 2 * 32 * Hc) +
                              4 * pad16(D) * D + pad16(F) * D + pad16(D) * (F + D) +
                              (deep > 0 ? 9 * pad16(B4) * (B + B4 * (deep - 1)) + 4 * pad16(B) * B4 + pad16(B) * 2 * B : 0);
  const std::size_t scratch = kernels::fuse_attention_scratch(static_cast<int>(w), p.feature_channels, kernels::kMaxAgents);
  return 4 * (maps + pillar + cells + weights + scratch) + (std::size_t{4} << 20);
}

Expected<PerceptionModel, InitError> PerceptionModel::create(const PerceptionProfile& profile,
                                                             const SafetensorsFile& weights,
                                                             const kernels::KernelTable& kernels,
                                                             platform::Arena& arena) {
  if (auto valid = validate(profile); !valid) return unexpected(valid.error());
  const auto& meta = weights.metadata();
  const auto named = meta.find("profile");
  if (named == meta.end() || named->second != profile.name) {
    return unexpected(InitError{weights.path() + ": weights are for profile '" +
                                (named == meta.end() ? std::string("(none)") : named->second) + "', not '" +
                                std::string(profile.name) + "' (metadata key 'profile')"});
  }
  const auto geometry = meta.find("geometry");
  if (geometry == meta.end() || geometry->second != profile_signature(profile)) {
    return unexpected(InitError{weights.path() + ": metadata 'geometry' is '" +
                                (geometry == meta.end() ? std::string("(none)") : geometry->second) +
                                "', profile '" + std::string(profile.name) + "' is '" + profile_signature(profile) + "'"});
  }
  const auto heading = meta.find(kHeadingKey);
  if (heading == meta.end() || heading->second != kHeadingCode) {
    return unexpected(InitError{weights.path() + ": metadata '" + kHeadingKey + "' is '" +
                                (heading == meta.end() ? std::string("(none)") : heading->second) + "', not '" +
                                kHeadingCode + "' (a file without it regresses the yaw itself: retrain it with "
                                "tools/train/train_perception.py --init FILE)"});
  }
  // Any tensor of the fused decoder means the file has one, and then all of it must be there.
  const std::string fused_prefix = std::string(kFusedDecoder) + ".";
  const bool fused_decoder = std::any_of(weights.tensors().begin(), weights.tensors().end(),
                                         [&](const TensorInfo& t) { return t.name.starts_with(fused_prefix); });
  // Every tensor must be one the graph reads: a left-over layer means the file was made for
  // another architecture, however its metadata reads.
  const std::vector<WeightSpec> specs =
      weight_specs(profile, fused_decoder ? Decoders::kEgoAndFused : Decoders::kEgoOnly);
  if (weights.tensor_count() != specs.size()) {
    for (const TensorInfo& t : weights.tensors()) {
      if (std::none_of(specs.begin(), specs.end(), [&](const WeightSpec& s) { return s.name == t.name; })) {
        return unexpected(InitError{weights.path() + ": tensor " + t.name + " is not a weight of profile '" +
                                    std::string(profile.name) + "'"});
      }
    }
  }
  PerceptionModel m;
  m.profile_ = profile;
  m.kernels_ = &kernels;
  m.has_fused_decoder_ = fused_decoder;
  WeightReader reader(weights);
  if (auto loaded = Layers::load(m, reader, arena); !loaded) return unexpected(loaded.error());
  if (auto allocated = m.allocate(arena); !allocated) return unexpected(allocated.error());
  return m;
}

Expected<void, InitError> PerceptionModel::allocate(platform::Arena& arena) {
  const PerceptionProfile& p = profile_;
  const std::int64_t H = p.rows(), W = p.cols(), D = p.feature_channels;
  bool ok = true;
  const auto map = [&](std::int64_t h, std::int64_t w, std::int64_t c) {
    std::span<float> s = arena.allocate_array<float>(floats_of(h, w, c));
    ok = ok && s.size() == floats_of(h, w, c);
    return kernels::channels_last(s.data(), h, w, c);
  };
  const auto sizes = kernels::pillar_buffer_sizes(p.grid);
  pillars_.cell_to_pillar = arena.allocate_array<std::int32_t>(sizes.cell_to_pillar);
  pillars_.pillar_cell = arena.allocate_array<std::int32_t>(sizes.pillar_slots);
  pillars_.pillar_count = arena.allocate_array<std::int32_t>(sizes.pillar_slots);
  pillars_.points = arena.allocate_array<float>(sizes.points);
  scatter_.written_cells = arena.allocate_array<std::int32_t>(sizes.pillar_slots);
  pillar_features_ = arena.allocate_array<float>(sizes.pillar_slots * static_cast<std::size_t>(p.pillar_channels));
  ok = ok && pillars_.cell_to_pillar.size() == sizes.cell_to_pillar && pillars_.points.size() == sizes.points &&
       !pillar_features_.empty() && scatter_.written_cells.size() == sizes.pillar_slots &&
       pillars_.pillar_count.size() == sizes.pillar_slots;
  canvas_ = map(H, W, p.pillar_channels);
  c0_ = map(H, W, D);
  down_a_ = map(H / 2, W / 2, p.down_channels);
  down_b_ = map(H / 2, W / 2, p.down_channels);
  if (p.deep_blocks > 0) {
    deep_a_ = map(H / 4, W / 4, p.deep_channels);
    deep_b_ = map(H / 4, W / 4, p.deep_channels);
    deep_up_map_ = map(H / 2, W / 2, p.down_channels);
  }
  up_map_ = map(H, W, D);
  features_ = map(H, W, D);
  shared_map_ = map(H, W, p.head_channels);
  heatmap_ = map(H, W, kClasses);
  regression_ = map(H, W, kBoxChannels * kClasses);
  channel_max_ = map(H, W, 1);
  confidence_ = map(H, W, 1);
  attended_ = map(H, W, D);
  hidden_ = map(H, W, p.ffn_channels);
  fused_ = map(H, W, D);
  attention_scratch_ = arena.allocate_array<float>(
      kernels::fuse_attention_scratch(static_cast<int>(W), static_cast<int>(D), kernels::kMaxAgents));
  candidates_ = arena.allocate_array<kernels::Candidate>(static_cast<std::size_t>(p.max_candidates));
  boxes_ = arena.allocate_array<kernels::Detection>(static_cast<std::size_t>(p.max_candidates));
  kept_ = arena.allocate_array<std::int32_t>(static_cast<std::size_t>(p.max_detections));
  detections_ = arena.allocate_array<kernels::Detection>(static_cast<std::size_t>(p.max_detections));
  window_shared_ = map(kWindow, kWindow, p.head_channels);
  window_heatmap_ = map(kWindow, kWindow, kClasses);
  window_regression_ = map(kWindow, kWindow, kBoxChannels * kClasses);
  ok = ok && !attention_scratch_.empty() && !candidates_.empty() && !boxes_.empty() && !kept_.empty() &&
       !detections_.empty();
  if (!ok) {
    return unexpected(InitError{"perception: arena too small for profile '" + std::string(p.name) + "' (needs about " +
                                std::to_string(arena_bytes_for(p) >> 20) + " MiB)"});
  }
  kernels::prepare_pillar_buffers(pillars_);
  gaussian_ = kernels::where2comm_gaussian(1.0F);
  return {};
}

void PerceptionModel::conv(const kernels::PackedConv& plan, ConstHwc source, Hwc out) const noexcept {
  conv(plan, source, ConstHwc{}, out);
}

void PerceptionModel::conv(const kernels::PackedConv& plan, ConstHwc first, ConstHwc second, Hwc out) const noexcept {
  kernels::ConvArgs a;
  a.plan = &plan;
  a.sources[0] = first;
  a.sources[1] = second;
  a.output = out;
  a.row_begin = 0;
  a.row_end = static_cast<int>(out.shape(0));
  kernels_->conv(a);
}

void PerceptionModel::conv_transpose(const kernels::PackedConvTranspose& plan, ConstHwc source,
                                     Hwc out) const noexcept {
  for (int phase = 0; phase < 4; ++phase) {
    conv(plan.phases[static_cast<std::size_t>(phase)], source, kernels::conv_transpose_phase_view(out, phase / 2, phase % 2));
  }
}

void PerceptionModel::run_stage(std::span<const kernels::PackedConv> blocks, ConstHwc source, Hwc& out,
                                Hwc& spare) const noexcept {
  conv(blocks[0], source, out);
  for (std::size_t k = 1; k < blocks.size(); ++k) {
    conv(blocks[k], out, spare);
    std::swap(out, spare);
  }
}

Status PerceptionModel::encode(std::span<const float> xyzi, std::size_t point_count) noexcept {
  if (xyzi.size() < 4 * point_count) return Status(Errc::kInvalidArgument, "perception: fewer floats than 4 per point");
  pillar_stats_ = kernels::group_points(profile_.grid, xyzi, point_count, pillars_);
  kernels::PillarNetArgs net;
  net.grid = &profile_.grid;
  net.buffers = &pillars_;
  net.weight = pfn_weight_;
  net.bias = pfn_bias_;
  net.channels = profile_.pillar_channels;
  net.pillar_begin = 0;
  net.pillar_end = static_cast<int>(pillar_stats_.pillars);
  net.features = pillar_features_;
  kernels_->pillar_net(net);
  kernels::scatter_pillars(pillars_, pillar_features_, static_cast<int>(pillar_stats_.pillars), canvas_, scatter_);

  conv(conv0_, canvas_, c0_);
  Hwc d = down_a_, spare = down_b_;
  run_stage(down_blocks(), c0_, d, spare);
  if (profile_.deep_blocks > 0) {
    Hwc deep = deep_a_, deep_spare = deep_b_;
    run_stage(deep_blocks(), d, deep, deep_spare);
    conv_transpose(deep_up_, deep, deep_up_map_);
    conv(mid_, d, deep_up_map_, spare);  // [d, u4] as two sources, as merge does below
    std::swap(d, spare);
  }
  conv_transpose(up_, d, up_map_);
  conv(merge_, c0_, up_map_, features_);  // the concatenation [c0, u] as two sources, never built
  return Status::ok();
}

Status PerceptionModel::decode(ConstHwc features) noexcept { return decode_with(decoder_, features); }

Status PerceptionModel::decode_fused() noexcept {
  return decode_with(has_fused_decoder_ ? fused_decoder_ : decoder_, fused_);
}

Status PerceptionModel::decode_with(const DecoderHeads& heads, ConstHwc features) noexcept {
  if (features.shape(0) != profile_.rows() || features.shape(1) != profile_.cols() ||
      features.shape(2) != profile_.feature_channels || features.stride(2) != 1) {
    return Status(Errc::kInvalidArgument, "perception: decode input is not H x W x D channels-last");
  }
  conv(heads.shared, features, shared_map_);
  conv(heads.heatmap, shared_map_, heatmap_);
  conv(heads.regression, shared_map_, regression_);
  kernels_->channel_max_sigmoid({heatmap_, channel_max_});
  kernels::Gaussian5Args g;
  g.in = channel_max_;
  g.out = confidence_;
  g.kernel = &gaussian_;
  kernels_->gaussian5(g);

  const std::size_t found = kernels_->top_k({heatmap_, profile_.min_score, candidates_});
  const auto candidates = std::span<const kernels::Candidate>(candidates_).first(found);
  const kernels::BoxGeometry geometry{profile_.grid.x_min, profile_.grid.y_min, profile_.grid.cell};
  kernels::decode_boxes(candidates, regression_, geometry, boxes_);
  const std::size_t kept = kernels_->nms({std::span<const kernels::Detection>(boxes_).first(found), profile_.nms_iou, kept_});
  for (std::size_t i = 0; i < kept; ++i) detections_[i] = boxes_[static_cast<std::size_t>(kept_[i])];
  detection_count_ = kept;
  return Status::ok();
}

std::optional<kernels::Detection> PerceptionModel::decode_near(ConstHwc features, float x, float y,
                                                               int cls) noexcept {
  const std::int64_t H = profile_.rows(), W = profile_.cols();
  if (features.shape(0) != H || features.shape(1) != W || features.shape(2) != profile_.feature_channels ||
      features.stride(2) != 1 || cls < 0 || cls >= kClasses) {
    return std::nullopt;
  }
  const kernels::PillarGrid& g = profile_.grid;
  const float fc = (x - g.x_min) / g.cell, fr = (y - g.y_min) / g.cell;
  if (!(fc >= 0.0F && fc < static_cast<float>(W) && fr >= 0.0F && fr < static_cast<float>(H))) return std::nullopt;
  const auto col = static_cast<std::int64_t>(fc), row = static_cast<std::int64_t>(fr);
  // The window is cut at the map's edges, where the full decode's zero padding lies too.
  const std::int64_t r0 = std::max<std::int64_t>(0, row - kNear - 1), r1 = std::min(H, row + kNear + 2);
  const std::int64_t c0 = std::max<std::int64_t>(0, col - kNear - 1), c1 = std::min(W, col + kNear + 2);
  const std::int64_t h = r1 - r0, w = c1 - c0;
  const ConstHwc window(&features(r0, c0, 0), {h, w, features.shape(2)}, {features.stride(0), features.stride(1), 1});
  const auto part = [&](const Hwc& m) { return kernels::channels_last(m.data(), h, w, m.shape(2)); };
  const Hwc shared = part(window_shared_), heat = part(window_heatmap_), reg = part(window_regression_);
  conv(decoder_.shared, window, shared);
  conv(decoder_.heatmap, shared, heat);
  conv(decoder_.regression, shared, reg);
  kernels::Candidate best{-1.0F, 0, cls};
  for (std::int64_t r = std::max(r0, row - kNear); r <= std::min(r1 - 1, row + kNear); ++r) {
    for (std::int64_t c = std::max(c0, col - kNear); c <= std::min(c1 - 1, col + kNear); ++c) {
      const float score = 1.0F / (1.0F + std::exp(-heat(r - r0, c - c0, cls)));
      if (score > best.score) best = {score, static_cast<std::int32_t>((r - r0) * w + (c - c0)), cls};
    }
  }
  if (best.score < profile_.min_score) return std::nullopt;
  const kernels::BoxGeometry geometry{g.x_min + static_cast<float>(c0) * g.cell,
                                      g.y_min + static_cast<float>(r0) * g.cell, g.cell};
  kernels::Detection box;
  kernels::decode_boxes(std::span(&best, 1), reg, geometry, std::span(&box, 1));
  return box;
}

Status PerceptionModel::check_fusion(const FusionInputs& in) const noexcept {
  if (in.agents < 1 || in.agents > kernels::kMaxAgents || in.features.size() < static_cast<std::size_t>(in.agents)) {
    return Status(Errc::kInvalidArgument, "perception: fusion takes 1..kMaxAgents feature maps");
  }
  for (int j = 0; j < in.agents; ++j) {
    const ConstHwc& f = in.features[static_cast<std::size_t>(j)];
    if (f.shape(0) != profile_.rows() || f.shape(1) != profile_.cols() || f.shape(2) != profile_.feature_channels ||
        f.stride(2) != 1) {
      return Status(Errc::kInvalidArgument, "perception: a fusion input is not H x W x D channels-last");
    }
    if (static_cast<std::size_t>(j) < in.confidence.size() && !in.confidence[static_cast<std::size_t>(j)].empty()) {
      const ConstHwc& c = in.confidence[static_cast<std::size_t>(j)];
      if (c.shape(0) != profile_.rows() || c.shape(1) != profile_.cols() || c.shape(2) != 1) {
        return Status(Errc::kInvalidArgument, "perception: a confidence map is not H x W x 1");
      }
    }
  }
  return Status::ok();
}

Status PerceptionModel::fuse_attention(const FusionInputs& in) noexcept {
  if (Status s = check_fusion(in); !s.is_ok()) return s;
  kernels::FuseAttentionArgs a;
  a.plan = &attention_;
  a.agents = in.agents;
  for (int j = 0; j < in.agents; ++j) {
    const auto uj = static_cast<std::size_t>(j);
    a.features[uj] = in.features[uj];
    if (profile_.attention_confidence && uj < in.confidence.size()) a.confidence[uj] = in.confidence[uj];
  }
  a.output = attended_;
  a.row_begin = 0;
  a.row_end = static_cast<int>(attended_.shape(0));
  a.scratch = attention_scratch_;
  kernels::fuse_attention(*kernels_, a);
  conv(ffn1_, attended_, hidden_);
  conv(ffn2_, hidden_, attended_, fused_);  // [W2 | I] over [h, A]: the residual in the same pass
  return Status::ok();
}

Status PerceptionModel::fuse_max(const FusionInputs& in) noexcept {
  if (Status s = check_fusion(in); !s.is_ok()) return s;
  const std::int64_t H = fused_.shape(0), W = fused_.shape(1), D = fused_.shape(2);
  for (std::int64_t y = 0; y < H; ++y) {
    for (std::int64_t x = 0; x < W; ++x) {
      float* out = &fused_(y, x, 0);
      const float* first = &in.features[0](y, x, 0);
      std::copy_n(first, D, out);
      for (int j = 1; j < in.agents; ++j) {
        const float* f = &in.features[static_cast<std::size_t>(j)](y, x, 0);
        for (std::int64_t c = 0; c < D; ++c) out[c] = std::max(out[c], f[c]);
      }
    }
  }
  return Status::ok();
}

}  // namespace s2d::runtime::perception
