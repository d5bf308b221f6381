#include "s2d/drivers/v2x/channel_emulator.hpp"

#include <algorithm>
#include <cmath>

namespace s2d::drivers::v2x {

using namespace s2d::runtime::v2x;

MessageFate ChannelEmulator::feature_fate(std::size_t bytes, double distance_m) noexcept {
  MessageFate fate;
  MessageContext message;
  message.bytes = bytes;
  message.distance_m = distance_m;
  fate.terms = sample_latency(params_, message, rng_);
  fate.delay = emulated_delay(fate.terms, params_);
  if (rng_.bernoulli(params_.loss_probability)) {
    fate.deliver = params_.loss_mode != LossMode::kDrop;
    fate.replace_with_noise = params_.loss_mode == LossMode::kGaussianNoise;
  }
  return fate;
}

void ChannelEmulator::apply_noise(FeatureMessage& message) noexcept {
  const std::size_t channels = std::min<std::size_t>(message.channels, kMaxFeatureChannels);
  const std::size_t cells = std::min<std::size_t>(message.cell_count, kMaxFeatureCells);
  for (std::size_t cell = 0; cell < cells; ++cell) {
    for (std::size_t c = 0; c < channels; ++c) {
      const double scale = message.scales[c] > 0.0F ? static_cast<double>(message.scales[c]) : 1.0;
      const double q = std::round(static_cast<double>(params_.noise_feature_sigma) * rng_.normal() / scale);
      message.values[cell * channels + c] = static_cast<std::int8_t>(std::clamp(q, -127.0, 127.0));
    }
  }
}

}  // namespace s2d::drivers::v2x
