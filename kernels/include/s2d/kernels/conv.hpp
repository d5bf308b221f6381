#pragma once
// The convolution family on channels-last (H x W x C) feature maps.
//
// One kernel serves every convolution of the models: a *tap list* convolution. A tap names a
// source map and an input offset (dy, dx) relative to the output position times the stride;
// its weights are one (source channels x output channels) matrix. So
//  - a k x k convolution with padding p is k*k taps over one source, offsets -p .. k-1-p;
//  - a convolution over channel-concatenated inputs is the same taps repeated per source, so
//    the concatenation is never materialised;
//  - MotionNet's temporal (T x 1 x 1) convolution is T taps at offset (0, 0), one per frame;
//  - a transposed convolution with stride 2 is four such convolutions, one per output parity
//    (sub-pixel decomposition), each writing every second row and column of the output.
// Taps that fall outside a source read zeros: that is the zero padding.
//
// Weights are packed once at init (pack_*): output channels in blocks of 16, per block and
// tap the source channels x 16 weights, folded batch-norm scale multiplied in and the shift
// folded into the bias, so the kernel streams one contiguous block per output-channel group.
// The activation (none, ReLU, PReLU, sigmoid) is applied before the store.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "s2d/kernels/tensor.hpp"
#include "s2d/platform/arena.hpp"
#include "s2d/platform/status.hpp"

namespace s2d::kernels {

enum class Activation : std::uint8_t { kNone, kRelu, kPrelu, kSigmoid };

inline constexpr int kConvBlock = 16;       // output channels per packed block
inline constexpr int kMaxConvTaps = 64;
inline constexpr int kMaxConvSources = 8;
inline constexpr int kMaxConvChannels = 4096;  // per source (the zero row the kernels read)

struct ConvTap {
  std::uint8_t source = 0;
  std::int8_t dy = 0;
  std::int8_t dx = 0;
};

struct PackedConv {
  std::span<const float> weights;  // [blocks][taps][channels of the tap's source][16]
  std::span<const float> bias;     // [blocks * 16], zero beyond out_channels
  std::span<const float> slopes;   // [blocks * 16] PReLU slopes, empty otherwise
  std::array<ConvTap, kMaxConvTaps> taps{};
  std::array<std::int64_t, kMaxConvTaps> tap_offset{};  // floats from a block's start to the tap
  std::array<int, kMaxConvSources> source_channels{};
  int tap_count = 0;
  int source_count = 0;
  int out_channels = 0;
  int stride = 1;
  Activation activation = Activation::kNone;

  [[nodiscard]] int blocks() const noexcept { return (out_channels + kConvBlock - 1) / kConvBlock; }
  [[nodiscard]] std::int64_t block_floats() const noexcept;  // weights per block
};

// One call: output rows [row_begin, row_end) of `output`, which has the plan's out_channels.
// Splitting the rows of one output across threads gives each thread its own call.
struct ConvArgs {
  const PackedConv* plan = nullptr;
  std::array<ConstHwc, kMaxConvSources> sources{};
  Hwc output;
  int row_begin = 0;
  int row_end = 0;
};

using ConvFn = void (*)(const ConvArgs& args) noexcept;

struct BatchNorm {
  std::span<const float> gamma, beta, mean, var;
  float eps = 1e-5F;
};

// PyTorch nn.Conv2d(sum(source_channels), out_channels, (kernel_h, kernel_w), stride, padding)
// over sources concatenated along channels, in that order.
struct Conv2dSpec {
  std::vector<int> source_channels;
  int out_channels = 0;
  int kernel_h = 3;
  int kernel_w = 3;
  int stride = 1;
  int pad_h = 1;
  int pad_w = 1;
  Activation activation = Activation::kNone;
};

// Layers as PyTorch stores them. `bias`, `bn` and `slopes` may be empty / null. With `bn`,
// the layer is conv -> batch-norm (eval) -> activation, folded into one.
struct ConvWeights {
  std::span<const float> weight;  // Conv2d: [out][in][kh][kw]; ConvTranspose2d: [in][out][kh][kw]
  std::span<const float> bias;    // [out]
  const BatchNorm* bn = nullptr;
  std::span<const float> slopes;  // PReLU: [out] or [1]
};

[[nodiscard]] platform::Expected<PackedConv, platform::InitError> pack_conv2d(const Conv2dSpec& spec,
                                                                              const ConvWeights& weights,
                                                                              platform::Arena& arena);

// MotionNet STPN's nn.Conv3d(in, out, kernel=(T, 1, 1)) over T frames of `in` channels each,
// weight [out][in][T][1][1]: source t is frame t (oldest first).
[[nodiscard]] platform::Expected<PackedConv, platform::InitError> pack_temporal_conv(
    int frames, int in_channels, int out_channels, Activation activation, const ConvWeights& weights,
    platform::Arena& arena);

// PyTorch nn.ConvTranspose2d(in, out, k, stride=2, padding) (DMVFN: k=4, padding=1; and k=2,
// padding=0): output H_out = 2 (H - 1) - 2 padding + k. Four plans, one per output parity.
struct PackedConvTranspose {
  std::array<PackedConv, 4> phases;  // parity (py, px) at index 2 py + px
  int kernel = 4;
  int padding = 1;
  [[nodiscard]] int out_size(int in_size) const noexcept { return 2 * (in_size - 1) - 2 * padding + kernel; }
};

[[nodiscard]] platform::Expected<PackedConvTranspose, platform::InitError> pack_conv_transpose2d(
    int in_channels, int out_channels, int kernel, int padding, Activation activation, const ConvWeights& weights,
    platform::Arena& arena);

// Output size along one axis of PyTorch's Conv2d: floor((in + 2 pad - k) / stride) + 1.
[[nodiscard]] constexpr int conv_out_size(int in_size, int kernel, int stride, int pad) noexcept {
  return (in_size + 2 * pad - kernel) / stride + 1;
}

// The view of phase (py, px) of a transposed convolution's output: every second row and
// column starting at (py, px).
[[nodiscard]] Hwc conv_transpose_phase_view(Hwc output, int py, int px) noexcept;

}  // namespace s2d::kernels
