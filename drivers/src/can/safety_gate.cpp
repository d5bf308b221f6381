#include "s2d/drivers/can/safety_gate.hpp"

#include <algorithm>
#include <cmath>
#include <variant>

namespace s2d::drivers::can {

namespace {

using platform::Errc;
using platform::Status;
using platform::TimePoint;

constexpr double kMinRateHz = 1.0;
constexpr double kMaxRateHz = 1000.0;

// Moves `from` toward `to` by at most `step`; tells whether the step was binding.
double toward(double from, double to, double step, bool& limited) noexcept {
  limited = std::abs(to - from) > step;
  return limited ? from + std::copysign(step, to - from) : to;
}

Status blocked(const char* why) noexcept { return Status(Errc::kPermissionDenied, why); }

}  // namespace

const char* intervention_name(Intervention reason) noexcept {
  switch (reason) {
    case Intervention::kPlanStale: return "plan_stale";
    case Intervention::kHeartbeatLost: return "heartbeat_lost";
    case Intervention::kNoPlan: return "no_plan";
    case Intervention::kNotFinite: return "not_finite";
    case Intervention::kOutOfRange: return "out_of_range";
    case Intervention::kSequenceNotIncreasing: return "sequence_not_increasing";
    case Intervention::kPlanFromFuture: return "plan_from_future";
    case Intervention::kClockWentBack: return "clock_went_back";
    case Intervention::kSteerRateLimited: return "steer_rate_limited";
    case Intervention::kThrottleRateLimited: return "throttle_rate_limited";
    case Intervention::kTxNotWhitelisted: return "tx_not_whitelisted";
    case Intervention::kTxBadLength: return "tx_bad_length";
    case Intervention::kTxUndecodable: return "tx_undecodable";
    case Intervention::kTxLimitExceeded: return "tx_limit_exceeded";
    case Intervention::kTxNotAllowed: return "tx_not_allowed";
    case Intervention::kCount: break;
  }
  return "invalid";
}

const char* gate_state_name(GateState state) noexcept {
  switch (state) {
    case GateState::kStandby: return "standby";
    case GateState::kEngaged: return "engaged";
    case GateState::kControlledStop: return "controlled-stop";
  }
  return "invalid";
}

SafetyGate::SafetyGate(double frame_rate_hz) noexcept {
  const double rate = std::isfinite(frame_rate_hz) ? std::clamp(frame_rate_hz, kMinRateHz, kMaxRateHz) : kMinRateHz;
  steer_step_ = kLimits.steer_rate_per_s / rate;
  throttle_step_ = kLimits.throttle_rise_per_s / rate;
  stop_brake_step_ = kLimits.stop_brake_rate_per_s / rate;
}

std::uint64_t SafetyGate::total_interventions() const noexcept {
  std::uint64_t total = 0;
  for (const std::uint64_t c : counts_) total += c;
  return total;
}

std::uint8_t SafetyGate::take_status_flags() noexcept {
  std::uint8_t flags = 0;
  if (plan_stale_) flags |= status_flag::kPlanStale;
  if (heartbeat_lost_) flags |= status_flag::kHeartbeatLost;
  if (rejected_since_status_) flags |= status_flag::kCommandRejected;
  rejected_since_status_ = false;
  return flags;
}

void SafetyGate::intervene(Intervention reason) noexcept { ++counts_[static_cast<std::size_t>(reason)]; }

void SafetyGate::drop(Intervention reason) noexcept {
  intervene(reason);
  streak_ = 0;
  has_command_ = false;
  // The stop starts from what was last sent: out_ keeps the steering to hold and the
  // brake the ramp rises from.
  if (state_ == GateState::kEngaged) state_ = GateState::kControlledStop;
}

bool SafetyGate::refuse_values(const runtime::ActuationCommand& c) noexcept {
  if (!std::isfinite(c.steer) || !std::isfinite(c.throttle) || !std::isfinite(c.brake)) {
    drop(Intervention::kNotFinite);
    return true;
  }
  if (std::abs(c.steer) > kLimits.steer_max || c.throttle < 0.0 || c.throttle > kLimits.throttle_max ||
      c.brake < 0.0 || c.brake > kLimits.brake_max) {
    drop(Intervention::kOutOfRange);
    return true;
  }
  return false;
}

void SafetyGate::on_command(const runtime::ActuationCommand& c, TimePoint now) noexcept {
  if (has_sequence_ && c.sequence <= last_sequence_) {
    // Not a heartbeat: a stuck or replayed writer must not keep the vehicle going.
    rejected_since_status_ = true;
    drop(Intervention::kSequenceNotIncreasing);
    return;
  }
  has_sequence_ = true;
  last_sequence_ = c.sequence;
  has_heartbeat_ = true;
  heartbeat_at_ = now;
  if (!c.plan_valid) {
    if (state_ == GateState::kEngaged) {
      drop(Intervention::kNoPlan);
    } else {
      streak_ = 0;
      has_command_ = false;
    }
    return;
  }
  if (c.plan_stamp > now + kLimits.future_tolerance) {
    rejected_since_status_ = true;
    drop(Intervention::kPlanFromFuture);
    return;
  }
  if (refuse_values(c)) {
    rejected_since_status_ = true;
    return;
  }
  command_ = c;
  has_command_ = true;
  if (now - c.plan_stamp > kLimits.plan_max_age) {
    streak_ = 0;  // valid but already stale: next() stops an engaged gate
    return;
  }
  ++streak_;
  if (state_ != GateState::kEngaged && streak_ >= kLimits.engage_streak) {
    state_ = GateState::kEngaged;
    ++engagements_;
  }
}

GatedCommand SafetyGate::next(TimePoint now) noexcept {
  if (has_now_ && now < last_now_) {
    drop(Intervention::kClockWentBack);
  } else {
    last_now_ = now;
  }
  has_now_ = true;

  heartbeat_lost_ = !has_heartbeat_ || now - heartbeat_at_ > kLimits.heartbeat_timeout;
  plan_stale_ = !has_command_ || now - command_.plan_stamp > kLimits.plan_max_age;
  if (state_ == GateState::kEngaged && heartbeat_lost_) drop(Intervention::kHeartbeatLost);
  if (state_ == GateState::kEngaged && plan_stale_) drop(Intervention::kPlanStale);

  switch (state_) {
    case GateState::kEngaged: {
      bool limited = false;
      out_.steer = toward(out_.steer, command_.steer, steer_step_, limited);
      if (limited) intervene(Intervention::kSteerRateLimited);
      if (command_.throttle > out_.throttle + throttle_step_) {
        out_.throttle += throttle_step_;
        intervene(Intervention::kThrottleRateLimited);
      } else {
        out_.throttle = command_.throttle;
      }
      out_.brake = command_.brake;
      out_.mode = CommandMode::kEngaged;
      break;
    }
    case GateState::kControlledStop:
      out_.throttle = 0.0;
      // Steering held; brake up the ramp to the plateau, never below what is applied.
      if (out_.brake < kLimits.stop_brake) out_.brake = std::min(kLimits.stop_brake, out_.brake + stop_brake_step_);
      out_.mode = CommandMode::kControlledStop;
      break;
    case GateState::kStandby:
      out_ = GatedCommand{0.0, 0.0, kLimits.standby_brake, CommandMode::kStandby};
      break;
  }
  return out_;
}

Status SafetyGate::check_tx(const CanFrame& frame) noexcept {
  const TxRule* rule = nullptr;
  for (const TxRule& r : kTxWhitelist) {
    if (r.id == frame.id) rule = &r;
  }
  if (rule == nullptr) {
    intervene(Intervention::kTxNotWhitelisted);
    return blocked("id not in the TX whitelist");
  }
  if (frame.len != rule->length || frame.extended) {
    intervene(Intervention::kTxBadLength);
    return blocked("wrong length or format for a whitelisted id");
  }
  const auto decoded = decode(frame);
  if (!decoded) {
    intervene(Intervention::kTxUndecodable);
    return blocked("frame does not decode");
  }
  const bool allowed = controls_allowed();
  if (const auto* lon = std::get_if<LongitudinalCommandMsg>(&*decoded)) {
    const bool rising_too_fast = has_tx_throttle_ && lon->throttle > tx_throttle_ + throttle_step_ + kLimits.tx_rate_slack;
    if (lon->throttle > kLimits.throttle_max || rising_too_fast) {
      intervene(Intervention::kTxLimitExceeded);
      return blocked("throttle beyond the absolute or rate limit");
    }
    if (!allowed && (lon->mode == CommandMode::kEngaged || lon->throttle > 0.0)) {
      intervene(Intervention::kTxNotAllowed);
      return blocked("engaged or throttle while controls are not allowed");
    }
    has_tx_throttle_ = true;
    tx_throttle_ = lon->throttle;
  } else if (const auto* st = std::get_if<SteeringCommandMsg>(&*decoded)) {
    if (has_tx_steer_ && std::abs(st->steer - tx_steer_) > steer_step_ + kLimits.tx_rate_slack) {
      intervene(Intervention::kTxLimitExceeded);
      return blocked("steering beyond the rate limit");
    }
    if (!allowed && st->mode == CommandMode::kEngaged) {
      intervene(Intervention::kTxNotAllowed);
      return blocked("engaged while controls are not allowed");
    }
    has_tx_steer_ = true;
    tx_steer_ = st->steer;
  }
  return Status::ok();
}

}  // namespace s2d::drivers::can
