#pragma once
// The in-process V2X medium for deterministic SIL: one endpoint (a runtime::V2xLink) per
// agent, all driven from one thread in lockstep on a simulated clock. A BSM is copied to
// every other agent at once; a feature message goes to its requester, held until the
// arrival time the channel model gives it, lost or noised as the model says. Each receiver
// draws its channel from its own generator (seed mixed with its id), so the same seed and
// the same publication order (which a lockstep driver fixes) give the same deliveries.
//
// Everything is sized at construction; the V2xLink calls never allocate.

#include <cstdint>
#include <memory>
#include <vector>

#include "s2d/drivers/v2x/channel_emulator.hpp"
#include "s2d/drivers/v2x/delay_line.hpp"
#include "s2d/platform/clock.hpp"
#include "s2d/runtime/ports/v2x_link.hpp"

namespace s2d::drivers::v2x {

struct LinkCounters {
  std::uint64_t bsm_sent = 0;
  std::uint64_t features_sent = 0;
  std::uint64_t bsm_received = 0;
  std::uint64_t features_received = 0;
  std::uint64_t features_dropped = 0;   // lost, LossMode::kDrop
  std::uint64_t features_noised = 0;    // lost, replaced with noise
  std::uint64_t overflows = 0;          // no slot free toward a receiver
  std::uint64_t unknown_requester = 0;  // feature message for an agent not on the medium
};

class LockstepMedium {
 public:
  struct Config {
    runtime::v2x::ChannelParams channel;
    std::uint64_t seed = 1;
    std::size_t bsm_slots = 64;     // per receiver
    std::size_t feature_slots = 8;  // per receiver
  };

  class Endpoint final : public runtime::V2xLink {
   public:
    [[nodiscard]] platform::Status publish_bsm(const runtime::v2x::Bsm& bsm) noexcept override;
    [[nodiscard]] platform::Status publish_features(const runtime::v2x::FeatureMessage& message) noexcept override;
    [[nodiscard]] platform::Status poll_bsm(runtime::v2x::Bsm& out, platform::TimePoint& arrival) noexcept override;
    [[nodiscard]] platform::Status poll_features(runtime::v2x::FeatureMessage& out,
                                                 platform::TimePoint& arrival) noexcept override;

    [[nodiscard]] std::uint32_t id() const noexcept { return id_; }
    [[nodiscard]] const LinkCounters& counters() const noexcept { return counters_; }

   private:
    friend class LockstepMedium;
    Endpoint(LockstepMedium& medium, std::uint32_t id, const Config& config);

    LockstepMedium& medium_;
    std::uint32_t id_;
    ChannelEmulator channel_;  // this receiver's channel
    DelayLine<runtime::v2x::Bsm> bsm_in_;
    DelayLine<runtime::v2x::FeatureMessage> features_in_;
    bool has_pose_ = false;
    runtime::v2x::Pose2D pose_;  // from this agent's last BSM: distances for the model
    LinkCounters counters_;
  };

  LockstepMedium(const platform::Clock& clock, const std::vector<std::uint32_t>& agent_ids, const Config& config);

  // The endpoint of `agent_id`, or null if it is not on the medium.
  [[nodiscard]] Endpoint* endpoint(std::uint32_t agent_id) noexcept;

 private:
  [[nodiscard]] double distance_m(const Endpoint& a, const Endpoint& b) const noexcept;

  const platform::Clock& clock_;
  std::vector<std::unique_ptr<Endpoint>> endpoints_;
};

}  // namespace s2d::drivers::v2x
