#pragma once
// The checksum of every select2drive CAN message, in the style of AUTOSAR E2E Profile 1
// (layout variant with the data id included in both bytes and not transmitted, "BOTH"):
//
//   CRC-8, polynomial 0x1D (x^8 + x^4 + x^3 + x^2 + 1, the SAE J1850 polynomial),
//   initial value 0x00, final XOR 0x00, no reflection (check value over "123456789": 0x37).
//   Input, in order: data id low byte, data id high byte, payload bytes 1 .. len-1.
//   The result goes into byte 0.
//
// Profile 1 uses start and XOR value 0x00, unlike plain SAE J1850 (0xFF / 0xFF); so do we.
// The data id is per message (dbc_table.hpp): a frame that arrives under the wrong id, or a
// payload copied into another message, fails the check even when its bytes are intact.
//
// A 256-entry table built at compile time: one lookup per byte, no allocation.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

namespace s2d::drivers::can {

inline constexpr std::uint8_t kCrc8Polynomial = 0x1D;
inline constexpr std::uint8_t kCrc8Init = 0x00;
inline constexpr std::uint8_t kCrc8XorOut = 0x00;

namespace detail {
constexpr std::array<std::uint8_t, 256> make_crc8_table() noexcept {
  std::array<std::uint8_t, 256> table{};
  for (std::size_t i = 0; i < 256; ++i) {
    auto c = static_cast<std::uint8_t>(i);
    for (int bit = 0; bit < 8; ++bit) {
      c = (c & 0x80U) != 0 ? static_cast<std::uint8_t>((c << 1) ^ kCrc8Polynomial) : static_cast<std::uint8_t>(c << 1);
    }
    table[i] = c;
  }
  return table;
}
inline constexpr std::array<std::uint8_t, 256> kCrc8Table = make_crc8_table();
}  // namespace detail

// Continues a CRC over `bytes` (start with kCrc8Init).
[[nodiscard]] constexpr std::uint8_t crc8_update(std::uint8_t crc, std::span<const std::uint8_t> bytes) noexcept {
  for (const std::uint8_t b : bytes) crc = detail::kCrc8Table[static_cast<std::uint8_t>(crc ^ b)];
  return crc;
}

// The E2E checksum of a frame payload: data id (low, high), then payload[1..].
[[nodiscard]] constexpr std::uint8_t e2e_crc8(std::uint16_t data_id, std::span<const std::uint8_t> payload) noexcept {
  const std::array<std::uint8_t, 2> id_bytes{static_cast<std::uint8_t>(data_id & 0xFFU),
                                              static_cast<std::uint8_t>(data_id >> 8)};
  std::uint8_t crc = crc8_update(kCrc8Init, id_bytes);
  if (payload.size() > 1) crc = crc8_update(crc, payload.subspan(1));
  return static_cast<std::uint8_t>(crc ^ kCrc8XorOut);
}

// E2E Profile 1 counters count 0..14; 15 is not a valid counter value.
inline constexpr std::uint8_t kCounterModulo = 15;

[[nodiscard]] constexpr std::uint8_t next_counter(std::uint8_t counter) noexcept {
  return static_cast<std::uint8_t>((counter + 1U) % kCounterModulo);
}

}  // namespace s2d::drivers::can
