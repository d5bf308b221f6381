#pragma once
// Port: the vehicle's actuation bus (CAN). Implemented by the drivers (SocketCAN on a PC or
// ECU, an in-process emulated bus for SIL); the runtime never knows which. Both directions
// are non-blocking and every failure is a Status value, so the command path can never stall
// on the bus: a frame that cannot be queued is refused and counted by the implementation,
// and the caller decides what that means (the command sender reports it in the status frame).

#include <array>
#include <cstddef>
#include <cstdint>

#include "s2d/platform/clock.hpp"
#include "s2d/platform/status.hpp"

namespace s2d::runtime {

// One classic CAN 2.0 data frame. The project's own frames use 11-bit ids; `extended` is
// kept so that a 29-bit frame seen on a shared bus is represented truthfully rather than
// being mistaken for an 11-bit one with the same low bits.
struct CanFrame {
  static constexpr std::size_t kMaxData = 8;
  static constexpr std::uint32_t kMaxStandardId = 0x7FF;
  static constexpr std::uint32_t kMaxExtendedId = 0x1FFFFFFF;

  std::uint32_t id = 0;
  std::uint8_t len = 0;  // 0..8
  bool extended = false;
  std::array<std::uint8_t, kMaxData> data{};  // bytes at and beyond `len` are zero

  friend constexpr bool operator==(const CanFrame&, const CanFrame&) noexcept = default;
};

// A received frame and when it arrived (the bus's clock: the driver's receive time stamp,
// on the same Timeline as every other clock of the process).
struct TimedCanFrame {
  CanFrame frame;
  platform::TimePoint stamp{};
};

// True when the id fits its format and len <= 8: the minimum a frame must satisfy before
// any driver puts it on a wire.
[[nodiscard]] constexpr bool well_formed(const CanFrame& frame) noexcept {
  return frame.len <= CanFrame::kMaxData &&
         frame.id <= (frame.extended ? CanFrame::kMaxExtendedId : CanFrame::kMaxStandardId);
}

class ActuatorBus {
 public:
  ActuatorBus() = default;
  ActuatorBus(const ActuatorBus&) = delete;
  ActuatorBus& operator=(const ActuatorBus&) = delete;
  virtual ~ActuatorBus() = default;

  // Queues one frame for transmission and returns at once. ok: queued. kCapacityExceeded:
  // the transmit queue is full, the frame was not queued (and is counted). kUnavailable: the
  // bus cannot send now (interface down, bus-off). kInvalidArgument: not well_formed.
  // Must not block, allocate or throw.
  [[nodiscard]] virtual platform::Status send(const CanFrame& frame) noexcept = 0;

  // Takes the oldest received frame not yet taken: ok and `out` filled, or kUnavailable when
  // none is waiting. Must not block, allocate or throw.
  [[nodiscard]] virtual platform::Status receive(TimedCanFrame& out) noexcept = 0;
};

}  // namespace s2d::runtime
