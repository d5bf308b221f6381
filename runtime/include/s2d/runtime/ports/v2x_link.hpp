#pragma once
// Port: the V2X link. Implemented by the drivers: Cyclone DDS between processes and an
// in-process lockstep link for SIL; the runtime cannot tell which. Both apply the same
// channel model (s2d/runtime/v2x/channel_model.hpp) to decide when a message arrives.
//
// Every call is non-blocking and allocation-free; failures are Status values. Messages come
// out of poll_*() unvalidated: the caller runs them through v2x::Validator before use.

#include "s2d/platform/clock.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/v2x/messages.hpp"

namespace s2d::runtime {

class V2xLink {
 public:
  V2xLink() = default;
  V2xLink(const V2xLink&) = delete;
  V2xLink& operator=(const V2xLink&) = delete;
  virtual ~V2xLink() = default;

  // Broadcasts this agent's BSM (first 50 ms slot of the cycle). ok, or kUnavailable /
  // kCapacityExceeded when it could not be queued (counted by the implementation).
  [[nodiscard]] virtual platform::Status publish_bsm(const v2x::Bsm& bsm) noexcept = 0;
  // Sends features to message.requester (second slot).
  [[nodiscard]] virtual platform::Status publish_features(const v2x::FeatureMessage& message) noexcept = 0;

  // Takes the oldest BSM whose (emulated) arrival time has come: ok with `out` and `arrival`
  // filled, or kUnavailable when none is due.
  [[nodiscard]] virtual platform::Status poll_bsm(v2x::Bsm& out, platform::TimePoint& arrival) noexcept = 0;
  // The same for feature messages addressed to this agent.
  [[nodiscard]] virtual platform::Status poll_features(v2x::FeatureMessage& out,
                                                       platform::TimePoint& arrival) noexcept = 0;
};

}  // namespace s2d::runtime
