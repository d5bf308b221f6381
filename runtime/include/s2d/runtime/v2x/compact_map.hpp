#pragma once
// Encoding of the BSM's low-resolution maps. A confidence map of a sparse scene is mostly
// zero, so run-length pairs usually beat the raw bytes; encode() picks the shorter.

#include <cstddef>
#include <cstdint>

#include "s2d/platform/status.hpp"
#include "s2d/runtime/v2x/messages.hpp"

namespace s2d::runtime::v2x {

// Quantises `values` (rows x cols, row-major, clamped to [0, 1]; NaN becomes 0) into `out`.
// kCapacityExceeded if even the raw form does not fit kMaxMapBytes.
[[nodiscard]] platform::Status encode_map(const float* values, std::uint16_t rows, std::uint16_t cols, float cell_m,
                                          CompactMap& out) noexcept;

// Decodes into `out` (capacity `out_size` floats, needs rows * cols). Checks everything it
// reads: encoding known, sizes consistent, runs non-zero and summing exactly to rows * cols.
[[nodiscard]] platform::Status decode_map(const CompactMap& map, float* out, std::size_t out_size) noexcept;

// The structural checks of decode_map without decoding.
[[nodiscard]] platform::Status check_map(const CompactMap& map) noexcept;

}  // namespace s2d::runtime::v2x
