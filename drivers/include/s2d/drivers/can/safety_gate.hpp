#pragma once
// The safety gate between the decision cycle and the bus, in the spirit of opendbc's
// safety layer: small static tables, injected time, one place that decides what may reach
// the actuators, and every intervention counted with its reason.
//
// States:
//   Standby        never engaged since start: no throttle, steer 0, brake held.
//   Engaged        controls allowed: the newest command, within absolute and rate limits.
//   ControlledStop controls dropped after having been engaged: throttle cut, steering HELD
//                  at its last value, brake ramped to a plateau. Never the frozen last
//                  command: a dead planner must not keep the throttle open.
// Transitions:
//   Standby/ControlledStop -> Engaged  only after kLimits.engage_streak consecutive commands
//                                       that are valid and carry a fresh plan.
//   Engaged -> ControlledStop          on any fault: plan older than plan_max_age, no
//                                       command for heartbeat_timeout, no plan, a value not
//                                       finite or outside the absolute limits, a sequence
//                                       that does not increase, a plan from the future, time
//                                       going backwards.
// A fault in Standby or ControlledStop resets the engage streak and is counted too.
//
// Time is injected: every call takes `now` on the sender's clock (the same Timeline as the
// decision cycle's plan stamps). No allocation, no exceptions.

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>

#include "s2d/drivers/can/codec.hpp"
#include "s2d/platform/clock.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/control/actuation_command.hpp"

namespace s2d::drivers::can {

// The static limits. Assumptions where no source is given, stated so they can be argued:
struct GateLimits {
  double steer_max = 1.0;     // |steer|, fraction of lock (the DBC range)
  double throttle_max = 0.75; // the paper's / V2Xverse's maximum throttle
  double brake_max = 1.0;
  // Rate limits, per second; per frame = this / frame rate. Steering both ways (a sudden
  // wheel movement is dangerous in either direction); 2.0/s is faster than the SIL
  // vehicle's actuator (0.6 rad/s over a 0.52 rad lock = 1.15/s), so it limits only
  // jumps. Throttle only when rising: cutting throttle is always safe.
  double steer_rate_per_s = 2.0;
  double throttle_rise_per_s = 2.0;
  // Freshness (issue 5: a plan older than 200 ms leads to a controlled stop). The decision
  // cycle publishes every 100 ms; 150 ms = one period plus half a period of jitter.
  platform::Duration plan_max_age = std::chrono::milliseconds(200);
  platform::Duration heartbeat_timeout = std::chrono::milliseconds(150);
  // A plan stamped later than now by more than this is a clock fault, not a fresh plan.
  platform::Duration future_tolerance = std::chrono::milliseconds(10);
  // Controlled stop: brake rises at 1.0/s to 0.4 (3.2 m/s^2 with the SIL vehicle's 8 m/s^2
  // full brake: a firm stop, not an emergency one; the jerk of the ramp is 8 m/s^3). A
  // stronger brake already applied is kept, never released.
  double stop_brake = 0.4;
  double stop_brake_rate_per_s = 1.0;
  double standby_brake = 0.4;  // held while never engaged (the vehicle is assumed at rest)
  std::uint32_t engage_streak = 2;
  // Rate checks on transmitted frames allow one quantisation step (0.0001) of slack.
  double tx_rate_slack = 1.5e-4;
};

inline constexpr GateLimits kLimits{};

// The only (id, length) pairs the gate lets onto the bus.
struct TxRule {
  std::uint32_t id;
  std::uint8_t length;
};
inline constexpr std::array<TxRule, 3> kTxWhitelist{{
    {kLongitudinalCmdId, kFrameLength},
    {kSteeringCmdId, kFrameLength},
    {kRuntimeStatusId, kFrameLength},
}};

enum class GateState : std::uint8_t { kStandby, kEngaged, kControlledStop };

enum class Intervention : std::uint8_t {
  kPlanStale,             // engaged, plan older than plan_max_age: stop
  kHeartbeatLost,         // engaged, no command for heartbeat_timeout: stop
  kNoPlan,                // engaged, the cycle published "no plan": stop
  kNotFinite,             // a command value is NaN or infinite: refused
  kOutOfRange,            // a command value outside the absolute limits: refused
  kSequenceNotIncreasing, // the heartbeat sequence repeated or went back: refused
  kPlanFromFuture,        // plan stamped after now + future_tolerance: refused
  kClockWentBack,         // next() called with an earlier time than before
  kSteerRateLimited,      // a steering change was slowed to the rate limit (this frame)
  kThrottleRateLimited,   // a throttle rise was slowed to the rate limit (this frame)
  kTxNotWhitelisted,      // a frame with an id outside the whitelist was blocked
  kTxBadLength,           // a whitelisted id with the wrong length or 29-bit format was blocked
  kTxUndecodable,         // a whitelisted frame that does not decode (checksum, range) was blocked
  kTxLimitExceeded,       // a command frame beyond the absolute or rate limits was blocked
  kTxNotAllowed,          // an Engaged-mode frame or throttle while controls are not allowed was blocked
  kCount
};

[[nodiscard]] const char* intervention_name(Intervention reason) noexcept;
[[nodiscard]] const char* gate_state_name(GateState state) noexcept;

struct GatedCommand {
  double steer = 0.0;
  double throttle = 0.0;
  double brake = 0.0;
  CommandMode mode = CommandMode::kStandby;
};

class SafetyGate {
 public:
  // `frame_rate_hz`: how often next() is called (the command rate), for the per-frame
  // rate limits. Values outside [1, 1000] are brought to the nearer bound.
  explicit SafetyGate(double frame_rate_hz) noexcept;

  // A new command from the decision cycle, received at `now`.
  void on_command(const runtime::ActuationCommand& command, platform::TimePoint now) noexcept;

  // The values of the frame that leaves at `now`. Call once per frame.
  [[nodiscard]] GatedCommand next(platform::TimePoint now) noexcept;

  // The last check before the bus: the whitelist, and for command frames the decoded values
  // against the absolute limits, the rate limits (against the last frame that passed) and
  // the controls-allowed state. ok, or kPermissionDenied with the reason; blocked frames
  // are counted.
  [[nodiscard]] platform::Status check_tx(const CanFrame& frame) noexcept;

  [[nodiscard]] GateState state() const noexcept { return state_; }
  [[nodiscard]] bool controls_allowed() const noexcept { return state_ == GateState::kEngaged; }
  [[nodiscard]] std::uint64_t count(Intervention reason) const noexcept {
    return counts_[static_cast<std::size_t>(reason)];
  }
  [[nodiscard]] std::uint64_t total_interventions() const noexcept;
  [[nodiscard]] std::uint64_t engagements() const noexcept { return engagements_; }

  // Status-frame bits 4..6 (status_flag::kPlanStale, kHeartbeatLost, kCommandRejected) as of
  // the last next(); kCommandRejected covers refusals since the previous call, which clears it.
  [[nodiscard]] std::uint8_t take_status_flags() noexcept;

 private:
  void intervene(Intervention reason) noexcept;
  void drop(Intervention reason) noexcept;  // count, and stop if engaged
  [[nodiscard]] bool refuse_values(const runtime::ActuationCommand& command) noexcept;

  double steer_step_;
  double throttle_step_;
  double stop_brake_step_;
  GateState state_ = GateState::kStandby;
  std::uint32_t streak_ = 0;
  bool has_sequence_ = false;
  std::uint64_t last_sequence_ = 0;
  bool has_heartbeat_ = false;
  platform::TimePoint heartbeat_at_{};
  bool has_command_ = false;  // a valid command is held
  runtime::ActuationCommand command_{};
  bool has_now_ = false;
  platform::TimePoint last_now_{};
  GatedCommand out_{0.0, 0.0, kLimits.standby_brake, CommandMode::kStandby};
  // Last command frames that passed check_tx, for the rate checks there.
  bool has_tx_steer_ = false;
  double tx_steer_ = 0.0;
  bool has_tx_throttle_ = false;
  double tx_throttle_ = 0.0;
  bool plan_stale_ = true;
  bool heartbeat_lost_ = true;
  bool rejected_since_status_ = false;
  std::uint64_t engagements_ = 0;
  std::array<std::uint64_t, static_cast<std::size_t>(Intervention::kCount)> counts_{};
};

}  // namespace s2d::drivers::can
