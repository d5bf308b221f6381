#pragma once
// The command sender: puts the actuation frames on the bus at a fixed rate (default 50 Hz,
// control.command_rate_hz), holding the newest command of the 10 Hz decision cycle, which
// arrives through a platform::Mailbox (latest value wins). Every tick runs the safety gate,
// so what leaves is the gate's decision, never the raw command:
//
//   tick k: mailbox fresh? -> gate.on_command; gate.next -> encode longitudinal (0x120) and
//           steering (0x121) with counter k mod 15 -> gate.check_tx -> bus.send;
//           every status_divisor-th tick the runtime status (0x320) with its own counter.
//
// Ticks are on a fixed grid (first poll + k * period). poll() may be called as often as the
// thread likes; it emits at most one tick per call and, when it is called late by more than
// a period, skips the missed slots and counts them instead of bursting stale frames.
//
// One thread (the sender's) calls poll(); the mailbox's other end is the decision cycle.

#include <cstdint>

#include "s2d/drivers/can/codec.hpp"
#include "s2d/drivers/can/safety_gate.hpp"
#include "s2d/platform/clock.hpp"
#include "s2d/platform/mailbox.hpp"
#include "s2d/runtime/control/actuation_command.hpp"
#include "s2d/runtime/ports/actuator_bus.hpp"

namespace s2d::drivers::can {

struct SenderConfig {
  double rate_hz = 50.0;            // command frames per second, [10, 100]
  std::uint32_t status_divisor = 5; // a status frame every this many ticks (10 Hz at 50 Hz)
};

struct SenderStats {
  std::uint64_t ticks = 0;
  std::uint64_t frames_sent = 0;
  std::uint64_t send_failures = 0;  // the bus refused (full queue, bus down)
  std::uint64_t blocked_frames = 0; // the gate's check_tx refused
  std::uint64_t encode_failures = 0;
  std::uint64_t missed_ticks = 0;   // grid slots skipped because poll() came too late
  std::uint64_t commands_received = 0;
};

class CommandSender {
 public:
  CommandSender(platform::Mailbox<runtime::ActuationCommand>& commands, runtime::ActuatorBus& bus,
                const SenderConfig& config) noexcept;

  // Emits the tick that is due at `now`, if one is. Returns true when a tick was emitted.
  bool poll(platform::TimePoint now) noexcept;

  [[nodiscard]] platform::Duration period() const noexcept { return period_; }
  // When the next tick is due (meaningful after the first poll). A thread that sleeps should
  // sleep until exactly this: a grid of its own, offset from the sender's by the first
  // wake-up's latency, would wake just before some ticks are due and lose them unnoticed.
  [[nodiscard]] platform::TimePoint next_due() const noexcept { return next_due_; }
  [[nodiscard]] const SenderStats& stats() const noexcept { return stats_; }
  [[nodiscard]] const SafetyGate& gate() const noexcept { return gate_; }

 private:
  void tick(platform::TimePoint now) noexcept;
  void send(const platform::Expected<CanFrame>& frame) noexcept;

  platform::Mailbox<runtime::ActuationCommand>& commands_;
  runtime::ActuatorBus& bus_;
  SenderConfig config_;
  platform::Duration period_;
  SafetyGate gate_;
  bool started_ = false;
  platform::TimePoint next_due_{};
  std::uint8_t command_counter_ = 0;
  std::uint8_t status_counter_ = 0;
  bool tx_error_since_status_ = false;
  SenderStats stats_;
};

}  // namespace s2d::drivers::can
