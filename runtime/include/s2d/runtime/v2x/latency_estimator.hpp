#pragma once
// The supporter's estimate of the latency tau_ji of sending features to requester i, and
// n = floor(estimate / 100 ms) (Algorithm 1, lines 2-4), from the requester's BSMs.
//
// Clocks: every agent stamps its BSM with its cycle start on a shared timeline, assumed
// synchronised (GNSS-disciplined or PTP) to within max_clock_skew. Then the asynchrony term
// is known rather than guessed: it is the phase of the requester's cycle against ours,
// (requester's BSM time - our cycle start) wrapped into [-T/2, T/2). The other terms come
// from the channel model at their expected values (transmission from the message size,
// the distance between the two poses and the shared bandwidth), with our own measured
// extraction time when the runtime supplies it.
//
// When a BSM's time stamp cannot be right (received before it was made by more than the
// skew, or older than the BSM lifespan on arrival) the clocks are taken as unsynchronised:
// the asynchrony term falls back to the table's mean, the estimate says so, and the event
// is counted. The receiver's freshness check applies the same skew bound, so features
// from an agent with a wrong clock are rejected there, not fused at the wrong time.

#include <array>
#include <cstdint>

#include "s2d/platform/clock.hpp"
#include "s2d/runtime/v2x/channel_model.hpp"
#include "s2d/runtime/v2x/messages.hpp"

namespace s2d::runtime::v2x {

struct LatencyEstimate {
  double estimate_ms = 0.0;
  std::uint8_t steps = 0;
  bool clock_synchronised = true;
  bool known_requester = false;
  LatencyTerms terms;
};

class LatencyEstimator {
 public:
  static constexpr std::size_t kMaxPeers = 32;
  static constexpr std::uint8_t kMaxSteps = 6;  // 600 ms, the C-V2X bound of the table

  struct Params {
    ChannelParams channel;
    platform::Duration max_clock_skew = std::chrono::milliseconds(10);
    platform::Duration bsm_lifespan = std::chrono::milliseconds(200);
  };

  explicit LatencyEstimator(const Params& params) noexcept : params_(params) {}

  // Records a BSM (validated) from a peer and when it arrived on our clock.
  void observe(const Bsm& bsm, platform::TimePoint arrival) noexcept;

  // The estimate for a feature message of `bytes` to `requester`, sent in our cycle that
  // started at `cycle_start` from `own_pose`. measured_extraction_ms is used under
  // StageTimes::kMeasured.
  [[nodiscard]] LatencyEstimate estimate(std::uint32_t requester, const Pose2D& own_pose,
                                         platform::TimePoint cycle_start, std::size_t bytes,
                                         double measured_extraction_ms = 0.0) const noexcept;

  [[nodiscard]] std::uint64_t unsynchronised_bsms() const noexcept { return unsynchronised_; }

 private:
  struct Peer {
    bool used = false;
    bool synchronised = true;
    std::uint32_t id = 0;
    std::int64_t generation_ns = 0;
    Pose2D pose;
  };
  const Peer* find(std::uint32_t id) const noexcept;
  Peer* slot_for(std::uint32_t id) noexcept;

  Params params_;
  std::array<Peer, kMaxPeers> peers_{};
  std::uint64_t unsynchronised_ = 0;
};

}  // namespace s2d::runtime::v2x
