#include "s2d/drivers/can/command_sender.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace s2d::drivers::can {

namespace {

constexpr double kMinRateHz = 10.0;
constexpr double kMaxRateHz = 100.0;

double bounded_rate(double rate_hz) noexcept {
  return std::isfinite(rate_hz) ? std::clamp(rate_hz, kMinRateHz, kMaxRateHz) : 50.0;
}

RuntimeMode runtime_mode(GateState state, std::uint8_t health_flags) noexcept {
  switch (state) {
    case GateState::kEngaged:
      return (health_flags & runtime::health::kV2xDegraded) != 0 ? RuntimeMode::kEngagedDegraded : RuntimeMode::kEngaged;
    case GateState::kControlledStop: return RuntimeMode::kControlledStop;
    case GateState::kStandby: break;
  }
  return RuntimeMode::kStandby;
}

}  // namespace

CommandSender::CommandSender(platform::Mailbox<runtime::ActuationCommand>& commands, runtime::ActuatorBus& bus,
                             const SenderConfig& config) noexcept
    : commands_(commands),
      bus_(bus),
      config_(config),
      period_(std::chrono::nanoseconds(std::llround(1e9 / bounded_rate(config.rate_hz)))),
      gate_(bounded_rate(config.rate_hz)) {
  config_.rate_hz = bounded_rate(config.rate_hz);
  config_.status_divisor = std::max<std::uint32_t>(1, config.status_divisor);
}

bool CommandSender::poll(platform::TimePoint now) noexcept {
  if (!started_) {
    started_ = true;
    next_due_ = now;
  }
  if (now < next_due_) return false;
  const auto late_slots = static_cast<std::uint64_t>((now - next_due_) / period_);
  stats_.missed_ticks += late_slots;
  next_due_ += period_ * static_cast<std::int64_t>(late_slots + 1);
  tick(now);
  return true;
}

void CommandSender::send(const platform::Expected<CanFrame>& frame) noexcept {
  if (!frame) {
    ++stats_.encode_failures;
    return;
  }
  if (!gate_.check_tx(*frame).is_ok()) {
    ++stats_.blocked_frames;
    return;
  }
  if (!bus_.send(*frame).is_ok()) {
    ++stats_.send_failures;
    tx_error_since_status_ = true;
    return;
  }
  ++stats_.frames_sent;
}

void CommandSender::tick(platform::TimePoint now) noexcept {
  if (commands_.refresh()) {
    ++stats_.commands_received;
    gate_.on_command(commands_.value(), now);
  }
  const GatedCommand out = gate_.next(now);
  send(encode(LongitudinalCommandMsg{command_counter_, out.mode, out.throttle, out.brake}));
  send(encode(SteeringCommandMsg{command_counter_, out.mode, out.steer}));
  command_counter_ = next_counter(command_counter_);

  if (stats_.ticks % config_.status_divisor == 0) {
    const runtime::ActuationCommand* latest = commands_.has_value() ? &commands_.value() : nullptr;
    RuntimeStatusMsg status;
    status.counter = status_counter_;
    const std::uint8_t health = latest != nullptr ? latest->health_flags : runtime::health::kPlanInvalid;
    status.mode = runtime_mode(gate_.state(), health);
    status.flags = static_cast<std::uint8_t>((health & runtime::health::kCycleMask) | gate_.take_status_flags() |
                                             (tx_error_since_status_ ? status_flag::kBusTxError : 0U));
    tx_error_since_status_ = false;
    status.cycle_counter = static_cast<std::uint16_t>(latest != nullptr ? latest->cycle & 0xFFFFU : 0U);
    status.deadline_misses = static_cast<std::uint16_t>(
        latest != nullptr ? std::min<std::uint64_t>(latest->deadline_misses, std::numeric_limits<std::uint16_t>::max()) : 0U);
    send(encode(status));
    status_counter_ = next_counter(status_counter_);
  }
  ++stats_.ticks;
}

}  // namespace s2d::drivers::can
