#pragma once
// Decides the fate of each message on an emulated link with the paper's channel model
// (s2d/runtime/v2x/channel_model.hpp): its latency terms, so its arrival time, and whether
// it is lost (dropped, or its features replaced by Gaussian noise as in Section V-A). BSMs
// are delivered without delay or loss: the paper takes their latency as negligible against
// the features' (footnote to Section III-A). Used by the lockstep link and by the DDS
// link's receive side alike.

#include <cstdint>

#include "s2d/platform/clock.hpp"
#include "s2d/runtime/v2x/channel_model.hpp"
#include "s2d/runtime/v2x/messages.hpp"

namespace s2d::drivers::v2x {

struct MessageFate {
  bool deliver = true;
  bool replace_with_noise = false;
  platform::Duration delay{};
  runtime::v2x::LatencyTerms terms;
};

class ChannelEmulator {
 public:
  ChannelEmulator(const runtime::v2x::ChannelParams& params, std::uint64_t seed) noexcept
      : params_(params), rng_(seed) {}

  [[nodiscard]] MessageFate feature_fate(std::size_t bytes, double distance_m) noexcept;
  // Overwrites the features with N(0, noise_feature_sigma^2) in the message's own
  // quantisation, keeping its indices: what the receiver gets instead of a lost message.
  void apply_noise(runtime::v2x::FeatureMessage& message) noexcept;

  [[nodiscard]] const runtime::v2x::ChannelParams& params() const noexcept { return params_; }

 private:
  runtime::v2x::ChannelParams params_;
  runtime::v2x::ChannelRng rng_;
};

}  // namespace s2d::drivers::v2x
