#pragma once
// Encoding and decoding of the select2drive CAN messages, bit for bit as the DBC
// (drivers/can/select2drive.dbc) describes them, through the static table of dbc_table.hpp.
//
// Encoding refuses, with a Status, any value that is not finite or lies outside its DBC
// range, and a counter outside 0..14: it never clamps. Values are quantised to the
// signal's resolution by rounding to the nearest step (the only change a value undergoes).
// Decoding validates everything a receiver must not trust: standard id known, length,
// reserved bits zero, checksum, counter value, every signal within its range; counter
// PROGRESSION is stateful and checked by CounterMonitor.
//
// No allocation, no exceptions: safe on the cycle path and in the sender's thread.

#include <cstdint>
#include <span>
#include <variant>

#include "s2d/drivers/can/crc8_e2e.hpp"
#include "s2d/drivers/can/dbc_table.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/ports/actuator_bus.hpp"

namespace s2d::drivers::can {

using runtime::CanFrame;

// Who decides the values of a command frame.
enum class CommandMode : std::uint8_t {
  kStandby = 0,         // controls not allowed: no throttle, brake held
  kEngaged = 1,         // the planner through the PID, within the safety gate's limits
  kControlledStop = 2,  // the safety gate's braking profile, steering held
};

enum class RuntimeMode : std::uint8_t {
  kStandby = 0,
  kEngaged = 1,
  kEngagedDegraded = 2,  // engaged on ego-only perception
  kControlledStop = 3,
};

[[nodiscard]] const char* command_mode_name(CommandMode mode) noexcept;
[[nodiscard]] const char* runtime_mode_name(RuntimeMode mode) noexcept;

// Bits of RuntimeStatusMsg::flags, in signal order (Status_LidarInvalid is bit 0). Bits 0..3
// mean the same as runtime::health::k*.
namespace status_flag {
inline constexpr std::uint8_t kLidarInvalid = 1U << 0;
inline constexpr std::uint8_t kV2xDegraded = 1U << 1;
inline constexpr std::uint8_t kDeadlineMissed = 1U << 2;
inline constexpr std::uint8_t kPlanInvalid = 1U << 3;
inline constexpr std::uint8_t kPlanStale = 1U << 4;
inline constexpr std::uint8_t kHeartbeatLost = 1U << 5;
inline constexpr std::uint8_t kCommandRejected = 1U << 6;
inline constexpr std::uint8_t kBusTxError = 1U << 7;
}  // namespace status_flag

struct LongitudinalCommandMsg {
  std::uint8_t counter = 0;  // 0..14
  CommandMode mode = CommandMode::kStandby;
  double throttle = 0.0;  // [0, 1]
  double brake = 0.0;     // [0, 1]
  friend constexpr bool operator==(const LongitudinalCommandMsg&, const LongitudinalCommandMsg&) noexcept = default;
};

struct SteeringCommandMsg {
  std::uint8_t counter = 0;
  CommandMode mode = CommandMode::kStandby;
  double steer = 0.0;  // [-1, 1], positive = left
  friend constexpr bool operator==(const SteeringCommandMsg&, const SteeringCommandMsg&) noexcept = default;
};

struct RuntimeStatusMsg {
  std::uint8_t counter = 0;
  RuntimeMode mode = RuntimeMode::kStandby;
  std::uint8_t flags = 0;  // status_flag::k*
  std::uint16_t cycle_counter = 0;
  std::uint16_t deadline_misses = 0;
  friend constexpr bool operator==(const RuntimeStatusMsg&, const RuntimeStatusMsg&) noexcept = default;
};

using DecodedMessage = std::variant<LongitudinalCommandMsg, SteeringCommandMsg, RuntimeStatusMsg>;

[[nodiscard]] platform::Expected<CanFrame> encode(const LongitudinalCommandMsg& msg) noexcept;
[[nodiscard]] platform::Expected<CanFrame> encode(const SteeringCommandMsg& msg) noexcept;
[[nodiscard]] platform::Expected<CanFrame> encode(const RuntimeStatusMsg& msg) noexcept;

[[nodiscard]] platform::Expected<DecodedMessage> decode(const CanFrame& frame) noexcept;

// Table-level access, shared by the typed functions above and by tests and tools that
// walk the table: physical values per signal, in table order. The CRC entry is ignored by
// pack (it is computed) and filled by unpack.
[[nodiscard]] platform::Status pack(const MessageSpec& message, std::span<const double> values, CanFrame& out) noexcept;
[[nodiscard]] platform::Status unpack(const MessageSpec& message, const CanFrame& frame, std::span<double> values) noexcept;

// Counter progression per message, in the manner of E2E Profile 1's check: the difference
// to the last accepted counter, modulo 15, is 1 for the next frame, 0 for a repeated frame,
// and up to `max_delta` when frames were lost but the sequence is still acceptable.
enum class CounterCheck : std::uint8_t {
  kInitial,        // first counter seen (or first after reset)
  kOk,             // +1
  kLost,           // +2 .. +max_delta: accepted, delta - 1 frames lost
  kRepeated,       // +0: the same frame again (stuck sender or duplicated frame): reject
  kWrongSequence,  // beyond max_delta: reject; the monitor resynchronises on this counter
};

[[nodiscard]] const char* counter_check_name(CounterCheck check) noexcept;

class CounterMonitor {
 public:
  explicit constexpr CounterMonitor(std::uint8_t max_delta = 1) noexcept : max_delta_(max_delta) {}

  // `counter` must be a decoded counter (0..14).
  [[nodiscard]] CounterCheck check(std::uint8_t counter) noexcept;
  // Difference to the previous counter at the last check (0 on the first).
  [[nodiscard]] std::uint8_t last_delta() const noexcept { return last_delta_; }
  void reset() noexcept { has_last_ = false; }

 private:
  std::uint8_t max_delta_;
  std::uint8_t last_ = 0;
  std::uint8_t last_delta_ = 0;
  bool has_last_ = false;
};

}  // namespace s2d::drivers::can
