#pragma once
// The project's DBC (drivers/can/select2drive.dbc) as a static table. Nothing is generated
// from the DBC at run time: a vehicle must not change behaviour because a text file next to
// the binary changed. The test `can_dbc_table` parses the DBC and checks this table against
// it field by field, so the two cannot drift apart unnoticed.
//
// Layout decisions (also in the DBC's comments):
// - Classic CAN 2.0A, 11-bit ids, every message 8 bytes: one frame format, no DLC
//   ambiguity, room for the E2E header and a reserve.
// - Little-endian (Intel, @1) everywhere: the start bit is the least significant bit, so a
//   signal is a plain bit field of the frame read as one little-endian 64-bit word. One
//   byte order means one unpacking routine to get right.
// - Ids: 0x120 longitudinal (lowest: wins arbitration, the brake is what stops the car),
//   0x121 steering, 0x320 runtime status (informs, does not actuate: low priority).
// - Bits not covered by a signal are reserved and must be zero.
// - E2E header in every message: CRC-8 in byte 0, 4-bit counter in bits 8..11 (AUTOSAR E2E
//   Profile 1 layout), see crc8_e2e.hpp.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace s2d::drivers::can {

struct SignalSpec {
  std::string_view name;
  std::uint8_t start_bit;  // least significant bit (little-endian)
  std::uint8_t length;     // bits
  bool is_signed;          // two's complement
  double factor;
  double offset;
  double min;  // physical range [min, max], inclusive
  double max;
  std::string_view unit;
  const char* range_error;  // static message for a value outside [min, max] (not in the DBC)
};

struct MessageSpec {
  std::uint32_t id;
  std::string_view name;
  std::uint8_t length;     // bytes
  std::uint16_t data_id;   // E2E data id (DBC attribute S2D_E2E_DataID)
  std::uint16_t cycle_ms;  // nominal period (DBC attribute GenMsgCycleTime)
  std::span<const SignalSpec> signals;
};

inline constexpr std::uint32_t kLongitudinalCmdId = 0x120;
inline constexpr std::uint32_t kSteeringCmdId = 0x121;
inline constexpr std::uint32_t kRuntimeStatusId = 0x320;
inline constexpr std::uint8_t kFrameLength = 8;

// Signal indices within each message's table, so code names signals, not positions.
enum class LongSig : std::size_t { kCrc, kCounter, kMode, kThrottle, kBrake, kCount };
enum class SteerSig : std::size_t { kCrc, kCounter, kMode, kSteer, kCount };
enum class StatusSig : std::size_t {
  kCrc, kCounter, kMode,
  kLidarInvalid, kV2xDegraded, kDeadlineMissed, kPlanInvalid,
  kPlanStale, kHeartbeatLost, kCommandRejected, kBusTxError,
  kCycleCounter, kDeadlineMisses, kCount
};

inline constexpr std::array<SignalSpec, static_cast<std::size_t>(LongSig::kCount)> kLongitudinalSignals{{
    {"LongCmd_CRC", 0, 8, false, 1.0, 0.0, 0.0, 255.0, "", "LongCmd_CRC: outside its DBC range [0, 255] or not finite"},
    {"LongCmd_Counter", 8, 4, false, 1.0, 0.0, 0.0, 14.0, "", "LongCmd_Counter: outside its DBC range [0, 14] or not finite"},
    {"LongCmd_Mode", 12, 2, false, 1.0, 0.0, 0.0, 2.0, "", "LongCmd_Mode: outside its DBC range [0, 2] or not finite"},
    {"LongCmd_Throttle", 16, 16, false, 0.0001, 0.0, 0.0, 1.0, "1", "LongCmd_Throttle: outside its DBC range [0, 1] or not finite"},
    {"LongCmd_Brake", 32, 16, false, 0.0001, 0.0, 0.0, 1.0, "1", "LongCmd_Brake: outside its DBC range [0, 1] or not finite"},
}};

inline constexpr std::array<SignalSpec, static_cast<std::size_t>(SteerSig::kCount)> kSteeringSignals{{
    {"SteerCmd_CRC", 0, 8, false, 1.0, 0.0, 0.0, 255.0, "", "SteerCmd_CRC: outside its DBC range [0, 255] or not finite"},
    {"SteerCmd_Counter", 8, 4, false, 1.0, 0.0, 0.0, 14.0, "", "SteerCmd_Counter: outside its DBC range [0, 14] or not finite"},
    {"SteerCmd_Mode", 12, 2, false, 1.0, 0.0, 0.0, 2.0, "", "SteerCmd_Mode: outside its DBC range [0, 2] or not finite"},
    {"SteerCmd_Steer", 16, 16, true, 0.0001, 0.0, -1.0, 1.0, "1", "SteerCmd_Steer: outside its DBC range [-1, 1] or not finite"},
}};

inline constexpr std::array<SignalSpec, static_cast<std::size_t>(StatusSig::kCount)> kStatusSignals{{
    {"Status_CRC", 0, 8, false, 1.0, 0.0, 0.0, 255.0, "", "Status_CRC: outside its DBC range [0, 255] or not finite"},
    {"Status_Counter", 8, 4, false, 1.0, 0.0, 0.0, 14.0, "", "Status_Counter: outside its DBC range [0, 14] or not finite"},
    {"Status_Mode", 12, 4, false, 1.0, 0.0, 0.0, 3.0, "", "Status_Mode: outside its DBC range [0, 3] or not finite"},
    {"Status_LidarInvalid", 16, 1, false, 1.0, 0.0, 0.0, 1.0, "", "Status_LidarInvalid: outside its DBC range [0, 1] or not finite"},
    {"Status_V2xDegraded", 17, 1, false, 1.0, 0.0, 0.0, 1.0, "", "Status_V2xDegraded: outside its DBC range [0, 1] or not finite"},
    {"Status_DeadlineMissed", 18, 1, false, 1.0, 0.0, 0.0, 1.0, "", "Status_DeadlineMissed: outside its DBC range [0, 1] or not finite"},
    {"Status_PlanInvalid", 19, 1, false, 1.0, 0.0, 0.0, 1.0, "", "Status_PlanInvalid: outside its DBC range [0, 1] or not finite"},
    {"Status_PlanStale", 20, 1, false, 1.0, 0.0, 0.0, 1.0, "", "Status_PlanStale: outside its DBC range [0, 1] or not finite"},
    {"Status_HeartbeatLost", 21, 1, false, 1.0, 0.0, 0.0, 1.0, "", "Status_HeartbeatLost: outside its DBC range [0, 1] or not finite"},
    {"Status_CommandRejected", 22, 1, false, 1.0, 0.0, 0.0, 1.0, "", "Status_CommandRejected: outside its DBC range [0, 1] or not finite"},
    {"Status_BusTxError", 23, 1, false, 1.0, 0.0, 0.0, 1.0, "", "Status_BusTxError: outside its DBC range [0, 1] or not finite"},
    {"Status_CycleCounter", 24, 16, false, 1.0, 0.0, 0.0, 65535.0, "cycles", "Status_CycleCounter: outside its DBC range [0, 65535] or not finite"},
    {"Status_DeadlineMisses", 40, 16, false, 1.0, 0.0, 0.0, 65535.0, "misses", "Status_DeadlineMisses: outside its DBC range [0, 65535] or not finite"},
}};

inline constexpr std::array<MessageSpec, 3> kMessages{{
    {kLongitudinalCmdId, "S2D_LongitudinalCmd", kFrameLength, 0x2A20, 20, kLongitudinalSignals},
    {kSteeringCmdId, "S2D_SteeringCmd", kFrameLength, 0x2A21, 20, kSteeringSignals},
    {kRuntimeStatusId, "S2D_RuntimeStatus", kFrameLength, 0x2B20, 100, kStatusSignals},
}};

// Where the DBC this table mirrors lives in the source tree the drivers were built from.
[[nodiscard]] const char* dbc_source_path() noexcept;

// The message with this 11-bit id, or nullptr.
[[nodiscard]] constexpr const MessageSpec* find_message(std::uint32_t id) noexcept {
  for (const MessageSpec& m : kMessages) {
    if (m.id == id) return &m;
  }
  return nullptr;
}

// Bits of the payload that no signal covers (must be zero on the wire).
[[nodiscard]] constexpr std::uint64_t reserved_mask(const MessageSpec& m) noexcept {
  std::uint64_t used = 0;
  for (const SignalSpec& s : m.signals) {
    const std::uint64_t field = s.length >= 64 ? ~std::uint64_t{0} : ((std::uint64_t{1} << s.length) - 1);
    used |= field << s.start_bit;
  }
  const std::uint64_t frame_bits = m.length >= 8 ? ~std::uint64_t{0} : ((std::uint64_t{1} << (8U * m.length)) - 1);
  return frame_bits & ~used;
}

}  // namespace s2d::drivers::can
